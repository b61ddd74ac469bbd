#!/usr/bin/env python3
"""Benchmark: lbmsk.io.number_format.format_table against a baseline version, A/B in one process.

    python benchmarks/bench_number_format.py [--baseline-ref main | --baseline FILE.py] [--repeats 15]

The baseline is ``lbmsk/io/number_format.py`` at a git revision of this repository
(``--baseline-ref``, read with ``git show``) or any file of that module (``--baseline``). Both are
timed on the same tables, alternating, best of ``--repeats`` (wall clock, ``time.perf_counter``), and
their outputs must be byte-identical (exit 1 otherwise). Tables, 10,000 rows each:

- ``id``: time at 1 kHz + 20 random-walk columns (what ``lbmsk id`` writes: 15-digit numbers);
- ``short``: 20 columns rounded to 4 decimals (marker-like data: few digits, trailing zeros);
- ``scientific``: 20 columns of magnitude 1e-12..1e-6 and 1e16..1e22 (every cell with an exponent).

Prints ms per table, µs per number, the ratio baseline / this tree and the load average. Nothing
here asserts on timings.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _quick import add_quick, apply_quick, exit_code  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MODULE = "lbmsk/io/number_format.py"
NUMBER_FORMAT_FILE = REPO / MODULE  # --quick: this checkout against itself (no git needed)


def load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def tables(rows: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(16)
    walk = np.cumsum(rng.standard_normal((rows, 20)), axis=0) * 10.0
    sign = rng.choice([-1.0, 1.0], (rows, 20))
    tiny = sign * rng.uniform(1, 10, (rows, 20)) * 10.0 ** rng.integers(-12, -6, (rows, 20))
    huge = sign * rng.uniform(1, 10, (rows, 20)) * 10.0 ** rng.integers(16, 22, (rows, 20))
    return {"id": np.column_stack([np.arange(rows) / 1000.0, walk]),
            "short": np.round(walk / 7.0, 4),
            "scientific": np.where(rng.random((rows, 20)) < 0.5, tiny, huge)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--baseline-ref", default="main", help="git revision of the baseline (default: main)")
    group.add_argument("--baseline", type=Path, help="a number_format.py file as the baseline")
    parser.add_argument("--repeats", type=int, default=15, help="best of N alternating runs (default 15)")
    parser.add_argument("--rows", type=int, default=10_000, help="rows per table (default 10000)")
    add_quick(parser, rows=500, repeats=1, baseline=NUMBER_FORMAT_FILE)
    args = apply_quick(parser.parse_args())
    with tempfile.TemporaryDirectory() as tmp:
        if args.baseline is None:
            text = subprocess.run(["git", "-C", str(REPO), "show", f"{args.baseline_ref}:{MODULE}"],
                                  check=True, capture_output=True).stdout
            baseline_path = Path(tmp) / "baseline_number_format.py"
            baseline_path.write_bytes(text)
            label = f"{args.baseline_ref}"
        else:
            baseline_path, label = args.baseline, str(args.baseline)
        sides = {"baseline": load(baseline_path, "baseline_number_format"),
                 "this tree": load(REPO / MODULE, "tree_number_format")}
    print(f"format_table A/B, best of {args.repeats} alternating runs; baseline: {label}; "
          f"load average at start {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"  {'table':11s} {'cells':>8s} {'baseline [ms]':>14s} {'this tree [ms]':>15s} {'µs/number':>10s} {'ratio':>6s}")
    same = True
    for name, table in tables(args.rows).items():
        texts = {side: module.format_table(table) for side, module in sides.items()}
        same &= texts["baseline"] == texts["this tree"]
        best = dict.fromkeys(sides, float("inf"))
        for _ in range(args.repeats):
            for side, module in sides.items():
                start = time.perf_counter()
                module.format_table(table)
                best[side] = min(best[side], time.perf_counter() - start)
        base, tree = best["baseline"], best["this tree"]
        print(f"  {name:11s} {table.size:8d} {base * 1e3:14.2f} {tree * 1e3:15.2f} {tree * 1e6 / table.size:10.3f} "
              f"{base / tree:5.2f}x")
    print(f"outputs byte-identical: {'yes' if same else 'NO'}; load average at end "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(exit_code(main()))
