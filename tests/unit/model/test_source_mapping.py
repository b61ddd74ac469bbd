"""Mapping OpenSim coordinates through the source model's segments (issue 23), on excerpts of four
public OpenSim trials with different conventions (tests/data/osim_*/PROVENANCE.md): Gait2354 and
Gait2392 (knee + in extension, subtalar held constant by IK), Rajagopal 2016 (walker knee + in
flexion, PinJoint ankle) and Hamner's full-body running model.

Checked against OpenSim itself, stored by scripts/make_source_model_references.py:
- lbmsk's posing of each source model's segments against OpenSim's own posing (within 2 deg and
  1 mm; found within 1e-5 deg);
- lbmsk's inverse dynamics from OpenSim's IK and GRF against OpenSim's ID of the same files:
  r >= 0.95 for hip, knee and ankle flexion on both sides. OpenSim's moments are compared in
  lbmsk's sign convention (the counterpart's gain from the model: -1 for Rajagopal's knee), the
  loads unfiltered as OpenSim's ID tool applies them, the subject's height scaled to the source
  model's leg length, 0.1 s trimmed at each end (both tools' filters). The old name mapping gives
  r = -0.99 for Rajagopal's knees.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import REPO

from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.osim_model import read_osim_model
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.coordinates import BY_NAME
from lbmsk.model.multibody import build_model
from lbmsk.model.source_mapping import map_source_coordinates
from lbmsk.model.subject import Subject

DATA = REPO / "tests" / "data"
CASES = ("osim_gait2354", "osim_gait2392", "osim_rajagopal", "osim_hamner")
FLEXION = ("hip_flexion_r", "hip_flexion_l", "knee_angle_r", "knee_angle_l", "ankle_angle_r", "ankle_angle_l")


def _values(case: str, source) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    motion = read_storage(DATA / case / "ik.mot")
    values = {name: motion.data[:, i] * (math.pi / 180 if source.coordinates[name].rotational else 1.0)
              for i, name in enumerate(motion.column_names) if name in source.coordinates}
    return motion.time, values


def _subject(case: str, source) -> Subject:
    """The source model's mass, and the height at which lbmsk's thigh + leg match its femur + tibia."""
    mass = sum(float(b.findtext("mass") or 0) for b in ET.parse(DATA / case / "model.osim").getroot().iter("Body"))
    posed = source.pose({}, ["femur_r", "tibia_r", "talus_r"], 1)
    length = sum(np.linalg.norm(posed[a][1][0] - posed[b][1][0]) for a, b in (("femur_r", "tibia_r"), ("tibia_r", "talus_r")))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reference = build_model(Subject("male", 25, 1.75, mass)).anthropometry.segments
    return Subject("male", 25, 1.75 * length / (reference["thigh_r"].length + reference["leg_r"].length), mass)


@pytest.mark.parametrize("case", CASES)
def test_posing_matches_opensim(case):
    source = read_osim_model(DATA / case / "model.osim")
    time, values = _values(case, source)
    table = np.genfromtxt(DATA / case / "opensim_poses.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    bodies = sorted(set(table["body"]))
    assert {"pelvis", "femur_r", "tibia_r", "calcn_r", "femur_l", "tibia_l", "calcn_l", "torso"} <= set(bodies)
    posed = source.pose(values, bodies, time.size)
    worst_deg, worst_m = 0.0, 0.0
    for row in table:
        k = int(np.argmin(np.abs(time - row["time"])))
        R = np.array([row[f"R{i}{j}"] for i in range(3) for j in range(3)]).reshape(3, 3)
        p = np.array([row["px"], row["py"], row["pz"]])
        ours_R, ours_p = posed[str(row["body"])][0][k], posed[str(row["body"])][1][k]
        worst_deg = max(worst_deg, math.degrees(math.acos(np.clip((np.trace(R.T @ ours_R) - 1) / 2, -1, 1))))
        worst_m = max(worst_m, float(np.linalg.norm(ours_p - p)))
    assert worst_deg < 2.0 and worst_m < 1e-3, (case, worst_deg, worst_m)


@pytest.mark.parametrize("case", CASES)
def test_inverse_dynamics_matches_opensim(case):
    source = read_osim_model(DATA / case / "model.osim")
    model = build_model(_subject(case, source))
    motion = read_motion(DATA / case / "ik.mot", model, profile="opensim", source_model=source)
    result = inverse_dynamics(model, motion, read_external_loads(DATA / case / "loads.xml"), lowpass=6.0, filter_loads=False)
    _, values = _values(case, source)
    gains = map_source_coordinates(source, values, {s: model.anthropometry.hip_joint_centre(s) for s in "rl"}).counterparts
    opensim = read_storage(DATA / case / "opensim_id.sto")
    inner = (result.time >= result.time[0] + 0.1) & (result.time <= result.time[-1] - 0.1)
    correlations = {}
    for name in FLEXION:
        source_name = next(c for c, (target, _) in gains.items() if target == name)
        column = opensim.column_names.index(f"{source_name}_moment")
        theirs = np.sign(gains[source_name][1]) * np.interp(result.time, opensim.time, opensim.data[:, column])
        ours = result.generalized_forces[:, BY_NAME[name].index]
        correlations[name] = float(np.corrcoef(ours[inner], theirs[inner])[0, 1])
    assert min(correlations.values()) >= 0.95, (case, correlations)


def test_rajagopal_knee_is_flexion_positive_and_maps_into_range():
    source = read_osim_model(DATA / "osim_rajagopal" / "model.osim")
    _, values = _values("osim_rajagopal", source)
    assert values["knee_angle_r"].max() > math.radians(50)  # the file's knee: + in flexion
    mapping = map_source_coordinates(source, values, {"r": np.array([-0.07, -0.07, 0.08]), "l": np.array([-0.07, -0.07, -0.08])})
    for side in "rl":
        target, gain = mapping.counterparts[f"knee_angle_{side}"]
        assert target == f"knee_angle_{side}" and gain == pytest.approx(-1.0, abs=0.05)
        knee = mapping.q[:, BY_NAME[target].index]
        assert knee.max() < math.radians(5) and knee.min() < math.radians(-50)  # lbmsk: + in extension
        np.testing.assert_allclose(knee, -values[f"knee_angle_{side}"], atol=math.radians(1.0))
    gait = read_osim_model(DATA / "osim_gait2354" / "model.osim")
    _, gait_values = _values("osim_gait2354", gait)
    gait_mapping = map_source_coordinates(gait, gait_values, {"r": np.zeros(3), "l": np.zeros(3)})
    assert gait_mapping.counterparts["knee_angle_r"][1] == pytest.approx(1.0, abs=1e-3)


def test_constant_subtalar_is_a_fixed_offset_not_rotated_into_other_axes():
    """Gait2354's IK holds subtalar_angle at 5.2 deg (r) and 14.9 deg (l): the foot's fixed offset,
    so lbmsk's eversion stays near 0 and is locked, and adduction only follows the oblique ankle axis."""
    source = read_osim_model(DATA / "osim_gait2354" / "model.osim")
    _, values = _values("osim_gait2354", source)
    hips = {"r": np.array([-0.07, -0.07, 0.08]), "l": np.array([-0.07, -0.07, -0.08])}
    mapping = map_source_coordinates(source, values, hips)
    assert mapping.constant["subtalar_angle_l"] == pytest.approx(math.radians(14.95), abs=math.radians(0.01))
    assert {"ankle_eversion_r", "ankle_eversion_l", "ankle_adduction_r", "ankle_adduction_l"} == set(mapping.unmeasured)
    for side in "rl":
        eversion = mapping.q[:, BY_NAME[f"ankle_eversion_{side}"].index]
        assert np.abs(eversion).max() < math.radians(3.0)
    # The same motion with the subtalar jittering by 0.01 deg is no longer constant: then its 14.9 deg
    # are a rotation about the oblique subtalar axis from the zero pose, eversion and adduction both.
    jitter = values | {"subtalar_angle_l": values["subtalar_angle_l"] + math.radians(0.01) * np.sin(np.arange(values["subtalar_angle_l"].size))}
    moving = map_source_coordinates(source, jitter, hips)
    assert "ankle_eversion_l" not in moving.unmeasured
    assert abs(np.mean(moving.q[:, BY_NAME["ankle_eversion_l"].index])) > math.radians(8.0)
    assert abs(np.mean(moving.q[:, BY_NAME["ankle_adduction_l"].index])) > math.radians(5.0)


def test_absent_coordinate_is_an_error_naming_it():
    source = read_osim_model(DATA / "osim_gait2354" / "model.osim")
    _, values = _values("osim_gait2354", source)
    del values["hip_rotation_l"]
    from lbmsk.errors import CoordinateMappingError

    with pytest.raises(CoordinateMappingError, match="hip_rotation_l"):
        map_source_coordinates(source, values, {"r": np.zeros(3), "l": np.zeros(3)})
    held = map_source_coordinates(source, values, {"r": np.zeros(3), "l": np.zeros(3)}, missing="zero")
    assert any("hip_rotation_l" in note for note in held.notes)


def test_stored_opensim_torques_map_through_the_counterparts():
    """`lbmsk so --torques` of OpenSim's Rajagopal ID: each lbmsk torque is its source coordinate's
    divided by the gain, so the knee moments change sign and match lbmsk's own ID of the trial."""
    from lbmsk.optimisation.static import inputs_from_stored_torques

    source = read_osim_model(DATA / "osim_rajagopal" / "model.osim")
    model = build_model(_subject("osim_rajagopal", source))
    motion = read_motion(DATA / "osim_rajagopal" / "ik.mot", model, profile="opensim", source_model=source)
    stored = read_storage(DATA / "osim_rajagopal" / "opensim_id.sto")
    t, _, _, tau = inputs_from_stored_torques(motion, stored, 6.0, None)
    knee = stored.data[:, stored.column_names.index("knee_angle_r_moment")]
    gain = motion.counterparts["knee_angle_r"][1]
    np.testing.assert_allclose(tau[:, BY_NAME["knee_angle_r"].index], np.interp(t, stored.time, knee) / gain)
    assert gain < 0 and np.all(tau[:, BY_NAME["ankle_adduction_r"].index] == 0.0)
    ours = inverse_dynamics(model, motion, read_external_loads(DATA / "osim_rajagopal" / "loads.xml"), lowpass=6.0,
                            filter_loads=False).generalized_forces
    inner = slice(10, -10)
    for name in ("knee_angle_r", "knee_angle_l"):
        column = BY_NAME[name].index
        assert np.corrcoef(tau[inner, column], ours[inner, column])[0, 1] > 0.95, name
