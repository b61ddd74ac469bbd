"""Solve time per NMPC control step (lbmsk.control.nmpc) for horizons of 10, 20 and 40 nodes at a
10 ms control period; target: real-time factor >= 1 at 20 nodes (every step within the period).

Scenario (as tests/unit/control/test_nmpc.py): a male subject (25 y, 1.80 m, 80 kg), pelvis fixed, the right hip
flexion, knee and ankle free (the other joints held); the reference is lbmsk's own forward
simulation of known excitations over 0.4 s (a 58° hip flexion with a 100° knee flexion at the
default amplitudes); node spacing h = 10 ms = the period, so the horizons are 0.1, 0.2 and 0.4 s.
Each step: at most ``--max-iter`` Gauss-Newton SQP iterations on HPIPM, warm-started from the
shifted previous plan; ``--compile`` (default on) generates and compiles C for the constraint
Jacobian first. ``--all-joints`` frees all 14 joints instead (56 states, 42 inputs per stage).

Reported per horizon: wall-clock solve time per step (median, max; what real time is judged by),
its split into constraint evaluation and QP, process CPU time per step (median, max: the solve time
without the other processes' load), the real-time factor period / solve time (median step and
slowest step), SQP iterations, tracking RMS (deg) and QP failures; the machine's load (``uptime``)
before and after. Nothing is asserted.

    python benchmarks/bench_nmpc.py [--nodes 10 20 40] [--max-iter 1] [--no-compile] [--json out.json]

Measured (2026-12, 2 shared cores at load 9-13 from other jobs, three runs; max_iter 1, compiled):
wall-clock solve per step, median (max), ms -- N=10: 10.7-13.8 (19-41), N=20: 20.7-32.2 (34-47),
N=40: 29-60 (35-77); process CPU time per step, median, ms -- N=10: 3.2-7.0, N=20: 6.7-13.8,
N=40: 10.8-25.0; HPIPM is ~90 % of it (constraint evaluation 0.5-2 ms compiled, 3 ms in CasADi's
virtual machine). Real-time factor at 20 nodes: 0.31-0.48 wall-clock, 0.72-1.48 on CPU time; RMS
tracking error 0.09-0.36 deg in every run. All 14 joints free (--all-joints --no-compile, N=10):
349 ms wall, 72 ms CPU per step.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _quick import add_quick, apply_quick, exit_code  # noqa: E402

from lbmsk import Subject  # noqa: E402
from lbmsk.control.nmpc import NMPCProblem, Reference, solve_nmpc  # noqa: E402
from lbmsk.control.plant import Plant  # noqa: E402
from lbmsk.model.coordinates import JOINT_NAMES, PELVIS_NAMES  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402

PERIOD = 0.01
DURATION = 0.4
THREE = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")


def reference(model, params, free) -> Reference:
    held = list(PELVIS_NAMES) + [c for c in JOINT_NAMES if c not in free]
    plant = Plant(model, params, np.zeros(20), locked=held)
    hip, knee, ankle = (JOINT_NAMES.index(c) for c in THREE)
    times, q = [0.0], [plant.state[0]]
    for k in range(int(round(DURATION / PERIOD))):
        phase = 2.0 * math.pi * k * PERIOD / DURATION
        u = np.full((2, 14), 0.02)
        u[0, hip], u[1, knee], u[0, ankle] = 0.15 + 0.1 * math.sin(phase), 0.10 + 0.08 * math.sin(phase + 1.0), 0.05 + 0.03 * math.sin(phase)
        plant.step(u, PERIOD)
        times.append(plant.time)
        q.append(plant.state[0])
    return Reference(np.array(times), np.array(q))


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return "load: " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[10, 20, 40])
    parser.add_argument("--max-iter", type=int, default=1, help="SQP iterations per step (default 1: real-time iteration)")
    parser.add_argument("--no-compile", action="store_true")
    parser.add_argument("--all-joints", action="store_true", help="free all 14 joints")
    parser.add_argument("--json", type=Path)
    add_quick(parser, nodes=[5], no_compile=True)
    args = apply_quick(parser.parse_args(argv))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.80, 80.0, dominant="right")
    model, params = build_model(subject), mtg_parameters(subject)
    free = tuple(JOINT_NAMES) if args.all_joints else THREE
    ref = reference(model, params, THREE)
    load_before = uptime()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; {load_before}")
    print(f"free joints: {len(free)}; period {PERIOD * 1e3:g} ms; max_iter {args.max_iter}; compile {not args.no_compile}")
    rows = []
    for nodes in args.nodes:
        problem = NMPCProblem(model, params, ref, horizon=nodes * PERIOD, period=PERIOD, nodes=nodes, coordinates=free,
                              max_iter=args.max_iter, compile=not args.no_compile)
        start = time.perf_counter()
        result = solve_nmpc(problem)
        wall = time.perf_counter() - start
        steady = slice(1, None)  # the first step is a cold start with a larger budget: reported apart
        solve, cpu = result.solve_s[steady], result.cpu_s[steady]
        row = {"nodes": nodes, "horizon_s": nodes * PERIOD, "setup_s": result.setup_s, "run_s": wall,
               "first_step_s": float(result.solve_s[0]),
               "solve_ms": {"median": 1e3 * float(np.median(solve)), "max": 1e3 * float(np.max(solve))},
               "eval_ms_median": 1e3 * float(np.median(result.eval_s[steady])),
               "qp_ms_median": 1e3 * float(np.median(result.qp_s[steady])),
               "cpu_ms": {"median": 1e3 * float(np.median(cpu)), "max": 1e3 * float(np.max(cpu))},
               "real_time_factor": {"median": PERIOD / float(np.median(solve)), "worst": PERIOD / float(np.max(solve))},
               "real_time_factor_cpu": {"median": PERIOD / float(np.median(cpu)), "worst": PERIOD / float(np.max(cpu))},
               "iterations_median": float(np.median(result.iterations)), "failed_steps": result.failures,
               "rms_error_deg": result.rms_error_deg()}
        rows.append(row)
        print(f"N={nodes:3d}: solve {row['solve_ms']['median']:7.2f} ms median, {row['solve_ms']['max']:7.2f} ms max "
              f"(eval {row['eval_ms_median']:.2f} + QP {row['qp_ms_median']:.2f} ms); CPU {row['cpu_ms']['median']:.2f} / "
              f"{row['cpu_ms']['max']:.2f} ms; RTF {row['real_time_factor']['median']:.2f} median, "
              f"{row['real_time_factor']['worst']:.2f} worst (CPU: {row['real_time_factor_cpu']['median']:.2f}, "
              f"{row['real_time_factor_cpu']['worst']:.2f}); setup {row['setup_s']:.1f} s; failures {row['failed_steps']}; "
              f"RMS deg " + ", ".join(f"{k} {v:.2f}" for k, v in row["rms_error_deg"].items()), flush=True)
    load_after = uptime()
    print(load_after)
    if args.json:
        args.json.write_text(json.dumps({"load_before": load_before, "load_after": load_after, "free": list(free),
                                         "max_iter": args.max_iter, "compile": not args.no_compile, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
