#!/usr/bin/env python3
"""Inverse dynamics + static optimisation of long trials: time linear in frames, memory bounded.

    python benchmarks/bench_large_trial.py [--frames 10000 100000 1000000] [--solver exact] [--json OUT.json]

Each length runs in a fresh interpreter (so each peak RSS, ``resource.getrusage``'s ``ru_maxrss``,
is that run's own): a synthetic walk-like motion at 1 kHz (every coordinate a sum of two sinusoids
of gait-like amplitude, on a treadmill: the pelvis stays near the origin), ground reaction forces under both feet at
1 kHz (a smooth body-weight load alternating between the feet, centre of pressure moving along
each foot), then ``inverse_dynamics(model, motion, forces, lowpass=6.0)`` and
``static_optimization(params, time, q, qd, tau, solver=...)`` in process (file reading and writing
are bench_id.py's subject). Reported per length: seconds per stage, microseconds per frame, peak
RSS; and the ratio of the largest to the smallest run's time per frame (1.0 = linear). Each child
tunes glibc's allocator as the ``lbmsk`` command does (:mod:`lbmsk.cli.allocator`) unless
``--default-allocator`` is given. The target
is 1,000,000 frames (17 min at 1 kHz) within 4 GiB. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from _quick import add_quick, apply_quick, exit_code

REPO = Path(__file__).resolve().parent.parent

CHILD = r'''
import json, resource, sys, time, warnings
import numpy as np
warnings.simplefilter("ignore")
from lbmsk.model.subject import Subject
from lbmsk.model.multibody import build_model
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.motion import Motion
from lbmsk.model.loads import ExternalForce
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import static_optimization

n, solver, tune = int(sys.argv[1]), sys.argv[2], sys.argv[3] == "1"
if tune:  # as the lbmsk command does at start
    from lbmsk.cli.allocator import tune_allocator
    tune_allocator()
rate = 1000.0
subject = Subject("male", 25, 1.80, 75.0)
model = build_model(subject)
t = np.arange(n) / rate
stride = 2.0 * np.pi * t / 1.1  # gait cycle 1.1 s
amplitude = {"pelvis_tilt": 0.05, "pelvis_list": 0.05, "pelvis_rotation": 0.08, "hip_flexion": 0.45,
             "hip_adduction": 0.08, "hip_rotation": 0.1, "knee_angle": 0.6, "ankle_angle": 0.25,
             "ankle_eversion": 0.1, "ankle_adduction": 0.05}
q = np.zeros((n, 20))
for i, name in enumerate(COORDINATE_NAMES):
    stem, phase = (name[:-2], np.pi) if name.endswith("_l") else (name[:-2] if name.endswith("_r") else name, 0.0)
    a = amplitude.get(stem, 0.0)
    q[:, i] = a * np.sin(stride + phase + 0.3 * i) + 0.2 * a * np.sin(2 * stride + 0.7 * i)
for side in "rl":  # knees: flexion only, within the range of motion
    k = COORDINATE_NAMES.index(f"knee_angle_{side}")
    q[:, k] = -0.6 * (1 + np.sin(stride + (np.pi if side == "l" else 0.0))) / 2 - 0.05
q[:, 0] = 0.03 * np.sin(stride)  # pelvis_tx: on a treadmill (|pelvis_tx| <= 1 km is checked)
q[:, 1] = 0.95 + 0.02 * np.sin(2 * stride)
forces = []
for side, phase in (("r", 0.0), ("l", np.pi)):
    load = np.clip(np.sin(stride + phase), 0.0, None)
    force = np.zeros((n, 3))
    force[:, 1] = subject.mass * 9.81 * load * np.pi / 2  # the two feet carry the body weight on average
    force[:, 0] = 80.0 * np.sin(2 * (stride + phase)) * load
    point = np.zeros((n, 3))
    point[:, 0] = q[:, 0] + 0.1 * np.cos(stride + phase)
    point[:, 2] = 0.09 if side == "r" else -0.09
    forces.append(ExternalForce(f"grf_{side}", f"foot_{side}", t, force, point, None, None, None, None))
motion = Motion(t, q)
start = time.perf_counter()
# the synthetic centres of pressure follow the pelvis, not the feet: accepted as what they are (issue 24's check)
identified = inverse_dynamics(model, motion, forces, lowpass=6.0, accept_loads=("cop_off_foot",))
t_id = time.perf_counter() - start
rss_id = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
so = static_optimization(mtg_parameters(subject), identified.time, identified.q, identified.qd,
                         identified.generalized_forces, solver=solver)
t_so = time.perf_counter() - start
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"frames": n, "id_s": t_id, "so_s": t_so, "peak_rss_after_id_kib": rss_id, "peak_rss_kib": rss,
                  "max_abs_torque": float(np.abs(identified.generalized_forces[:, 6:]).max()),
                  "mean_activation": float(so.solution.activations.mean())}))
'''


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--solver", default="exact")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--default-allocator", action="store_true",
                        help="leave glibc's allocator as it is (default: tuned as the lbmsk command tunes it, lbmsk.cli.allocator)")
    add_quick(parser, frames=[2000])
    args = apply_quick(parser.parse_args())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    runs = []
    for n in args.frames:
        load = os.getloadavg()[0]
        done = subprocess.run([sys.executable, "-c", CHILD, str(n), args.solver,
                               "0" if args.default_allocator else "1"], capture_output=True, text=True, env=env)
        if done.returncode != 0:
            print(done.stderr[-3000:], file=sys.stderr)
            return 1
        run = json.loads(done.stdout.strip().splitlines()[-1])
        run["load_before"] = load
        runs.append(run)
        total = run["id_s"] + run["so_s"]
        print(f"{n:>9,} frames: ID {run['id_s']:7.2f} s, SO ({args.solver}) {run['so_s']:7.2f} s, "
              f"{1e6 * total / n:6.1f} us/frame, peak RSS {run['peak_rss_kib'] / 2**20:.2f} GiB "
              f"(after ID {run['peak_rss_after_id_kib'] / 2**20:.2f}); load {load:.1f}"
              f"{'' if not args.default_allocator else '; default allocator'}", flush=True)
    if len(runs) > 1:
        per_frame = [(r["id_s"] + r["so_s"]) / r["frames"] for r in runs]
        print(f"time per frame, largest / smallest run: {per_frame[-1] / per_frame[0]:.2f} (1.0 = linear)")
    if args.json:
        args.json.write_text(json.dumps(runs, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
