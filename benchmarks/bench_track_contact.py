"""``lbmsk track --contact`` on the real Gait2354 walk (0.4-1.6 s): the ground reactions come from
foot-floor contact (:mod:`lbmsk.dynamics.foot_contact`) and the measured ones are tracked (weight
``ground_reaction``), against the targets of issue 28: vertical force r >= 0.9 against the measured
per foot and RMS <= 10 % body weight, joint tracking RMS <= 3 deg, pelvis residual force RMS <= 5 %
body weight, <= 60 s wall with ``--compile`` cached.

    python benchmarks/bench_track_contact.py [--nodes 50] [--no-compile] [--quick] [--json out.json]

``--quick``: 0.4-1.0 s at 15 intervals, without compiling (a smoke run of the same pipeline).
The subject of ``_gait_data`` with the upper body, the reference filtered at 6 Hz as OpenSim's ID
setup does. Figures: benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from _gait_data import GAIT2354, ID_KINEMATICS, ID_LOADS, ID_LOWPASS_HZ, ID_MODEL, add_data_argument, data_folder, quiet_warnings, subject

WINDOW = (0.4, 1.6)
QUICK_WINDOW = (0.4, 1.0)


def run(folder: Path, nodes: int, window: tuple[float, float], compile: bool, weights=None, ipopt=None,
        max_iter: int = 1000) -> dict:
    from lbmsk.control.track import solve_tracking, tracking_problem
    from lbmsk.dynamics.foot_contact import model_contact
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model

    model = build_model(subject(upper_body=True))
    start, cpu = time.perf_counter(), time.process_time()
    motion = read_motion(folder / ID_KINEMATICS, model, profile="opensim", source_model=folder / ID_MODEL)
    problem = tracking_problem(model, motion, read_external_loads(folder / ID_LOADS), nodes=nodes, time_range=window,
                               lowpass=ID_LOWPASS_HZ, contact=model_contact(model), weights=weights, max_iter=max_iter)
    problem.ipopt_options.update(ipopt or {})
    setup = time.perf_counter() - start
    problem.compile = compile
    result = solve_tracking(problem)
    summary = result.summary()
    joints = {k: v for k, v in summary["tracking_rms"].items() if k not in ("unit", "pelvis_tx", "pelvis_ty", "pelvis_tz")}
    bw = problem.body_weight_n
    residual_rms = np.sqrt(np.mean(result.residuals[:, :3] ** 2, axis=0))
    return {"nodes": nodes, "window_s": list(window), "compile": compile, "status": result.status,
            "iterations": result.iterations, "setup_s": setup, "build_s": result.timing["build_s"],
            "solve_s": result.timing["solve_s"], "total_s": setup + result.wall_time_s,
            "cpu_s": time.process_time() - cpu,  # this process's CPU time: the wall time on a shared machine says little
            "pelvis_shift_m": problem.pelvis_shift_m, "ground_reactions": summary["ground_reactions"]["feet"],
            "joint_tracking_rms_max_deg": max(joints.values()), "joint_tracking_rms_deg": joints,
            "pelvis_residual_force_rms_percent_bw": (100.0 * residual_rms / bw).tolist(),
            "pelvis_residual_moment_rms_Nm": np.sqrt(np.mean(result.residuals[:, 3:] ** 2, axis=0)).tolist()}


def verdict(out: dict) -> list[str]:
    lines = []
    for body, foot in out["ground_reactions"].items():
        lines.append(f"{body}: vertical r {foot['vertical_r']:.3f} (target >= 0.9), RMS {foot['vertical_rms_percent_bw']:.1f} % BW "
                     f"(target <= 10), force RMS {foot['force_rms_percent_bw']:.1f} % BW, peak {foot['peak_vertical_percent_bw']:.0f} % BW")
    lines.append(f"joint tracking RMS max {out['joint_tracking_rms_max_deg']:.2f} deg (target <= 3)")
    lines.append("pelvis residual force RMS " + ", ".join(f"{v:.2f}" for v in out["pelvis_residual_force_rms_percent_bw"])
                 + " % BW (target <= 5)")
    lines.append(f"{out['status']}, {out['iterations']} iterations, set-up {out['setup_s']:.1f} s, build {out['build_s']:.1f} s, "
                 f"IPOPT {out['solve_s']:.1f} s, total {out['total_s']:.1f} s (target <= 60 s with --compile cached), "
                 f"CPU {out['cpu_s']:.1f} s; "
                 f"pelvis shift {1000 * out['pelvis_shift_m']:+.1f} mm")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_data_argument(parser)
    parser.add_argument("--nodes", type=int, default=50)
    parser.add_argument("--no-compile", action="store_true")
    parser.add_argument("--quick", action="store_true", help="0.4-1.0 s at 15 intervals, not compiled")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--max-iter", type=int, default=1000)
    parser.add_argument("--ipopt", action="append", default=[], metavar="KEY=VALUE", help="an IPOPT option (repeatable)")
    args = parser.parse_args(argv)
    quiet_warnings()
    folder = data_folder(args, GAIT2354)
    ipopt = {}
    for item in args.ipopt:
        key, _, value = item.partition("=")
        ipopt[key] = float(value) if value.replace(".", "", 1).replace("e-", "", 1).isdigit() else value
    if args.quick:
        out = run(folder, 15, QUICK_WINDOW, compile=False, ipopt=ipopt, max_iter=args.max_iter)
    else:
        out = run(folder, args.nodes, WINDOW, compile=not args.no_compile, ipopt=ipopt, max_iter=args.max_iter)
    for line in verdict(out):
        print(line)
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
