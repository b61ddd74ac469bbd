"""``lbmsk track`` on the shared Gait2354 walk with the upper body welded (the trunk at its neutral
posture, ~19 deg off OpenSim's) against the upper body on the prescribed lumbar joint (the walk's own
lumbar angles): pelvis residual RMS and peak (N*m, % body weight x height), pelvis drift (max |q - q_ref|
of the pelvis translations, cm) and tracking RMS of the hip, knee and ankle (deg). TARGET (issue 25):
with the lumbar joint, pelvis_tilt residual RMS <= 10 N*m and hip, knee, ankle tracking RMS <= 2 deg.

The welded run is the same problem with ``lumbar_posture=0`` forced through a motion without lumbar
angles (the branch at zero is the welded model to 1e-9, tests/unit/codegen/test_lumbar_branch.py).

    python benchmarks/bench_track_lumbar.py [--quick] [--nodes N] [--lumbar-only] [--json out.json]

``--quick``: 0.6-1.2 s at 20 intervals (tests/real_data/test_real_track_lumbar.py's window); default
the whole 0.4-1.6 s at 50. Numbers: benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from _gait_data import GAIT2354, ID_KINEMATICS, ID_LOADS, ID_MODEL, add_data_argument, data_folder, quiet_warnings, subject

JOINTS = tuple(f"{j}_{s}" for s in "rl" for j in ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle"))


def walk_motion(folder: Path, model):
    """The walk mapped through its own .osim, with the motion's lumbar angles (Motion.lumbar, from the
    source model's torso relative to its pelvis)."""
    from lbmsk.io.motion import read_motion

    motion = read_motion(folder / ID_KINEMATICS, model, profile="opensim", source_model=folder / ID_MODEL)
    if motion.lumbar is None:
        raise SystemExit("read_motion gave no lumbar angles for the walk")
    return motion


def run(model, motion, loads, nodes: int, window: tuple[float, float]) -> dict:
    from lbmsk.control.track import solve_tracking, tracking_problem
    from lbmsk.model.coordinates import COORDINATE_NAMES

    start = time.perf_counter()
    problem = tracking_problem(model, motion, loads, nodes=nodes, time_range=window)
    result = solve_tracking(problem)
    summary = result.summary()
    rms = result.tracking_rms()
    drift = np.abs(result.q[:, :3] - problem.q_ref[:, :3]).max(axis=0)
    moments = {name: summary["residuals"][name] for name in ("pelvis_tilt", "pelvis_list", "pelvis_rotation")}
    return {
        "status": result.status, "iterations": result.iterations, "wall_s": time.perf_counter() - start,
        "lumbar_source": problem.lumbar_source,
        "pelvis_moment_residuals": {k: {"rms_Nm": v["rms"], "peak_Nm": v["peak"],
                                        "rms_percent_bw_height": v["rms_percent_body_weight_height"]} for k, v in moments.items()},
        "pelvis_force_residual_rms_N": {k: summary["residuals"][k]["rms"] for k in ("pelvis_tx", "pelvis_ty", "pelvis_tz")},
        "pelvis_drift_cm": {k: float(100 * d) for k, d in zip(COORDINATE_NAMES[:3], drift)},
        "tracking_rms_deg": {k: rms[k] for k in JOINTS},
        "tracking_rms_max_deg": max(rms[k] for k in JOINTS),
        "lumbar": summary["lumbar"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--quick", action="store_true", help="0.6-1.2 s at 20 intervals")
    parser.add_argument("--nodes", type=int, help="mesh intervals (default 20 quick, 50 otherwise)")
    parser.add_argument("--json", type=Path, help="write the numbers here")
    parser.add_argument("--lumbar-only", action="store_true", help="skip the welded run (on the whole walk at 50 "
                        "intervals it takes IPOPT 1000 iterations)")
    args = parser.parse_args()
    quiet_warnings()
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.model.multibody import build_model

    folder = data_folder(args, GAIT2354)
    window = (0.6, 1.2) if args.quick else (0.4, 1.6)
    nodes = args.nodes or (20 if args.quick else 50)
    model = build_model(subject(upper_body=True))
    motion = walk_motion(folder, model)
    loads = read_external_loads(folder / ID_LOADS)
    out = {"window_s": window, "nodes": nodes}
    cases = ("lumbar",) if args.lumbar_only else ("welded", "lumbar")
    if not args.lumbar_only:
        out["welded"] = run(model, dataclasses.replace(motion, lumbar=None), loads, nodes, window)
    out["lumbar"] = run(model, motion, loads, nodes, window)
    for name in cases:
        r = out[name]
        tilt = r["pelvis_moment_residuals"]["pelvis_tilt"]
        print(f"{name:7s} {r['status']}, {r['iterations']} it, {r['wall_s']:.1f} s: pelvis_tilt residual RMS "
              f"{tilt['rms_Nm']:.1f} N*m ({tilt['rms_percent_bw_height']:.2f} % BW*h), peak {tilt['peak_Nm']:.1f}; "
              f"list {r['pelvis_moment_residuals']['pelvis_list']['rms_Nm']:.1f}, rotation "
              f"{r['pelvis_moment_residuals']['pelvis_rotation']['rms_Nm']:.1f} N*m RMS; drift (cm) "
              + ", ".join(f"{v:.2f}" for v in r["pelvis_drift_cm"].values())
              + f"; hip/knee/ankle RMS max {r['tracking_rms_max_deg']:.2f} deg")
    lumbar = out["lumbar"]
    tilt = lumbar["pelvis_moment_residuals"]["pelvis_tilt"]["rms_Nm"]
    print(f"TARGET pelvis_tilt RMS <= 10 N*m: {tilt:.1f} ({'met' if tilt <= 10 else 'MISSED'}); "
          f"tracking <= 2 deg: {lumbar['tracking_rms_max_deg']:.2f} ({'met' if lumbar['tracking_rms_max_deg'] <= 2 else 'MISSED'})")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
