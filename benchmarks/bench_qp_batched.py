#!/usr/bin/env python3
"""qp-batched static optimisation on 10,000 synthetic frames (bench_so.py's random frames: angles
in the range of motion, reserves on some DoFs): frames/s with lbmsk's OSQP settings against
(a) the same solve with OSQP's default termination-check interval (25 iterations, lbmsk 0.1's
setting), which must give the same bits, and (b) lbmsk before issue 16's last round: all frames in
one OSQP problem, with OSQP's scaling (Ruiz equilibration); alternating, medians; the phases OSQP
reports, summed over its problems (setup = OSQP.setup(), scaling + KKT ordering and factorisation,
or OSQP.update(), a refactorisation in the same pattern, timed around the call; ADMM iterations and
polishing = a second factorisation as OSQP reports them), and the rest of the call (problem
building, the closed-form warm start, unpacking).

    python benchmarks/bench_qp_batched.py [--frames 10000] [--repeats 5] [--json OUT.json]

Wall and CPU time (``time.process_time``; OSQP runs on one thread, so on a machine shared with
other jobs the CPU time is what the solve itself costs). Target: >= 20,000 frames/s. Asserts
nothing about timings.

Measured (issue 16, 2 shared cores, load 3.2-3.6; see benchmarks/README.md): problems of 1,000
frames instead of one of 10,000 (the same bits: the factorisations cost the same per frame, in
cache), one solver per problem size refactorised by OSQP.update() (the same bits), and no OSQP
scaling when the problem is separable (the warm start is the optimum; the answer moves by at most
2.2e-16) took OSQP's setup from 0.40-0.52 s to 0.08 s; polish (0.20-0.27 s, must stay on) is now
the largest phase; building the matrices was never the cost. 9,200-12,100 -> 20,700-27,700 frames/s
wall, 18,700 -> 41,500 frames per CPU s.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_so  # noqa: E402
import numpy as np  # noqa: E402
import osqp  # noqa: E402
from _quick import add_quick, apply_quick, exit_code  # noqa: E402

from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402
from lbmsk.optimisation import batched, solve  # noqa: E402

PHASES: list[dict] = []  # one per OSQP solve
_setup, _update, _solve = osqp.OSQP.setup, osqp.OSQP.update, osqp.OSQP.solve
_SETUP_S = [0.0]  # time of the setup() or update() before the next solve


def _timed(method):
    def call(self, *args, **kwargs):
        start = time.perf_counter()
        out = method(self, *args, **kwargs)
        _SETUP_S[0] += time.perf_counter() - start
        return out
    return call


def _recording_solve(self, *args, **kwargs):
    result = _solve(self, *args, **kwargs)
    info = result.info
    PHASES.append({"iterations": int(info.iter), "setup_s": _SETUP_S[0], "solve_s": float(info.solve_time),
                   "polish_s": float(info.polish_time)})
    _SETUP_S[0] = 0.0
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path)
    add_quick(parser, frames=200, repeats=1)
    args = apply_quick(parser.parse_args())
    warnings.simplefilter("ignore")
    params = mtg_parameters(bench_so.quiet_subject(**bench_so.BENCH_SUBJECT))
    problem = bench_so.synthetic_frames(params, args.frames)["problem"]
    osqp.OSQP.setup, osqp.OSQP.update, osqp.OSQP.solve = _timed(_setup), _timed(_update), _recording_solve
    current = {"SEPARABLE_CHECK_TERMINATION": batched.SEPARABLE_CHECK_TERMINATION,
               "SEPARABLE_SETTINGS": batched.SEPARABLE_SETTINGS, "FRAMES_PER_PROBLEM": batched.FRAMES_PER_PROBLEM}
    variants = {"lbmsk (check every iteration)": current,
                "OSQP default interval (25)": {**current, "SEPARABLE_CHECK_TERMINATION": 25},
                "before: one problem, scaling": {**current, "SEPARABLE_SETTINGS": {}, "FRAMES_PER_PROBLEM": 10**9}}
    times: dict[str, list[float]] = {name: [] for name in variants}
    cpu: dict[str, list[float]] = {name: [] for name in variants}
    phases: dict[str, list[dict]] = {name: [] for name in variants}
    solutions = {}
    load_before = os.getloadavg()
    solve(problem, "qp-batched")  # warm up (imports, allocator)
    for _ in range(args.repeats):
        for name, overrides in variants.items():
            for attribute, value in overrides.items():
                setattr(batched, attribute, value)
            PHASES.clear()
            start, start_cpu = time.perf_counter(), time.process_time()
            solutions[name] = solve(problem, "qp-batched")
            times[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
            summed = {key: sum(p[key] for p in PHASES) for key in ("setup_s", "solve_s", "polish_s")}
            summed["iterations"] = max(p["iterations"] for p in PHASES)
            summed["problems"] = len(PHASES)
            summed["outside_osqp_s"] = times[name][-1] - summed["setup_s"] - summed["solve_s"] - summed["polish_s"]
            phases[name].append(summed)
    for attribute, value in current.items():
        setattr(batched, attribute, value)
    load_after = os.getloadavg()
    a, b, before = solutions.values()
    identical = bool(np.array_equal(a.activations, b.activations) and np.array_equal(a.reserves, b.reserves))
    moved = float(max(np.abs(a.activations - before.activations).max(), np.abs(a.reserves - before.reserves).max()))
    print(f"{args.frames} frames, {args.repeats} alternating runs; load average before {load_before[0]:.2f}, "
          f"after {load_after[0]:.2f} ({os.cpu_count()} CPUs)")
    result = {"frames": args.frames, "load_before": load_before, "load_after": load_after, "identical": identical,
              "max_difference_from_before": moved, "variants": {}}
    for name in variants:
        median, median_cpu = statistics.median(times[name]), statistics.median(cpu[name])
        ph = {key: statistics.median(p[key] for p in phases[name]) for key in phases[name][0]}
        result["variants"][name] = {"median_s": median, "frames_per_s": args.frames / median, "times_s": times[name],
                                    "median_cpu_s": median_cpu, "frames_per_cpu_s": args.frames / median_cpu,
                                    "osqp_phases_median": ph}
        print(f"  {name:32s} {median:.3f} s  {args.frames / median:9,.0f} frames/s (CPU {median_cpu:.3f} s: "
              f"{args.frames / median_cpu:,.0f} frames per CPU s)\n      OSQP ({ph['problems']:.0f} problems, at most "
              f"{ph['iterations']:.0f} iterations): setup {ph['setup_s']:.3f} s, ADMM {ph['solve_s']:.3f} s, "
              f"polish {ph['polish_s']:.3f} s; outside OSQP (build, warm start, unpack) {ph['outside_osqp_s']:.3f} s")
    names = list(variants)
    ratio = result["variants"][names[1]]["median_s"] / result["variants"][names[0]]["median_s"]
    result["speedup"] = ratio
    result["speedup_over_before"] = result["variants"][names[2]]["median_s"] / result["variants"][names[0]]["median_s"]
    print(f"check every iteration: speed-up {ratio:.2f}x, same activations and reserves bit for bit: {identical}")
    print(f"over before: speed-up {result['speedup_over_before']:.2f}x, max |difference| of activations and "
          f"reserves {moved:.1e}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
