#!/usr/bin/env python3
"""qp-batched static optimisation on 10,000 synthetic frames (bench_so.py's random frames: angles
in the range of motion, reserves on some DoFs): frames/s with lbmsk's OSQP settings against the
same solve with OSQP's default termination-check interval (25 iterations, lbmsk 0.1's setting),
alternating, medians; the phases OSQP reports (setup = scaling + KKT factorisation, ADMM
iterations, polishing = a second factorisation), and that the two give the same bits.

    python benchmarks/bench_qp_batched.py [--frames 10000] [--repeats 5] [--json OUT.json]

Wall and CPU time (``time.process_time``; OSQP runs on one thread, so on a machine shared with
other jobs the CPU time is what the solve itself costs). Target: >= 20,000 frames/s. Asserts
nothing about timings.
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

import numpy as np  # noqa: E402
import osqp  # noqa: E402

import bench_so  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402
from lbmsk.optimisation import batched, solve  # noqa: E402

PHASES: list[dict] = []
_solve = osqp.OSQP.solve


def _recording_solve(self, *args, **kwargs):
    result = _solve(self, *args, **kwargs)
    info = result.info
    PHASES.append({"iterations": int(info.iter), "setup_s": float(info.setup_time), "solve_s": float(info.solve_time),
                   "polish_s": float(info.polish_time)})
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    params = mtg_parameters(bench_so.quiet_subject(**bench_so.BENCH_SUBJECT))
    problem = bench_so.synthetic_frames(params, args.frames)["problem"]
    osqp.OSQP.solve = _recording_solve
    variants = {"lbmsk (check every iteration)": batched.SEPARABLE_CHECK_TERMINATION, "OSQP default interval (25)": 25}
    times: dict[str, list[float]] = {name: [] for name in variants}
    cpu: dict[str, list[float]] = {name: [] for name in variants}
    phases: dict[str, list[dict]] = {name: [] for name in variants}
    solutions = {}
    load_before = os.getloadavg()
    solve(problem, "qp-batched")  # warm up (imports, allocator)
    for _ in range(args.repeats):
        for name, interval in variants.items():
            batched.SEPARABLE_CHECK_TERMINATION = interval
            PHASES.clear()
            start, start_cpu = time.perf_counter(), time.process_time()
            solutions[name] = solve(problem, "qp-batched")
            times[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
            phases[name].append(PHASES[-1])
    load_after = os.getloadavg()
    a, b = solutions.values()
    identical = bool(np.array_equal(a.activations, b.activations) and np.array_equal(a.reserves, b.reserves))
    print(f"{args.frames} frames, {args.repeats} alternating runs; load average before {load_before[0]:.2f}, "
          f"after {load_after[0]:.2f} ({os.cpu_count()} CPUs)")
    result = {"frames": args.frames, "load_before": load_before, "load_after": load_after, "identical": identical,
              "variants": {}}
    for name in variants:
        median, median_cpu = statistics.median(times[name]), statistics.median(cpu[name])
        ph = {key: statistics.median(p[key] for p in phases[name]) for key in phases[name][0]}
        result["variants"][name] = {"median_s": median, "frames_per_s": args.frames / median, "times_s": times[name],
                                    "median_cpu_s": median_cpu, "frames_per_cpu_s": args.frames / median_cpu,
                                    "osqp_phases_median": ph}
        print(f"  {name:32s} {median:.3f} s  {args.frames / median:9,.0f} frames/s (CPU {median_cpu:.3f} s: "
              f"{args.frames / median_cpu:,.0f} frames per CPU s)   OSQP: {ph['iterations']:.0f} iterations, "
              f"setup {ph['setup_s']:.3f} s, ADMM {ph['solve_s']:.3f} s, polish {ph['polish_s']:.3f} s")
    names = list(variants)
    ratio = result["variants"][names[1]]["median_s"] / result["variants"][names[0]]["median_s"]
    result["speedup"] = ratio
    print(f"speed-up {ratio:.2f}x; same activations and reserves bit for bit: {identical}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
