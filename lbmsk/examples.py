"""The bundled example trial (``data/examples/``), made by lbmsk itself: a two-legged squat.

The example subject carries the upper body (``upper_body = true`` in its subject file), so the model
weighs the whole body and the ground reactions carry it. The feet stay flat and fixed on the floor
(y = 0) while the pelvis sinks 0.15 m, moves 0.20 m back and tilts 0.75 rad forward with the trunk
(a hip-dominant squat: Table 4 allows the male ankle only 0.389 rad of dorsiflexion, which limits
how far the knees can travel forward); hips, knees and ankles follow from planar two-link inverse
kinematics. The ground reactions are the ones that balance the model's whole-body dynamics exactly
(Pinocchio's centroidal momentum rate), split equally between the feet, with the centre of pressure
placed so that the sagittal moment balances too. With these constants the centre of pressure stays
between the heel (CAL) and the metatarsal heads at every frame, every angle stays inside Table 4's
range of motion and static optimisation needs no reserve (tests/unit/model/test_upper_body.py checks all
three). Inverse dynamics on these files leaves pelvis residuals close to zero: the example doubles
as a consistency check of the whole pipeline.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from lbmsk.model.coordinates import COORDINATE_NAMES, JOINT_NAMES
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.multibody import Model, build_model
from lbmsk.model.subject import Subject
from lbmsk.signal.filtering import spline_derivatives

EXAMPLE_SUBJECT = Subject("male", 24.0, 1.80, 78.0, dominant="right", upper_body=True)
SQUAT_DURATION_S = 2.0
SQUAT_DEPTH_M = 0.15  # the hips sink this far at the bottom
SQUAT_STANDING_HIP_X_M = 0.04  # hip joint centres in front of the ankles when standing (m)
SQUAT_HIP_BACK_M = 0.20  # and this far further back at the bottom
SQUAT_TILT_RAD = -0.75  # pelvis_tilt (= trunk lean: the upper body is fixed to the pelvis) at the bottom
MOTION_RATE_HZ = 100.0
FORCE_RATE_HZ = 500.0
STANDING_KNEE_FLEXION_RAD = 0.15


def squat_coordinates(model: Model, time: np.ndarray) -> np.ndarray:
    """q (n, 20) of the squat at the given times (s)."""
    anthro = model.anthropometry
    l_thigh = anthro.segments["thigh_r"].length
    l_leg = anthro.segments["leg_r"].length
    hip_right = anthro.hip_joint_centre("r")
    hip_mid = np.array([hip_right[0], hip_right[1], 0.0])
    sole_below_ankle = -anthro.segments["foot_r"].landmarks["CAL"][1]
    ankle = np.array([0.0, sole_below_ankle])  # sagittal (x, y) of both ankles, fixed
    standing = math.sqrt(l_thigh**2 + l_leg**2 + 2 * l_thigh * l_leg * math.cos(STANDING_KNEE_FLEXION_RAD))
    # 0 -> 1 -> 0, starting and ending at rest with zero acceleration (standing still).
    s = (0.5 * (1.0 - np.cos(2.0 * math.pi * time / SQUAT_DURATION_S))) ** 2
    # standing: the hips at the standing knee flexion's distance from the ankles, SQUAT_STANDING_HIP_X_M in front
    standing_y = math.sqrt(standing**2 - SQUAT_STANDING_HIP_X_M**2)
    hip = np.stack([ankle[0] + SQUAT_STANDING_HIP_X_M - SQUAT_HIP_BACK_M * s, ankle[1] + standing_y - SQUAT_DEPTH_M * s],
                   axis=1)
    tilt = SQUAT_TILT_RAD * s
    to_ankle = ankle - hip
    d = np.linalg.norm(to_ankle, axis=1)
    flexion = np.arccos((d**2 - l_thigh**2 - l_leg**2) / (2 * l_thigh * l_leg))
    alpha = np.arctan2(to_ankle[:, 0], -to_ankle[:, 1])  # hip->ankle line from the downward vertical
    beta = np.arccos((l_thigh**2 + d**2 - l_leg**2) / (2 * l_thigh * d))
    thigh = alpha + beta  # thigh angle from vertical, + anterior (knees forward)
    q = np.zeros((time.size, 20))
    rotation = np.zeros((time.size, 3, 3))
    c, sn = np.cos(tilt), np.sin(tilt)
    rotation[:, 0, 0], rotation[:, 0, 1], rotation[:, 1, 0], rotation[:, 1, 1], rotation[:, 2, 2] = c, -sn, sn, c, 1.0
    pelvis = np.column_stack([hip, np.zeros(time.size)]) - rotation @ hip_mid
    q[:, 0:3] = pelvis
    q[:, 3] = tilt
    for side in ("r", "l"):
        i = model.q_index
        q[:, i[f"hip_flexion_{side}"]] = thigh - tilt
        q[:, i[f"knee_angle_{side}"]] = -flexion
        q[:, i[f"ankle_angle_{side}"]] = -(thigh - flexion)  # foot stays flat
    return q


def balancing_ground_reactions(model: Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> dict[str, np.ndarray]:
    """Per-foot force (N), centre of pressure (m) and free torque (N*m), all in ground, (n, 3) each,
    that make the whole-body dynamics balance exactly."""
    pm, pd = model.pin_model, model.pin_data
    mass = model.total_mass
    gravity = pm.gravity.linear
    n = q.shape[0]
    force, moment = np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        rate = pin.computeCentroidalMomentumTimeVariation(pm, pd, q[k], qd[k], qdd[k])
        com = pd.com[0]
        force[k] = rate.linear - mass * gravity
        moment[k] = rate.angular + np.cross(com, force[k])  # about the ground origin
    cop_x = moment[:, 2] / force[:, 1]
    out = {}
    for side in ("r", "l"):
        ankle = model.frame_position(f"foot_{side}", q[0])
        point = np.column_stack([cop_x, np.zeros(n), np.full(n, ankle[2])])
        out[f"{side}_force"] = 0.5 * force
        out[f"{side}_point"] = point
    explained = np.cross(out["r_point"], out["r_force"]) + np.cross(out["l_point"], out["l_force"])
    for side in ("r", "l"):
        out[f"{side}_torque"] = 0.5 * (moment - explained)
    return out


LOADS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="40000">
\t<ExternalLoads name="squat_loads">
\t\t<objects>
{forces}\t\t</objects>
\t\t<groups/>
\t\t<datafile>{datafile}</datafile>
\t</ExternalLoads>
</OpenSimDocument>
"""
FORCE_XML = """\t\t\t<ExternalForce name="{name}">
\t\t\t\t<applied_to_body>calcn_{side}</applied_to_body>
\t\t\t\t<force_expressed_in_body>ground</force_expressed_in_body>
\t\t\t\t<point_expressed_in_body>ground</point_expressed_in_body>
\t\t\t\t<force_identifier>{prefix}ground_force_v</force_identifier>
\t\t\t\t<point_identifier>{prefix}ground_force_p</point_identifier>
\t\t\t\t<torque_identifier>{prefix}ground_torque_</torque_identifier>
\t\t\t</ExternalForce>
"""


def write_squat_example(out_dir: str | Path, subject: Subject = EXAMPLE_SUBJECT) -> list[Path]:
    """Write subject.toml, squat.mot (degrees), squat_grf.mot and squat_loads.xml into ``out_dir``."""
    # deferred for start-up: lbmsk.io.atomic 6 ms, lbmsk.io.storage_writer 15 ms
    from lbmsk.io.atomic import atomic_write_text
    from lbmsk.io.storage_writer import write_storage

    out = Path(out_dir)
    model = build_model(subject)
    fine_time = np.round(np.arange(0.0, SQUAT_DURATION_S + 0.5 / FORCE_RATE_HZ, 1.0 / FORCE_RATE_HZ), 10)
    q_fine = squat_coordinates(model, fine_time)
    _, qd_fine, qdd_fine = spline_derivatives(fine_time, q_fine)
    grf = balancing_ground_reactions(model, q_fine, qd_fine, qdd_fine)
    step = int(round(FORCE_RATE_HZ / MOTION_RATE_HZ))
    time, q = fine_time[::step], q_fine[::step].copy()
    degrees = [not c.translational for c in model.coordinates]
    q[:, degrees] = np.degrees(q[:, degrees])
    paths = [out / "subject.toml", out / "squat.mot", out / "squat_grf.mot", out / "squat_loads.xml"]
    atomic_write_text(paths[0], "# The bundled example subject (lbmsk.examples)\n" + subject.to_toml())
    write_storage(paths[1], time, model.coordinate_names, q, name="squat", in_degrees=True,
                  header={"generated_by": "lbmsk.examples.write_squat_example"})
    labels, columns = [], []
    for side, prefix in (("r", ""), ("l", "1_")):
        for key, stem in (("force", "ground_force_v"), ("point", "ground_force_p"), ("torque", "ground_torque_")):
            labels += [f"{prefix}{stem}{axis}" for axis in "xyz"]
            columns.append(grf[f"{side}_{key}"])
    write_storage(paths[2], fine_time, labels, np.hstack(columns), name="squat_grf",
                  header={"generated_by": "lbmsk.examples.write_squat_example"})
    forces = "".join(FORCE_XML.format(name=name, side=side, prefix=prefix)
                     for name, side, prefix in (("right", "r", ""), ("left", "l", "1_")))
    atomic_write_text(paths[3], LOADS_XML.format(forces=forces, datafile=paths[2].name))
    return paths


# -- the squat's markers (calibrate, ik) ------------------------------------------------------------

# Where the technical markers of the shipped 'gait2354' map sit in their segment frames (fraction of
# body height; right side, the left mirrors Z), chosen like skin clusters: on the lateral and front
# surfaces, not collinear. Calibration re-estimates them; these only make the synthetic trial.
SQUAT_TECHNICAL_MARKERS_PER_HEIGHT = {
    "Thigh.Upper": ("thigh", (0.010, -0.070, 0.045)),
    "Thigh.Front": ("thigh", (0.045, -0.130, 0.020)),
    "Thigh.Rear": ("thigh", (-0.030, -0.170, 0.040)),
    "Shank.Upper": ("leg", (0.020, -0.060, 0.035)),
    "Shank.Front": ("leg", (0.035, -0.120, 0.010)),
    "Shank.Rear": ("leg", (-0.025, -0.160, 0.030)),
    "Midfoot.Sup": ("foot", (0.035, -0.005, 0.000)),
    "Midfoot.Lat": ("foot", (0.040, -0.020, 0.025)),
    "Toe.Lat": ("foot", (0.065, -0.022, 0.030)),
    "Toe.Med": ("foot", (0.070, -0.022, -0.015)),
}
STATIC_DURATION_S = 0.2
MARKER_RATE_HZ = 50.0
MARKER_RESOLUTION_M = 1e-5  # written to 0.01 mm, a motion-capture system's resolution


def squat_marker_map(model: Model):
    """The shipped 'gait2354' map's pelvis and leg markers placed on ``model``: landmarks and a-priori
    pelvis places as the map gives them, technical markers at SQUAT_TECHNICAL_MARKERS_PER_HEIGHT."""
    # deferred for start-up: lbmsk.kinematics.marker_map 31 ms
    from lbmsk.kinematics.marker_map import MarkerMap, read_marker_map

    h = model.subject.height
    specs = []
    # the legs and pelvis only: the example trials carry no torso markers (their IK leaves the trunk unsolved)
    for spec in read_marker_map("gait2354", model.skeleton, h, sex=model.subject.sex).body().markers:
        if spec.position is None:
            kind, per_height = SQUAT_TECHNICAL_MARKERS_PER_HEIGHT[spec.name.split(".", 1)[1]]
            side = spec.segment.rsplit("_", 1)[1]
            assert spec.segment == f"{kind}_{side}", spec
            position = np.array(per_height) * h * (1.0 if side == "r" else np.array([1.0, 1.0, -1.0]))
            spec = dataclasses.replace(spec, position=position)
        specs.append(spec)
    return MarkerMap(tuple(specs))


def marker_positions(model: Model, marker_map, q: np.ndarray, time: np.ndarray):
    """MarkerTrajectories (m, ground) of the placed ``marker_map`` at the poses ``q`` (n, 20)."""
    out = np.empty((len(time), len(marker_map.markers), 3))
    for i, qi in enumerate(q):
        placements: dict[str, pin.SE3] = {}
        for k, spec in enumerate(marker_map.markers):
            if spec.segment not in placements:
                placements[spec.segment] = model.frame_placement(spec.segment, qi)
            out[i, k] = placements[spec.segment].act(spec.position)
    return MarkerTrajectories(np.asarray(time, float), marker_map.names, np.round(out / MARKER_RESOLUTION_M) * MARKER_RESOLUTION_M)


def write_squat_markers(out_dir: str | Path, subject: Subject = EXAMPLE_SUBJECT) -> list[Path]:
    """Write squat_static.trc (standing still, every marker of the 'gait2354' map) and squat.trc
    (the squat, without the static-only knee and ankle markers), both in mm, into ``out_dir``."""
    # deferred for start-up: lbmsk.io.trc 2 ms
    from lbmsk.io.trc import write_trc

    out = Path(out_dir)
    model = build_model(subject)
    marker_map = squat_marker_map(model)
    time = np.round(np.arange(0.0, SQUAT_DURATION_S + 0.5 / MARKER_RATE_HZ, 1.0 / MARKER_RATE_HZ), 10)
    q = squat_coordinates(model, time)
    static_time = np.round(np.arange(0.0, STATIC_DURATION_S + 0.5 / MARKER_RATE_HZ, 1.0 / MARKER_RATE_HZ), 10)
    paths = [out / "squat_static.trc", out / "squat.trc"]
    write_trc(paths[0], marker_positions(model, marker_map, np.repeat(q[:1], static_time.size, axis=0), static_time))
    write_trc(paths[1], marker_positions(model, marker_map.for_motion(), q, time))
    return paths


# -- a leg swing to track (nmpc) --------------------------------------------------------------------

SWING_DURATION_S = 0.4
SWING_PERIOD_S = 0.01
SWING_COORDINATES = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")


def swing_excitations(t: float) -> np.ndarray:
    """Known excitations (2, 14) of a right-leg swing over SWING_DURATION_S: hip flexors, knee
    flexors and ankle dorsiflexors rising and falling, every other MTG at 0.02."""
    u = np.full((2, 14), 0.02)
    hip, knee, ankle = (JOINT_NAMES.index(c) for c in SWING_COORDINATES)
    phase = 2.0 * math.pi * t / SWING_DURATION_S
    u[0, hip] = 0.15 + 0.1 * math.sin(phase)
    u[1, knee] = 0.10 + 0.08 * math.sin(phase + 1.0)
    u[0, ankle] = 0.05 + 0.03 * math.sin(phase)
    return u


def swing_coordinates(subject: Subject = EXAMPLE_SUBJECT) -> tuple[np.ndarray, np.ndarray]:
    """(time (n,), q (n, 20)) of lbmsk's own forward simulation of :func:`swing_excitations`:
    the excitation-level model (Eqs. 9-14, RK4 at 1 kHz), pelvis and every joint but the right hip
    flexion, knee and ankle held at zero, from rest, sampled every SWING_PERIOD_S."""
    # deferred for start-up: lbmsk.control.plant 12 ms, lbmsk.muscle.parameters 16 ms
    from lbmsk.control.plant import Plant
    from lbmsk.muscle.parameters import mtg_parameters

    model = build_model(subject)
    held = [c for c in COORDINATE_NAMES if c not in SWING_COORDINATES]
    plant = Plant(model, mtg_parameters(subject), np.zeros(20), locked=held)
    times, q = [plant.time], [plant.state[0]]
    for k in range(int(round(SWING_DURATION_S / SWING_PERIOD_S))):
        plant.step(swing_excitations(k * SWING_PERIOD_S), SWING_PERIOD_S)
        times.append(plant.time)
        q.append(plant.state[0])
    return np.round(np.array(times), 10), np.array(q)


def write_swing_example(out_dir: str | Path, subject: Subject = EXAMPLE_SUBJECT) -> list[Path]:
    """Write swing.mot (degrees): the tracked coordinates of :func:`swing_coordinates`."""
    # deferred for start-up: lbmsk.io.storage_writer 15 ms
    from lbmsk.io.storage_writer import write_storage

    time, q = swing_coordinates(subject)
    columns = [COORDINATE_NAMES.index(c) for c in SWING_COORDINATES]
    path = Path(out_dir) / "swing.mot"
    write_storage(path, time, list(SWING_COORDINATES), np.degrees(q[:, columns]), name="swing", in_degrees=True,
                  header={"generated_by": "lbmsk.examples.write_swing_example"})
    return [path]


# The Eq. 15 weights that 'lbmsk track --help' shows, as a file its examples use.
TRACK_WEIGHTS_TOML = """# Eq. 15 weights for lbmsk track and lbmsk nmpc (lbmsk.examples); every field is optional
[weights]
tracking = 1.0          # per (1 deg or 1 cm) of error squared
velocity = 0.01         # per (10 deg/s or 0.1 m/s) squared
activation = 1.0        # per activation squared, 28 MTGs
activation_rate = 0.01  # per (10 /s) squared
residual = 1.0          # per (1 % body weight) squared
ground_reaction = 1.0   # --contact with loads: per (2 % body weight) of force error squared
[weights.coordinates]
knee_angle_r = 2.0
"""


def write_examples(out_dir: str | Path) -> list[Path]:
    """Every bundled example file (data/examples/): the squat, its markers, the swing, the weights."""
    # deferred for start-up: lbmsk.io.atomic 6 ms
    from lbmsk.io.atomic import atomic_write_text

    out = Path(out_dir)
    weights = out / "weights.toml"
    atomic_write_text(weights, TRACK_WEIGHTS_TOML)
    return [*write_squat_example(out), *write_squat_markers(out), *write_swing_example(out), weights]
