"""Benchmark: all 28 MTG torques and capacities (plus τθ, τω, τp and the joint torques) for
10,000 frames in one call of :func:`lbmsk.muscle.torques.mtg_terms`.

Run as ``python benchmarks/bench_mtg.py [n_frames] [--repeat R] [--number K] [--quick]``. Prints µs per frame (best of several
repeats), with fresh output arrays and with preallocated :class:`lbmsk.muscle.torques.MTGBuffers`,
for the default kernel (the equations compiled by numba when it is installed) and for the numpy
array expressions (``kernel="numpy"``, the figure without numba), and, as a machine-speed baseline
in the same run, the cost of one plain numpy elementwise multiply over the (2, frames, 14) MTG
array, so that the ratio is comparable across machines. Target: at most 2 µs per frame.
"""

from __future__ import annotations

import sys
import timeit
import warnings
from pathlib import Path

try:
    import lbmsk  # noqa: F401
except ImportError:  # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from _quick import add_quick, apply_quick, exit_code

from lbmsk import Subject
from lbmsk.muscle.compiled import numba_available
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import MTGBuffers, capacities, mtg_terms

TARGET_US_PER_FRAME = 2.0


def best_seconds(stmt, repeat: int, number: int) -> float:
    return min(timeit.repeat(stmt, repeat=repeat, number=number)) / number


def main(n_frames: int = 10_000, repeat: int = 15, number: int = 5) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        params = mtg_parameters(Subject("male", 25, 1.80, 80.0, dominant="right"))
    rng = np.random.default_rng(0)
    theta = params.theta_min + (params.theta_max - params.theta_min) * rng.random((n_frames, 14))
    omega = rng.uniform(-12.0, 12.0, (n_frames, 14))
    activations = rng.random((2, n_frames, 14))
    mtg_terms(params, theta, omega, activations)  # warm the cached coefficients (and compile, with numba)
    print(f"kernel: {'numba' if numba_available() else 'numpy (numba not installed)'}")

    t_terms = best_seconds(lambda: mtg_terms(params, theta, omega, activations), repeat, number)
    buffers = MTGBuffers((n_frames,))
    t_buffered = best_seconds(lambda: mtg_terms(params, theta, omega, activations, out=buffers), repeat, number)
    t_caps = best_seconds(lambda: capacities(params, theta, omega), repeat, number)
    t_numpy = best_seconds(lambda: mtg_terms(params, theta, omega, activations, kernel="numpy"), repeat, number)
    t_numpy_buffered = best_seconds(lambda: mtg_terms(params, theta, omega, activations, out=buffers, kernel="numpy"),
                                    repeat, number)
    x, y = rng.random((2, n_frames, 14)), rng.random((2, n_frames, 14))
    out = np.empty_like(x)
    t_base = best_seconds(lambda: np.multiply(x, y, out=out), repeat, number * 4)

    us = 1e6 / n_frames
    print(f"frames: {n_frames}, best of {repeat} x {number}")
    print("mtg_terms: 28 MTG torques a±C± + capacities C± + τθ, τω, τp and joint torques, one call")
    print(f"  fresh output arrays:        {t_terms * us:7.3f} µs/frame ({t_terms * 1e3:6.2f} ms per call)")
    print(f"  preallocated MTGBuffers:    {t_buffered * us:7.3f} µs/frame ({t_buffered * 1e3:6.2f} ms per call)")
    print(f"capacities only (28 C±, fresh): {t_caps * us:7.3f} µs/frame")
    print(f"kernel='numpy' (no numba): fresh {t_numpy * us:7.3f} µs/frame, preallocated {t_numpy_buffered * us:7.3f} µs/frame")
    print(f"baseline: one numpy multiply into a preallocated (2, {n_frames}, 14) array: {t_base * us:7.4f} µs/frame")
    print(f"ratio to the baseline op: fresh {t_terms / t_base:.0f}x, preallocated {t_buffered / t_base:.0f}x")
    verdict = "OK" if t_terms * us <= TARGET_US_PER_FRAME else "ABOVE TARGET"
    print(f"target <= {TARGET_US_PER_FRAME} µs/frame (fresh arrays): {verdict}")
    return t_terms * us


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("n_frames", type=int, nargs="?", default=10_000, help="frames per call (default 10000)")
    parser.add_argument("--repeat", type=int, default=15, help="best of (default 15)")
    parser.add_argument("--number", type=int, default=5, help="calls per timing (default 5)")
    add_quick(parser, n_frames=200, repeat=1, number=1)
    args = apply_quick(parser.parse_args())
    main(args.n_frames, args.repeat, args.number)
    sys.exit(exit_code())
