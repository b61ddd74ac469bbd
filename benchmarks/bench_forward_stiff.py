#!/usr/bin/env python3
"""Forward simulation of the excitation-driven model at strong constant activations: fixed-step
RK4 at 1 kHz (lbmsk's simulate(), Pinocchio ABA + numba kernels) against scipy's implicit Radau
and BDF with the exact (CasADi AD) Jacobian of the right-hand side
(lbmsk.codegen.compiled_forward.StiffExcitationSolver; its one-off build, a few seconds, is
reported apart) evaluated by CasADi's SX virtual machine and, with --compiled, as generated C
(StiffExcitationSolver(compiled=True): the right-hand side and the 164,000-instruction Jacobian
compiled once at -O1 into --cache-dir, under a minute; the first build is reported apart), and
the same Radau with scipy's finite-difference Jacobian (simulate(..., Integrator("Radau"))); with
--compiled also the fixed-step Rosenbrock method ROS2 at 1 kHz in generated C
(lbmsk.codegen.compiled_rosenbrock: the whole run one call; Jacobian every step, and kept for 10
steps), best of 5 runs. Accuracy: max |q - q_ref| over
the run (q in rad and m), the reference being Radau with the AD Jacobian at rtol = atol = 1e-10
(checked against LSODA at 1e-10). Scenario as bench_simulation.py's stability check: male 25 y,
1.80 m, 80 kg, from the neutral posture at rest with a(0) = u, constant u on all 28 MTGs, free
flight, 0.3 s.

    python benchmarks/bench_forward_stiff.py [--levels 0.2 0.5 1.0] [--seconds 0.3] [--compiled]
        [--cache-dir DIR] [--json OUT.json]

Needs casadi (and a C compiler for --compiled). Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from _quick import add_quick, apply_quick, exit_code  # noqa: E402

from lbmsk.codegen.compiled_forward import StiffExcitationSolver
from lbmsk.codegen.compiled_rosenbrock import compiled_excitation_ros2
from lbmsk.dynamics.forward import simulate
from lbmsk.dynamics.integrators import Integrator
from lbmsk.errors import SimulationError
from lbmsk.model.multibody import build_model
from lbmsk.model.subject import Subject
from lbmsk.muscle.mtg_kernels import numba_available
from lbmsk.muscle.parameters import mtg_parameters


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", type=float, nargs="+", default=[0.2, 0.5, 1.0])
    parser.add_argument("--seconds", type=float, default=0.3)
    parser.add_argument("--compiled", action="store_true", help="also Radau/BDF with the right-hand side and Jacobian in generated C")
    parser.add_argument("--cache-dir", type=Path, help="where the compiled library is kept (default: a temporary folder)")
    parser.add_argument("--json", type=Path)
    add_quick(parser, levels=[0.5], seconds=0.02)
    args = apply_quick(parser.parse_args())
    warnings.simplefilter("ignore")
    subject = Subject("male", 25, 1.80, 80.0, dominant="right")
    model, params = build_model(subject), mtg_parameters(subject)
    T, dt = args.seconds, 1e-3
    x_rest = np.zeros(68)
    simulate(model, "excitation", lambda t: np.full((2, 14), 0.1), 0.01, params=params)  # numba warm-up
    rows = []
    start = time.perf_counter()
    stiff = StiffExcitationSolver(model.skeleton, params)
    build_s = time.perf_counter() - start
    solvers = {"SX VM": stiff}
    compiled_s = None
    if args.compiled:
        tmp = tempfile.TemporaryDirectory()
        start = time.perf_counter()
        solvers["C"] = StiffExcitationSolver(model.skeleton, params, compiled=True, cache_dir=args.cache_dir or tmp.name)
        compiled_s = time.perf_counter() - start
        n = int(round(T / dt))
        ros2 = {}
        for every in (1, 10):
            start = time.perf_counter()
            ros2[every] = compiled_excitation_ros2(model.skeleton, params, dt, n, jacobian_every=every, cache_dir=args.cache_dir or tmp.name)
            print(f"ROS2 (J every {every} steps) built (or loaded from the cache) in {time.perf_counter() - start:.1f} s")
    print(f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs); numba {'yes' if numba_available() else 'no'}; "
          f"{T:g} s simulated; AD right-hand side and Jacobian built in {build_s:.1f} s (once per subject)"
          + ("" if compiled_s is None else f"; generated C built (or loaded from the cache) in {compiled_s:.1f} s"))
    for level in args.levels:
        u = np.full((2, 14), level)
        x0 = x_rest.copy()
        x0[40:] = level
        ref = stiff.run(u, T, x0, rtol=1e-10, atol=1e-10)
        check = simulate(model, "excitation", lambda t, u=u: u, T, params=params, a0=u,
                         integrator=Integrator(method="LSODA", rtol=1e-10, atol=1e-10, output_dt=dt))
        cases = []
        start = time.perf_counter()
        try:
            r = simulate(model, "excitation", lambda t, u=u: u, T, params=params, a0=u, integrator=Integrator(method="rk4", dt=dt))
            cases.append(("rk4 1 kHz (simulate)", time.perf_counter() - start, r.q, r.nfev))
        except SimulationError as exc:
            cases.append(("rk4 1 kHz (simulate)", time.perf_counter() - start, None, str(exc)[:50]))
        for where, solver in solvers.items():
            for method in ("Radau", "BDF"):
                start = time.perf_counter()
                s = solver.run(u, T, x0, method=method, rtol=1e-6, atol=1e-8)
                cases.append((f"{method} rtol 1e-6 atol 1e-8, AD Jacobian, {where}", time.perf_counter() - start, s.x[:, :20],
                              f"{s.nfev} f, {s.njev} J, {s.nlu} LU"))
        for every, run in (ros2.items() if args.compiled else ()):
            wall = np.inf
            for _ in range(5):
                start = time.perf_counter()
                x = run.run(x0, np.full((run.n_steps, 56), level))
                wall = min(wall, time.perf_counter() - start)
            cases.append((f"ROS2 1 kHz, generated C, J every {every} step{'s' if every > 1 else ''}", wall,
                          np.vstack([x0[None], x])[:, :20], f"{run.n_steps // every} J"))
        start = time.perf_counter()
        try:
            r = simulate(model, "excitation", lambda t, u=u: u, T, params=params, a0=u,
                         integrator=Integrator(method="Radau", rtol=1e-6, atol=1e-8, output_dt=dt))
            cases.append(("Radau rtol 1e-6 atol 1e-8, finite-difference Jacobian (simulate)", time.perf_counter() - start,
                          r.q, r.nfev))
        except SimulationError as exc:
            cases.append(("Radau, finite-difference Jacobian (simulate)", time.perf_counter() - start, None, str(exc)[:50]))
        ref_q = ref.x[:, :20]
        print(f"\nu = a(0) = {level:g} (load {os.getloadavg()[0]:.2f}): reference Radau 1e-10 vs LSODA 1e-10 max |dq| = {np.abs(ref_q - check.q).max():.1e}")
        for label, wall, q, info in cases:
            err = None if q is None else float(np.abs(q - ref_q).max())
            rows.append({"level": level, "case": label, "wall_s": wall, "real_time_x": T / wall, "max_abs_q_error": err,
                         "info": info})
            print(f"  {label:66s} {1e3 * wall:9.1f} ms {T / wall:8.2f}x real time  max|q - ref| "
                  f"{'diverged' if err is None else f'{err:.2e}'}  ({info})")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
