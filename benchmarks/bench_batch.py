"""Benchmark: ``lbmsk batch`` throughput (trials/s) with 1 and 2 local workers, and worker memory.

Run as ``python benchmarks/bench_batch.py [--trials 1000] [--frames 1000] [--workers 1 2] [--json OUT]``.

What is measured:

- Synthetic trials are written to a temporary folder: the bundled squat's kinematics
  (:func:`lbmsk.examples.squat_coordinates`) and the ground reactions that balance them
  (:func:`lbmsk.examples.balancing_ground_reactions`) for ``--subjects`` (default 10) subjects, each
  motion ``--frames`` frames at ``--rate`` Hz (default 1,000 at 200 Hz, in degrees), its force file at
  5x that rate (1 kHz) and an ExternalLoads XML. The manifest has ``--trials`` rows (default 1,000)
  cycling over the subjects (half name a subject file, half give the fields as columns), so input
  files are shared and sit in the page cache: reading and parsing them is still done per trial.
- For each worker count, a fresh output folder and :func:`lbmsk.batch.run_batch` with steps
  ``id,so`` (exact solver, Storage output): wall time of the whole call (worker start-up included)
  and the steady rate between the first and the last completed trial. Scaling efficiency =
  rate(N workers) / (N x rate(1 worker)).
- CPU: each trial returns its worker's CPU time for it; the share of (workers x wall time) the
  workers spent on CPU shows whether they were starved (other load on the machine, I/O waits).
- Memory: each trial returns its worker's peak resident set size (``ru_maxrss``) after it ran; per
  worker, the peak after its 10th, 100th, ... trial shows whether memory grows with the number of
  trials (a leak) or stays flat.

The outputs (about 3 MB per trial) are deleted after each run. Nothing here asserts on timings.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time
import warnings
from collections import defaultdict
from pathlib import Path

try:
    import lbmsk  # noqa: F401
except ImportError:  # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from _quick import add_quick, apply_quick, exit_code  # noqa: E402

from lbmsk import Subject, __version__
from lbmsk.batch import read_manifest, run_batch
from lbmsk.examples import (
    FORCE_XML,
    LOADS_XML,
    balancing_ground_reactions,
    squat_coordinates,
)
from lbmsk.io.atomic import atomic_write_text
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.multibody import build_model
from lbmsk.signal.filtering import spline_derivatives

FORCE_RATE_FACTOR = 5


def subjects(count: int) -> list[Subject]:
    rng = np.random.default_rng(0)
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(count):
            sex = "male" if i % 2 == 0 else "female"
            height = float(np.round(rng.uniform(1.75, 1.86) if sex == "male" else rng.uniform(1.60, 1.72), 3))
            mass = float(np.round(22.5 * height**2 * rng.uniform(0.9, 1.15), 1))
            # with the upper body: the balancing ground reactions then carry the whole weight, which the
            # load checks of inverse dynamics ask for (issue 24), as in the bundled squat
            out.append(Subject(sex, float(rng.integers(19, 27)), height, mass, dominant=("right", "left")[(i // 2) % 2],
                               upper_body=True))
    return out


def write_trial(folder: Path, subject: Subject, frames: int, rate: float) -> None:
    """subject.toml, squat.mot (``frames`` at ``rate`` Hz, degrees), squat_grf.mot (5x the rate) and squat_loads.xml."""
    model = build_model(subject)
    force_rate = FORCE_RATE_FACTOR * rate
    fine_time = np.round(np.arange((frames - 1) * FORCE_RATE_FACTOR + 1) / force_rate, 10)
    q_fine = squat_coordinates(model, fine_time)
    _, qd_fine, qdd_fine = spline_derivatives(fine_time, q_fine)
    grf = balancing_ground_reactions(model, q_fine, qd_fine, qdd_fine)
    time_, q = fine_time[::FORCE_RATE_FACTOR], q_fine[::FORCE_RATE_FACTOR].copy()
    degrees = [not c.translational for c in model.coordinates]
    q[:, degrees] = np.degrees(q[:, degrees])
    atomic_write_text(folder / "subject.toml", subject.to_toml())
    write_storage(folder / "squat.mot", time_, model.coordinate_names, q, name="squat", in_degrees=True)
    labels, columns = [], []
    for side, prefix in (("r", ""), ("l", "1_")):
        for key, stem in (("force", "ground_force_v"), ("point", "ground_force_p"), ("torque", "ground_torque_")):
            labels += [f"{prefix}{stem}{axis}" for axis in "xyz"]
            columns.append(grf[f"{side}_{key}"])
    write_storage(folder / "squat_grf.mot", fine_time, labels, np.hstack(columns), name="squat_grf")
    forces = "".join(FORCE_XML.format(name=name, side=side, prefix=prefix)
                     for name, side, prefix in (("right", "r", ""), ("left", "l", "1_")))
    atomic_write_text(folder / "squat_loads.xml", LOADS_XML.format(forces=forces, datafile="squat_grf.mot"))


def write_manifest(root: Path, people: list[Subject], trials: int) -> Path:
    lines = ["trial,motion,loads,subject,sex,age,height,mass,upper_body"]
    for i in range(trials):
        k = i % len(people)
        s = people[k]
        fields = f",{s.sex},{s.age:g},{s.height:g},{s.mass:g},true" if i % 2 else f"s{k}/subject.toml,,,,,"
        lines.append(f"trial{i:05d},s{k}/squat.mot,s{k}/squat_loads.xml,{fields}")
    path = root / "manifest.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def _loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def run(manifest: Path, out: Path, workers: int) -> dict:
    trials = read_manifest(manifest)
    done_times: list[float] = []

    def progress(done, total, failed, reused):
        done_times.append(time.perf_counter())

    start = time.perf_counter()
    summary = run_batch(trials, out, steps=("id", "so"), workers=workers, progress=progress)
    wall = time.perf_counter() - start
    if summary.n_failed:
        raise SystemExit(f"{summary.n_failed} trials failed, e.g. {summary.failed[0].trial}: {summary.failed[0].error}")
    n = len(trials)
    steady = (n - 1) / (done_times[-1] - done_times[0]) if n > 1 and done_times[-1] > done_times[0] else math.nan
    per_worker: dict[str, list[float]] = defaultdict(list)
    # Results are in manifest order; a worker runs its trials in that order too (one in flight each).
    for result in summary.results:
        per_worker[result.worker].append(result.peak_rss_mb or math.nan)
    checkpoints = [k for k in (1, 10, 100, 250, 500, 1000, 2000, 5000) if k <= max(len(v) for v in per_worker.values())]
    memory = {worker: {str(k): round(values[k - 1], 1) for k in checkpoints if k <= len(values)} | {"last": round(values[-1], 1), "trials": len(values)}
              for worker, values in sorted(per_worker.items())}
    seconds = sorted(r.seconds for r in summary.results if r.seconds is not None)
    cpu = sorted(r.cpu_seconds for r in summary.results if r.cpu_seconds is not None)
    return {"workers": workers, "trials": n, "wall_s": wall, "trials_per_s": n / wall, "steady_trials_per_s": steady,
            "median_trial_s": seconds[len(seconds) // 2], "median_trial_cpu_s": cpu[len(cpu) // 2],
            "cpu_share": sum(cpu) / (workers * wall), "loadavg_after": _loadavg(), "peak_rss_mb_per_worker": memory,
            "output_mb": sum(f.stat().st_size for f in out.rglob("*") if f.is_file()) / 1e6}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--rate", type=float, default=200.0, help="motion sample rate, Hz (force data at 5x)")
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=1, help="runs per worker count, alternating; the fastest is reported")
    parser.add_argument("--json", type=Path, help="write the results here too")
    parser.add_argument("--keep", type=Path, help="work in this folder and keep it (default: a temporary one)")
    add_quick(parser, trials=4, frames=100, subjects=2, workers=[1], repeats=1)
    args = apply_quick(parser.parse_args())

    root = args.keep or Path(tempfile.mkdtemp(prefix="lbmsk-bench-batch-"))
    root.mkdir(parents=True, exist_ok=True)
    people = subjects(args.subjects)
    for k, person in enumerate(people):
        (root / f"s{k}").mkdir(exist_ok=True)
        write_trial(root / f"s{k}", person, args.frames, args.rate)
    manifest = write_manifest(root, people, args.trials)
    print(f"lbmsk {__version__}, Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores; "
          f"{args.trials} trials of {args.frames} frames ({args.rate:g} Hz motion, {FORCE_RATE_FACTOR * args.rate:g} Hz forces), "
          f"{args.subjects} subjects, steps id,so (exact), .sto outputs")
    best: dict[int, dict] = {}
    try:
        for repeat, workers in itertools.product(range(args.repeats), args.workers):
            out = root / f"out_{workers}"
            shutil.rmtree(out, ignore_errors=True)
            load_before = _loadavg()
            result = run(manifest, out, workers)
            result["repeat"], result["loadavg_before"] = repeat + 1, load_before
            shutil.rmtree(out, ignore_errors=True)
            if workers not in best or result["trials_per_s"] > best[workers]["trials_per_s"]:
                best[workers] = result
            print(f"run {repeat + 1}/{args.repeats}, load average before: {load_before}")
            print(f"{workers} worker(s): {result['wall_s']:.1f} s, {result['trials_per_s']:.2f} trials/s "
                  f"(steady {result['steady_trials_per_s']:.2f}), median trial {1e3 * result['median_trial_s']:.0f} ms "
                  f"(CPU {1e3 * result['median_trial_cpu_s']:.0f} ms), workers busy {100 * result['cpu_share']:.0f} % "
                  f"of the wall time, {result['output_mb']:.0f} MB written; load average after: {result['loadavg_after']}")
            for worker, memory in result["peak_rss_mb_per_worker"].items():
                trail = ", ".join(f"{k}: {v}" for k, v in memory.items() if k not in ("last", "trials"))
                print(f"    worker {worker}: peak RSS MB after trial {trail}; after its last ({memory['trials']}): {memory['last']}")
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    results = [best[w] for w in args.workers if w in best]
    if args.repeats > 1:
        print("fastest runs: " + ", ".join(f"{r['workers']} worker(s) {r['trials_per_s']:.2f} trials/s (run {r['repeat']})" for r in results))
    base = next((r for r in results if r["workers"] == 1), None)
    if base is not None:
        for r in results:
            if r["workers"] > 1:
                r["efficiency"] = r["trials_per_s"] / (r["workers"] * base["trials_per_s"])
                r["steady_efficiency"] = r["steady_trials_per_s"] / (r["workers"] * base["steady_trials_per_s"])
                print(f"scaling efficiency, {r['workers']} workers: {100 * r['efficiency']:.0f} % "
                      f"(steady {100 * r['steady_efficiency']:.0f} %)")
    if args.json:
        args.json.write_text(json.dumps({"lbmsk_version": __version__, "args": {k: str(v) for k, v in vars(args).items()},
                                         "results": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
