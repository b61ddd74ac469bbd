#!/usr/bin/env python3
"""Speed of this checkout against another lbmsk checkout, side by side in one session.

    python benchmarks/side_by_side.py --baseline /path/to/other/checkout [--rounds 3] [--json OUT]

Each benchmark runs with each side's own interpreter (``CHECKOUT/.venv/bin/python``) and its own
``benchmarks/`` script (the two may differ in API), alternating baseline and candidate for
``--rounds`` rounds, each with ``--json`` into a temporary folder. The figures compared (wall
clock, lower is better) are read from those JSON files by the keys below; the table shows the best
of the rounds per side and the ratio candidate / baseline (< 1: the candidate is faster). Whole
commands are timed as a user runs them (``lbmsk id`` / ``lbmsk so`` on the bundled squat, start-up
included). Standard library only.

Both checkouts' ``lbmsk/`` are byte-compiled first: with ``PYTHONDONTWRITEBYTECODE`` set (as on the
project's machines) an editable install would otherwise compile every module from source in each
process, about 0.1 s of every whole-command figure, while a pip-installed baseline has its .pyc.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _quick import add_quick, apply_quick, exit_code, skip_all

REPO = Path(__file__).resolve().parent.parent
# the shared OpenSim data both checkouts read (their own ../shared may not exist)
SHARED_DATA = Path(os.environ.get("LBMSK_SHARED_DATA", REPO.parent / "shared" / "data")).resolve()


def _get(doc, path: str):
    for part in path.split("/"):
        doc = doc[int(part)] if isinstance(doc, list) else doc[part]
    return float(doc)


# name -> (script, arguments, {figure: JSON path})
BENCHMARKS = {
    "id": ("bench_id.py", ["--frames", "10000", "--repeats", "5"], None),
    "so": ("bench_so.py", ["--frames", "10000", "--repeats", "5", "--qp-repeats", "2", "--call-repeats", "2"], None),
    "forward": ("bench_simulation.py", ["--seconds", "1", "--repeats", "3"], None),
    "ik": ("bench_ik.py", ["--skip-opensim", "--frames", "2000", "--repeats", "3"], None),
}
COMMANDS = {
    "lbmsk id (squat, whole process)": ["id", "data/examples/squat.mot", "--loads", "data/examples/squat_loads.xml",
                                         "--subject", "data/examples/subject.toml", "-o", "{out}/id.sto"],
    "lbmsk so (squat, whole process)": ["so", "data/examples/squat.mot", "--loads", "data/examples/squat_loads.xml",
                                         "--subject", "data/examples/subject.toml", "-o", "{out}/so"],
    "lbmsk track (squat 0.5-0.7 s, 10 intervals)": ["track", "data/examples/squat.mot", "--loads", "data/examples/squat_loads.xml",
                                                     "--subject", "data/examples/subject.toml", "--start", "0.5", "--stop", "0.7",
                                                     "--nodes", "10", "-o", "{out}/track"],
}


def numbers(doc, prefix: str = "") -> dict[str, float]:
    """Every number in a JSON document whose key says it is a time (``*_s``, ``*_ms``, ``*seconds*``)."""
    found: dict[str, float] = {}
    if isinstance(doc, dict):
        for key, value in doc.items():
            name = f"{prefix}/{key}" if prefix else str(key)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and (
                    key.endswith(("_s", "_ms", "_us")) or "seconds" in key):
                found[name] = float(value)
            else:
                found.update(numbers(value, name))
    elif isinstance(doc, list):
        for i, value in enumerate(doc):
            found.update(numbers(value, f"{prefix}/{i}"))
    return found


def run_benchmark(checkout: Path, script: str, args: list[str], folder: Path) -> dict[str, float]:
    """The timing figures of one run; none (and the error on stderr) when the script fails."""
    out = folder / "out.json"
    done = subprocess.run([str(checkout / ".venv/bin/python"), str(checkout / "benchmarks" / script), *args, "--json", str(out)],
                          cwd=checkout, capture_output=True, text=True, env={**os.environ, "LBMSK_SHARED_DATA": str(SHARED_DATA)})
    if done.returncode != 0:
        print(f"{checkout}: {script} failed (exit {done.returncode}): {done.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return {}
    return numbers(json.loads(out.read_text()))


def run_command(checkout: Path, argv: list[str], folder: Path) -> float:
    start = time.perf_counter()
    subprocess.run([str(checkout / ".venv/bin/lbmsk"), *[a.format(out=folder) for a in argv]], cwd=checkout, check=True,
                   capture_output=True, text=True)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, help="the other checkout (with its own .venv); required")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--only", nargs="*", help="benchmarks/commands to run (names as printed)")
    parser.add_argument("--json", type=Path)
    add_quick(parser, rounds=1, only=["id"])
    args = apply_quick(parser.parse_args())
    if args.quick:  # this checkout against itself, the smallest bench_id run, nothing byte-compiled into the checkout
        if not (REPO / ".venv/bin/python").is_file():
            return skip_all(f"{REPO / '.venv/bin/python'} absent (the checkout's own venv, as .ci/run makes it)")
        args.baseline = args.baseline or REPO
        BENCHMARKS["id"] = ("bench_id.py", ["--frames", "200", "--repeats", "1"], None)
    if args.baseline is None:
        parser.error("--baseline is required")
    sides = {"baseline": args.baseline.resolve(), "candidate": REPO}
    for checkout in sides.values():
        if (checkout / "lbmsk").is_dir() and not args.quick:
            subprocess.run([str(checkout / ".venv/bin/python"), "-m", "compileall", "-q", str(checkout / "lbmsk")],
                           check=True, capture_output=True)
    results: dict[str, dict[str, dict[str, list[float]]]] = {}
    with tempfile.TemporaryDirectory(prefix="lbmsk-side-") as tmp:
        for round_ in range(args.rounds):
            for name, (script, bench_args, _) in BENCHMARKS.items():
                if args.only and name not in args.only:
                    continue
                for side, checkout in (sides.items() if round_ % 2 == 0 else reversed(sides.items())):
                    folder = Path(tmp) / f"{name}-{side}-{round_}"
                    folder.mkdir()
                    figures = run_benchmark(checkout, script, bench_args, folder)
                    for key, value in figures.items():
                        results.setdefault(name, {}).setdefault(key, {}).setdefault(side, []).append(value)
                    print(f"round {round_ + 1} {name} {side}: {len(figures)} figures", file=sys.stderr)
            for name, argv in COMMANDS.items():
                if args.only and name.split()[1] not in args.only:
                    continue
                for side, checkout in (sides.items() if round_ % 2 == 0 else reversed(sides.items())):
                    folder = Path(tmp) / f"cmd-{len(results)}-{side}-{round_}-{abs(hash(name))}"
                    folder.mkdir()
                    seconds = run_command(checkout, argv, folder)
                    results.setdefault("commands", {}).setdefault(name, {}).setdefault(side, []).append(seconds)
                    print(f"round {round_ + 1} {name} {side}: {seconds:.3f} s", file=sys.stderr)
    table = []
    for name, figures in results.items():
        for key, per_side in figures.items():
            if set(per_side) != {"baseline", "candidate"}:
                continue
            b, c = min(per_side["baseline"]), min(per_side["candidate"])
            if b <= 0:
                continue
            table.append({"benchmark": name, "figure": key, "baseline": b, "candidate": c, "ratio": c / b,
                          "baseline_median": statistics.median(per_side["baseline"]),
                          "candidate_median": statistics.median(per_side["candidate"])})
    width = max(len(f"{r['benchmark']}: {r['figure']}") for r in table)
    print(f"{'figure':<{width}}  {'baseline':>12}  {'candidate':>12}  ratio (best of {args.rounds})")
    for r in table:
        print(f"{r['benchmark'] + ': ' + r['figure']:<{width}}  {r['baseline']:12.5g}  {r['candidate']:12.5g}  {r['ratio']:.3f}")
    if args.json:
        args.json.write_text(json.dumps(table, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
