"""The moving trunk (issue 25): lbmsk's pelvis residuals and lumbar moments on the real Gait2354 walk
against OpenSim's own inverse dynamics.

Trial: ``opensim_gait2354_walk1`` (``subject01_walk1_ik.mot`` + ``subject01_walk1_grf.xml``, 6 Hz,
0.4-1.6 s as its ID setup; subject male, 25 y, 1.75 m, 72.6 kg), lbmsk with ``Subject(upper_body=True)``
and ``profile="opensim"``. Reference: ``opensim_id_output.sto`` (OpenSim 4.6 ID of the same files,
Gait2354: a 33.07 kg torso on a 3-DoF back joint).

Variants (rows):

* ``welded``: the lumbar angles dropped (``Motion.lumbar = None``): the HAT fixed in neutral standing,
  what lbmsk did before issue 25;
* ``lumbar columns``: the motion's ``lumbar_*`` columns (plain name mapping);
* ``source model``: ``source_model=subject01_simbody.osim``, the lumbar angles from its torso orientation;
* ``source model + source torso``: as above with ``upper_body=source_upper_body(...)`` (``lbmsk id
  --trunk-inertia source``): the source's torso mass, COM, inertia and back-joint centre replace
  lbmsk's HAT (the model then weighs 69.95 kg instead of 72.6 kg).

Each with the loads low-passed at 6 Hz (lbmsk's default) and unfiltered (``filter_loads=False``, as
OpenSim's ID setup, which filters the coordinates only). Figures: RMS of each pelvis residual (N; N*m)
and its ratio to OpenSim's, the mean tilt moment; the moments also moved to OpenSim's pelvis origin
(lbmsk's are about its lumbar joint centre, 12.8 cm posterior of OpenSim's origin relative to the hips:
M_O = M_LJC + (LJC - O) x F, then on the same three axes), so that they compare like with like; the
lumbar moments' mean and RMS against OpenSim's. TARGET (issue 25): every residual RMS <= 1.25x
OpenSim's and the mean tilt moment within 10 N*m of OpenSim's.

    python benchmarks/compare_opensim_trunk.py [--data-dir DIR] [--quick] [--json out.json]

``--quick``: only the two target rows (lumbar columns, source model) with lbmsk's default load filter.
Nothing here asserts; tests/real_data/test_real_lumbar.py checks the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import numpy as np
from _gait_data import (
    GAIT2354,
    ID_KINEMATICS,
    ID_LOADS,
    ID_LOWPASS_HZ,
    ID_MODEL,
    ID_RESULT,
    ID_TIME_RANGE,
    add_data_argument,
    data_folder,
    quiet_warnings,
    subject,
)

PELVIS = ("pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation")
LUMBAR = ("lumbar_extension", "lumbar_bending", "lumbar_rotation")
TARGET_RATIO = 1.25
TARGET_TILT_MEAN_NM = 10.0


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def _label(i: int, name: str) -> str:
    return f"{name}_force" if i < 3 else f"{name}_moment"


def _source_origin_in_pelvis(source, model) -> np.ndarray:
    """OpenSim's pelvis origin in lbmsk's pelvis frame (m), placed as the motion mapping places the
    pelvis (hip mid-points coincide) at the pose with every source coordinate zero."""
    posed = source.pose({c: np.zeros(1) for c in source.coordinates}, ["pelvis", "femur_r", "femur_l"], 1)
    hips = [posed[f"femur_{s}"][1][0] + posed[f"femur_{s}"][0][0] @ source.joints[f"femur_{s}"].child_p_M for s in "rl"]
    a = model.anthropometry
    hip_mid = 0.5 * (a.hip_joint_centre("r") + a.hip_joint_centre("l"))
    R, p = posed["pelvis"][0][0], posed["pelvis"][1][0]
    return R.T @ (p - 0.5 * (hips[0] + hips[1])) + hip_mid


def _moments_about(model, result, origin_in_pelvis: np.ndarray) -> np.ndarray:
    """(n, 3) the pelvis rotation residuals with the moment taken about ``origin_in_pelvis`` (m)."""
    from lbmsk.dynamics.inverse import joint_placements

    placed = joint_placements(model, result.q, ["pelvis_tilt", "pelvis_list", "pelvis_rotation"])
    axes = np.stack([placed["pelvis_tilt"][0][:, :, 2], placed["pelvis_list"][0][:, :, 0],
                     placed["pelvis_rotation"][0][:, :, 1]], -1)  # ground axes of the three rotations
    tau = result.generalized_forces
    moment = np.linalg.solve(np.swapaxes(axes, 1, 2), tau[:, 3:6, None])[:, :, 0]  # about the LJC, ground
    ljc_minus_o = -(placed["pelvis_rotation"][0] @ origin_in_pelvis)
    return np.einsum("nij,ni->nj", axes, moment + np.cross(ljc_minus_o, tau[:, :3]))


def _newton_euler_about_origin(source, coordinates: dict, time_s: np.ndarray, loads, hat=None, ljc_in_source_pelvis=None):
    """OpenSim's model through lbmsk's filter: the source model posed from its coordinates low-passed as
    lbmsk does (6 Hz, 4th-order zero-lag Butterworth), differentiated from their quintic splines
    (central differences of the posed bodies, h = 0.1 ms), every body's Newton-Euler wrench summed,
    minus the unfiltered loads, its moment about the source pelvis origin on the pelvis's Z, X, Y axes.
    ``hat``: lbmsk's upper body in place of the torso (at lbmsk's LJC, ``ljc_in_source_pelvis``, turned
    by the torso's rotation). Returns (residual forces (n, 3) N, moments (n, 3) N*m)."""
    from scipy.interpolate import make_interp_spline

    from lbmsk.dynamics.inverse import wrenches_from_external_forces
    from lbmsk.model.lumbar import lumbar_joint_axes
    from lbmsk.signal.filtering import lowpass, sample_rate

    rate = sample_rate(time_s)
    splines = {n: make_interp_spline(time_s, lowpass(v[:, None], rate, ID_LOWPASS_HZ, 4)[:, 0], k=5)
               for n, v in coordinates.items()}
    bodies = {name: b for name, b in source.bodies.items() if b.mass > 0.0 and name in source.joints}
    h = 1e-4
    poses = [source.pose({n: s(time_s + dt) for n, s in splines.items()}, list(bodies), time_s.size) for dt in (0.0, h, -h)]
    gravity = np.array([0.0, -9.80665, 0.0])
    force, moment = np.zeros((time_s.size, 3)), np.zeros((time_s.size, 3))
    for name, body in bodies.items():
        if name == "torso" and hat is not None:
            mass, inertia = hat.mass, hat.inertia
            points = [P["pelvis"][1] + P["pelvis"][0] @ ljc_in_source_pelvis + P["torso"][0] @ hat.com for P in poses]
        else:
            mass, inertia = body.mass, body.inertia
            points = [P[name][1] + P[name][0] @ body.com for P in poses]
        (R0, Rp, Rm), (x0, xp, xm) = [P[name][0] for P in poses], points
        a = (xp - 2.0 * x0 + xm) / h**2
        Rd, Rdd = (Rp - Rm) / (2.0 * h), (Rp - 2.0 * R0 + Rm) / h**2
        W = Rd @ np.swapaxes(R0, 1, 2)  # skew(omega)
        Wd = Rdd @ np.swapaxes(R0, 1, 2) + Rd @ np.swapaxes(Rd, 1, 2)  # skew(alpha)
        omega, alpha = (np.stack([X[:, 2, 1], X[:, 0, 2], X[:, 1, 0]], 1) for X in (W, Wd))
        I = R0 @ inertia @ np.swapaxes(R0, 1, 2)
        f = mass * (a - gravity)
        force += f
        moment += (np.einsum("nij,nj->ni", I, alpha) + np.cross(omega, np.einsum("nij,nj->ni", I, omega)) + np.cross(x0, f))
    wrenches = wrenches_from_external_forces(loads, time_s, None)
    force -= sum(w.force for w in wrenches)
    moment -= sum(w.moment for w in wrenches)
    origin = poses[0]["pelvis"][1]
    angles = np.stack([splines[n](time_s) for n in ("pelvis_tilt", "pelvis_list", "pelvis_rotation")], 1)
    return force, np.einsum("nij,ni->nj", lumbar_joint_axes(angles), moment - np.cross(origin, force))


def _reconstruction(folder: Path, source, model, loads, reference) -> list[dict]:
    """Where the gap to OpenSim comes from: OpenSim's model through lbmsk's filter (does the pipeline
    reproduce OpenSim's ID?), and the same with lbmsk's HAT in place of OpenSim's torso."""
    from lbmsk.io.storage_reader import read_storage

    storage = read_storage(folder / ID_KINEMATICS)
    coordinates = {n: np.radians(storage.data[:, i]) if source.coordinates[n].rotational else storage.data[:, i]
                   for i, n in enumerate(storage.column_names) if n in source.coordinates}
    keep = (storage.time >= ID_TIME_RANGE[0] - 1e-9) & (storage.time <= ID_TIME_RANGE[1] + 1e-9)
    a = model.anthropometry
    hip_mid = 0.5 * (a.hip_joint_centre("r") + a.hip_joint_centre("l"))
    hip_mid_source = 0.5 * (source.joints["femur_r"].parent_p_F + source.joints["femur_l"].parent_p_F)
    rows = []
    for label, hat in (("OpenSim's bodies", None), ("OpenSim's bodies, lbmsk's HAT for the torso", a.upper_body)):
        force, moment = _newton_euler_about_origin(source, coordinates, storage.time, loads, hat, hip_mid_source - hip_mid)
        force, moment = force[keep], moment[keep]
        rows.append({"variant": label, "rms": {n: _rms(v) for n, v in zip(PELVIS, [*force.T, *moment.T])},
                     "tilt_mean": float(moment[:, 0].mean()),
                     "rms_difference_to_opensim_id": {n: _rms(v - reference.column(_label(i, n)))
                                                      for i, (n, v) in enumerate(zip(PELVIS, [*force.T, *moment.T]))}})
    return rows


def run(args: argparse.Namespace) -> dict:
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.io.osim_model import read_osim_model
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.model.multibody import build_model
    from lbmsk.model.source_mapping import source_upper_body

    quiet_warnings()
    folder = data_folder(args, GAIT2354)
    model = build_model(subject(upper_body=True))
    source = read_osim_model(folder / ID_MODEL)
    loads = read_external_loads(folder / ID_LOADS)
    reference = read_storage(folder / ID_RESULT)
    plain = read_motion(folder / ID_KINEMATICS, model, profile="opensim")
    mapped = read_motion(folder / ID_KINEMATICS, model, profile="opensim", source_model=folder / ID_MODEL)
    a = model.anthropometry
    torso = source_upper_body(source, {s: a.hip_joint_centre(s) for s in "rl"})
    origin = _source_origin_in_pelvis(source, model)
    variants = [("welded", dataclasses.replace(plain, lumbar=None), None), ("lumbar columns", plain, None),
                ("source model", mapped, None), ("source model + source torso", mapped, torso)]
    filters = [True, False]
    if args.quick:
        variants, filters = variants[1:3], [True]
    osim = {name: _rms(reference.column(_label(i, name))) for i, name in enumerate(PELVIS)}
    osim_tilt_mean = float(np.mean(reference.column("pelvis_tilt_moment")))
    osim_lumbar = {name: reference.column(f"{name}_moment") for name in LUMBAR}
    rows = []
    for filter_loads in filters:
        for label, motion, hat in variants:
            start = time.perf_counter()
            result = inverse_dynamics(model, motion, loads, ID_LOWPASS_HZ, filter_loads=filter_loads,
                                      time_range=ID_TIME_RANGE, upper_body=hat)
            seconds = time.perf_counter() - start
            if result.time.size != reference.time.size or not np.allclose(result.time, reference.time, atol=1e-6):
                raise SystemExit(f"time bases differ: {result.time.size} vs {reference.time.size} frames")
            res = result.pelvis_residuals
            about_o = _moments_about(model, result, origin)
            row = {"variant": label, "filter_loads": filter_loads, "id_s": seconds,
                   "rms": {name: _rms(res[:, i]) for i, name in enumerate(PELVIS)},
                   "tilt_mean": float(res[:, 3].mean()),
                   "rms_about_opensim_origin": {name: _rms(about_o[:, k]) for k, name in enumerate(PELVIS[3:])},
                   "tilt_mean_about_opensim_origin": float(about_o[:, 0].mean())}
            row["ratio"] = {name: row["rms"][name] / osim[name] for name in PELVIS}
            row["meets_target"] = bool(max(row["ratio"].values()) <= TARGET_RATIO
                                       and abs(row["tilt_mean"] - osim_tilt_mean) <= TARGET_TILT_MEAN_NM)
            if result.lumbar_moments is not None:
                row["lumbar"] = {name: {"mean": float(result.lumbar_moments[:, k].mean()),
                                        "rms": _rms(result.lumbar_moments[:, k]),
                                        "rms_difference": _rms(result.lumbar_moments[:, k] - osim_lumbar[name]),
                                        "r": float(np.corrcoef(result.lumbar_moments[:, k], osim_lumbar[name])[0, 1])}
                                 for k, name in enumerate(LUMBAR)}
            rows.append(row)
    hat = a.upper_body
    recon = [] if args.quick else _reconstruction(folder, source, model, loads, reference)
    return {"rows": rows, "reconstruction": recon, "opensim": {"rms": osim, "tilt_mean": osim_tilt_mean,
                                      "lumbar": {n: {"mean": float(v.mean()), "rms": _rms(v)} for n, v in osim_lumbar.items()}},
            "upper_body": {"lbmsk": {"mass_kg": hat.mass, "com_m": hat.com.tolist(), "joint_centre_m": list(hat.joint_centre),
                                     "inertia_diag_kgm2": np.diag(hat.inertia).tolist()},
                           "source_torso": {"mass_kg": torso.mass, "com_m": torso.com.tolist(),
                                            "joint_centre_m": list(torso.joint_centre),
                                            "inertia_diag_kgm2": np.diag(torso.inertia).tolist()},
                           "opensim_pelvis_origin_in_lbmsk_pelvis_m": origin.tolist()},
            "machine": {"python": platform.python_version(), "platform": platform.platform()}}


def report(out: dict) -> None:
    osim = out["opensim"]
    head = " | ".join(f"{n.removeprefix('pelvis_')}" for n in PELVIS)
    print(f"pelvis residual RMS (N; N*m) and x OpenSim; target <= {TARGET_RATIO}x and mean tilt within "
          f"{TARGET_TILT_MEAN_NM:g} N*m of OpenSim's")
    print(f"| variant | loads | {head} | mean tilt | target | tilt, list, rot. about OpenSim's origin | mean tilt there |")
    print("|---|---|" + "---:|" * 6 + "---:|---|---|---:|")
    print("| OpenSim 4.6 ID | unfiltered | " + " | ".join(f"{osim['rms'][n]:.1f}" for n in PELVIS)
          + f" | {osim['tilt_mean']:.1f} | | | |")
    for row in out["rows"]:
        cells = " | ".join(f"{row['rms'][n]:.1f} ({row['ratio'][n]:.2f})" for n in PELVIS)
        about = ", ".join(f"{row['rms_about_opensim_origin'][n]:.1f}" for n in PELVIS[3:])
        print(f"| {row['variant']} | {'6 Hz' if row['filter_loads'] else 'unfiltered'} | {cells} | {row['tilt_mean']:.1f} | "
              f"{'met' if row['meets_target'] else 'missed'} | {about} | {row['tilt_mean_about_opensim_origin']:.1f} |")
    print("\nlumbar moments (N*m): mean / RMS, RMS difference and r against OpenSim's")
    print("OpenSim: " + "; ".join(f"{n} {v['mean']:.1f} / {v['rms']:.1f}" for n, v in osim["lumbar"].items()))
    for row in out["rows"]:
        if "lumbar" in row:
            print(f"{row['variant']} ({'6 Hz' if row['filter_loads'] else 'unfiltered'} loads): " + "; ".join(
                f"{n} {v['mean']:.1f} / {v['rms']:.1f}, diff {v['rms_difference']:.1f}, r {v['r']:.2f}"
                for n, v in row["lumbar"].items()))
    if out["reconstruction"]:
        print("\nOpenSim's model through lbmsk's filter (Newton-Euler of every body, unfiltered loads; moments about "
              "OpenSim's pelvis origin)")
        for row in out["reconstruction"]:
            print(f"{row['variant']}: RMS " + ", ".join(f"{n.removeprefix('pelvis_')} {row['rms'][n]:.1f}" for n in PELVIS)
                  + f"; mean tilt {row['tilt_mean']:.1f}; RMS difference to OpenSim's ID: "
                  + ", ".join(f"{row['rms_difference_to_opensim_id'][n]:.1f}" for n in PELVIS))
    ub = out["upper_body"]
    print("\nupper body: lbmsk HAT", json.dumps(ub["lbmsk"]), "\n  source torso", json.dumps(ub["source_torso"]),
          "\n  OpenSim's pelvis origin in lbmsk's pelvis frame", ub["opensim_pelvis_origin_in_lbmsk_pelvis_m"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--quick", action="store_true", help="only the two target rows, lbmsk's default load filter")
    parser.add_argument("--json", type=Path, help="write the figures as JSON")
    args = parser.parse_args()
    start = time.perf_counter()
    out = run(args)
    out["wall_s"] = time.perf_counter() - start
    report(out)
    print(f"\nwall {out['wall_s']:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
