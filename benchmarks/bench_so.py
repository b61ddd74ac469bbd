"""Benchmark: static optimisation of 10,000 frames with each solver, against baselines in the same run.

Run as ``python benchmarks/bench_so.py [--frames 10000] [--opensim --opensim-python PATH] [--json OUT]``.

Two sets of frames, each a :class:`lbmsk.optimisation.Problem` of ``--frames`` frames x 14 DoFs
(28 MTGs):

- ``synthetic``: random joint angles within the range of motion (``params.theta_min`` ..
  ``theta_max``), velocities uniform in +-3 rad/s, capacities from :func:`lbmsk.muscle.torques.capacities`,
  and target torques on a random side of every DoF: 90 % at 0-100 % of that side's capacity, 10 %
  at 100-150 % (beyond capacity: a reserve). Frames have no time order.
- ``gait``: the real walking trial of ``../shared/data/opensim_gait2392_so`` (Gait2392
  tutorial, 1500 frames at 1 kHz) through :func:`lbmsk.dynamics.inverse.inverse_dynamics`
  (``profile="opensim"``, 6 Hz), its 1500 frames tiled up to ``--frames`` (there are seams where
  a copy starts again). Skipped with a message when that folder is absent; the data are read in
  place (no licence: never copy them into the repository).

Measured (wall clock, ``time.perf_counter``, best of N; ``Solution.solve_seconds`` is recorded too):

- ``solve(problem, solver)`` for "exact", "qp" and "qp-batched": frames/s against the targets
  exact >= 200,000, qp-batched >= 20,000, qp >= 2,000; and the max |difference| of the qp and
  qp-batched activations (and reserves) from exact's.
- For information: qp-batched on the first 1000, 2500 and 5000 frames (one run each), to show
  how its cost grows with the batch; qp and qp-batched with ``cocontraction=0.5`` (no closed form, so the warm start
  from exact's solution is no longer the answer), one repeat.
- the whole :func:`lbmsk.optimisation.static.static_optimization` call with the exact solver
  (capacities, passive torques, solve, excitation back-solve), with its own timing breakdown.
- the rate-limited qp-batched (``rate_limits=True``) on the first ``--rate-limited-frames``
  (default 500) frames of the real trial (contiguous, no seam), once, with OSQP's iteration count.
- baseline: one numpy elementwise multiply over (2, frames, 14) float64 arrays into a
  preallocated output, so that ratios can be quoted across machines.
- with ``--opensim``: OpenSim 4.6's Static Optimization (AnalyzeTool) on the Gait2392 tutorial as
  its setup file states it (151 frames: 0.5-2.0 s, every 10th of the 1 kHz rows; 92 Hill muscles
  plus reserve and residual actuators). The shared files are copied into a temporary folder and the
  setup's model file name fixed there (the setup names ``subject01_simbody_adjusted.osim``, the file
  is ``subject01_simbody_adjusted_StaticOp.osim``); OpenSim runs in a subprocess under
  ``--opensim-python``. The tool's construction (model, force set, loads) is timed apart from
  ``tool.run()``. If it cannot run, the 93 ms per frame that the data folder's README reports is
  quoted instead, labelled as not measured in this run.

Nothing here asserts on timings; the verdicts printed against the targets are information.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

from _quick import add_quick, apply_quick, exit_code, skipped

try:
    import lbmsk  # noqa: F401
except ImportError:  # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import osqp
import qpsolvers
from _opensim import opensim_interpreter, run_opensim_worker

from lbmsk import Subject
from lbmsk._version import __version__ as LBMSK_VERSION
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.coordinates import JOINT_SLICE, N_COORDINATES
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import MTGParameters, mtg_parameters
from lbmsk.muscle.torques import capacities, passive_torque
from lbmsk.optimisation import Problem, Solution, solve
from lbmsk.optimisation.static import static_optimization

SOLVER_NAMES = ("exact", "qp-batched", "qp")
TARGET_FRAMES_PER_S = {"exact": 200_000, "qp-batched": 20_000, "qp": 2_000}
COCONTRACTION_INFO = 0.5
SCALING_FRAMES = (1000, 2500, 5000)  # qp-batched on the first frames only, for information
LOWPASS_HZ = 6.0
SYNTHETIC_OMEGA_MAX = 3.0  # rad/s, "moderate" joint velocities
SYNTHETIC_BEYOND_SHARE = 0.1  # share of (frame, DoF) targets beyond capacity
GAIT_DIR = Path(os.environ.get("LBMSK_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")) / "opensim_gait2392_so"
GAIT_KINEMATICS = "subject01_walk1_Kinematics.sto"
GAIT_LOADS = "foot_floor_loads.xml"
GAIT_GRF = "subject01_walk1_grf.mot"
GAIT_MODEL = "subject01_simbody_adjusted_StaticOp.osim"
GAIT_MODEL_IN_SETUP = "subject01_simbody_adjusted.osim"
GAIT_SETUP = "setup_static_optimization.xml"
GAIT_ACTUATORS = "gait2392_SO_weak_Residual_Actuators.xml"
GAIT_REFERENCE_ACTIVATION = "opensim_so_activation.sto"
README_OPENSIM_MS_PER_FRAME = 93.0  # the data folder's README: about 14 s for 151 frames
BENCH_SUBJECT = {"sex": "male", "age": 25, "height": 1.80, "mass": 80.0, "dominant": "right"}
GAIT_SUBJECT = {"sex": "male", "age": 25, "height": 1.75, "mass": 72.6}  # subject01 (as tests/unit/optimisation/test_static_optimization.py)


def best_of(fn: Callable[[], object], repeats: int) -> tuple[float, list[float], object]:
    """(best wall-clock seconds, all of them, the last call's result) over ``repeats`` calls."""
    times, result = [], None
    for _ in range(max(repeats, 1)):
        gc.collect()
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), times, result


def quiet_subject(**fields) -> Subject:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # outside the reference ranges: irrelevant here
        return Subject(**fields)


# ------------------------------------------------------------------------------ frames


def synthetic_frames(params: MTGParameters, n: int, seed: int = 0) -> dict:
    """Random frames: the Problem, and q, qd, generalized forces (n, 20) for static_optimization()
    (pelvis zero, joint torques = target + passive)."""
    rng = np.random.default_rng(seed)
    theta = params.theta_min + (params.theta_max - params.theta_min) * rng.random((n, 14))
    omega = rng.uniform(-SYNTHETIC_OMEGA_MAX, SYNTHETIC_OMEGA_MAX, (n, 14))
    capacity = capacities(params, theta, omega)
    positive = rng.random((n, 14)) < 0.5
    beyond = rng.random((n, 14)) < SYNTHETIC_BEYOND_SHARE
    level = np.where(beyond, rng.uniform(1.0, 1.5, (n, 14)), rng.uniform(0.0, 1.0, (n, 14)))
    target = level * np.where(positive, capacity[0], capacity[1])
    q, qd, forces = np.zeros((n, N_COORDINATES)), np.zeros((n, N_COORDINATES)), np.zeros((n, N_COORDINATES))
    q[:, JOINT_SLICE], qd[:, JOINT_SLICE] = theta, omega
    forces[:, JOINT_SLICE] = target + passive_torque(params, theta, omega)
    return {"problem": Problem(capacity, target), "time": np.arange(n) / 1000.0, "q": q, "qd": qd,
            "generalized_forces": forces, "params": params,
            "description": f"random angles in the range of motion, |omega| <= {SYNTHETIC_OMEGA_MAX:g} rad/s, "
                           f"{100 * SYNTHETIC_BEYOND_SHARE:.0f} % of targets 1-1.5x capacity"}


def gait_trial(repeats: int) -> dict:
    """Inverse dynamics of the real Gait2392 walking trial (best of ``repeats`` timed)."""
    subject = quiet_subject(**GAIT_SUBJECT)
    model = build_model(subject)

    def run():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the XML's right-foot torque names the left foot (see the README there)
            motion = read_motion(GAIT_DIR / GAIT_KINEMATICS, model, profile="opensim", source_model=GAIT_DIR / GAIT_MODEL)
            return inverse_dynamics(model, motion, read_external_loads(GAIT_DIR / GAIT_LOADS), LOWPASS_HZ)

    t_id, _, identified = best_of(run, repeats)
    return {"params": mtg_parameters(subject), "identified": identified, "id_s": t_id}


def gait_frames(trial: dict, n: int) -> dict:
    """The trial's frames tiled up to n: the Problem as static_optimization() builds it, and the inputs."""
    identified, params = trial["identified"], trial["params"]
    copies = math.ceil(n / identified.time.size)
    q = np.tile(identified.q, (copies, 1))[:n]
    qd = np.tile(identified.qd, (copies, 1))[:n]
    forces = np.tile(identified.generalized_forces, (copies, 1))[:n]
    theta, omega = q[:, JOINT_SLICE], qd[:, JOINT_SLICE]
    capacity = capacities(params, theta, omega)
    target = forces[:, JOINT_SLICE] - passive_torque(params, theta, omega)
    dt = float(np.median(np.diff(identified.time)))
    return {"problem": Problem(capacity, target), "time": identified.time[0] + dt * np.arange(n), "q": q, "qd": qd,
            "generalized_forces": forces, "params": params,
            "description": f"real Gait2392 walk, {identified.time.size} frames at {1 / dt:g} Hz tiled x{copies}"}


def frame_statistics(problem: Problem) -> dict:
    shortfall = problem.shortfall()
    return {"share_beyond_capacity": float((shortfall != 0).mean()),
            "share_frames_with_a_reserve": float((shortfall != 0).any(axis=1).mean()),
            "max_capacity_Nm": float(np.abs(problem.capacity).max())}


# ------------------------------------------------------------------------------ lbmsk


def max_diff(a: Solution, b: Solution) -> dict:
    return {"activations": float(np.abs(a.activations - b.activations).max()),
            "reserves_Nm": float(np.abs(a.reserves - b.reserves).max())}


def bench_solvers(frames: dict, repeats: dict[str, int]) -> dict:
    problem, n = frames["problem"], frames["problem"].n_frames
    solve(problem, "exact")  # warm up
    out: dict = {"frames": n, "description": frames["description"], **frame_statistics(problem), "solvers": {}}
    solutions = {}
    for name in SOLVER_NAMES:
        best, times, solution = best_of(lambda s=name: solve(problem, s), repeats[name])
        solutions[name] = solution
        out["solvers"][name] = {"repeats": repeats[name], "best_s": best, "all_s": times,
                                "frames_per_s": n / best, "us_per_frame": 1e6 * best / n,
                                "last_solve_seconds": solution.solve_seconds, "status": solution.status,
                                "target_frames_per_s": TARGET_FRAMES_PER_S[name],
                                "target_met": n / best >= TARGET_FRAMES_PER_S[name],
                                "max_equality_error_Nm": solution.equality_error}
    for name in ("qp", "qp-batched"):
        out["solvers"][name]["max_abs_diff_vs_exact"] = max_diff(solutions[name], solutions["exact"])
    coupled = Problem(problem.capacity, problem.target, problem.weights, COCONTRACTION_INFO)
    out["cocontraction_info"] = {"cocontraction": COCONTRACTION_INFO}
    results = {}
    for name in ("qp-batched", "qp"):
        best, _, results[name] = best_of(lambda s=name: solve(coupled, s), 1)
        out["cocontraction_info"][name] = {"best_s": best, "frames_per_s": n / best, "status": results[name].status}
    out["cocontraction_info"]["qp_vs_qp_batched_max_abs_diff"] = max_diff(results["qp"], results["qp-batched"])
    out["qp_batched_scaling"] = {}
    for size in sorted({min(n, k) for k in SCALING_FRAMES}):
        part = Problem(problem.capacity[:, :size], problem.target[:size], problem.weights)
        best, _, _ = best_of(lambda p=part: solve(p, "qp-batched"), 1)
        out["qp_batched_scaling"][str(size)] = {"best_s": best, "frames_per_s": size / best}
    return out


def bench_whole_call(frames: dict, repeats: int) -> dict:
    args = (frames["params"], frames["time"], frames["q"], frames["qd"], frames["generalized_forces"])
    best, times, result = best_of(lambda: static_optimization(*args, solver="exact"), repeats)
    n = frames["time"].size
    return {"repeats": repeats, "best_s": best, "all_s": times, "frames_per_s": n / best,
            "us_per_frame": 1e6 * best / n, "timing_of_last_s": dict(result.timing)}


@contextlib.contextmanager
def osqp_iterations(record: list) -> Iterator[None]:
    """Record OSQP's info (iterations, status, run time) of qpsolvers.solve_problem calls in the block
    (the rate-limited qp-batched goes through qpsolvers); qpsolvers itself is restored afterwards."""
    original = qpsolvers.solve_problem

    def recording(*args, **kwargs):
        solution = original(*args, **kwargs)
        info = getattr(solution, "extras", {}).get("info")
        if info is not None:
            record.append({"iterations": int(info.iter), "status": str(info.status),
                           "run_time_s": float(info.run_time), "setup_time_s": float(info.setup_time)})
        return solution

    qpsolvers.solve_problem = recording
    try:
        yield
    finally:
        qpsolvers.solve_problem = original


def bench_rate_limited(trial: dict, n: int) -> dict:
    identified, params = trial["identified"], trial["params"]
    n = min(n, identified.time.size)
    args = (params, identified.time[:n], identified.q[:n], identified.qd[:n], identified.generalized_forces[:n])
    info: list = []
    with osqp_iterations(info), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start = time.perf_counter()
        result = static_optimization(*args, solver="qp-batched", rate_limits=True)
        seconds = time.perf_counter() - start
    exact = static_optimization(*args, solver="exact")
    with np.errstate(all="ignore"):
        summary = result.summary()
    return {"frames": n, "seconds": seconds, "frames_per_s": n / seconds, "ms_per_frame": 1e3 * seconds / n,
            "timing_s": dict(result.timing), "status": result.solution.status, "osqp": info,
            "warnings": [str(w.message) for w in caught],
            "max_abs_reserve_Nm": float(np.abs(result.reserves).max()),
            "max_abs_reserve_exact_Nm": float(np.abs(exact.reserves).max()),
            "max_abs_activation_diff_vs_exact": float(np.abs(result.activations - exact.activations).max()),
            "percent_frames_excitation_outside_0_1": summary["percent_frames_excitation_outside_0_1"]["any"],
            "percent_frames_excitation_outside_0_1_exact": exact.summary()["percent_frames_excitation_outside_0_1"]["any"]}


def bench_baseline(n: int, repeats: int, number: int = 20) -> dict:
    rng = np.random.default_rng(1)
    x, y = rng.random((2, n, 14)), rng.random((2, n, 14))
    out = np.empty_like(x)

    def many():
        for _ in range(number):
            np.multiply(x, y, out=out)

    best, _, _ = best_of(many, repeats)
    return {"operation": f"np.multiply(x, y, out=out), (2, {n}, 14) float64", "best_s": best / number,
            "frames_per_s": n * number / best, "number_per_repeat": number, "repeats": repeats}


# ------------------------------------------------------------------------------ OpenSim

# Runs under the OpenSim interpreter (which need not have lbmsk): argv[1] is a JSON spec, the
# timings go to spec["out"] as JSON. A fresh AnalyzeTool (and model) each repeat.
OPENSIM_WORKER = r"""
import json, sys, time
import opensim as osim
spec = json.load(open(sys.argv[1]))
construct, run = [], []
for i in range(spec["repeats"]):
    t0 = time.perf_counter()
    tool = osim.AnalyzeTool(spec["setup"])  # loads the model, the force set and the external loads
    tool.setResultsDir(spec["results_dir"])
    t1 = time.perf_counter()
    ok = tool.run()
    t2 = time.perf_counter()
    if not ok:
        sys.exit("AnalyzeTool.run() returned false")
    construct.append(t1 - t0)
    run.append(t2 - t1)
    model = tool.getModel()
    muscles, actuators = model.getMuscles().getSize(), model.getActuators().getSize()
storage = osim.Storage(spec["results_dir"] + "/" + spec["activation"])
json.dump({"version": osim.__version__, "construct_s": construct, "run_s": run, "output_rows": storage.getSize(),
           "output_columns": storage.getColumnLabels().getSize() - 1, "muscles": muscles, "actuators": actuators},
          open(spec["out"], "w"))
"""


def prepare_opensim_folder(folder: Path) -> Path:
    """Copy the shared files into ``folder`` (a temporary folder, never the repository) and fix the
    setup's model file name; returns the setup's path."""
    for name in (GAIT_SETUP, GAIT_MODEL, GAIT_ACTUATORS, GAIT_LOADS, GAIT_KINEMATICS, GAIT_GRF):
        shutil.copy2(GAIT_DIR / name, folder / name)
    setup = folder / GAIT_SETUP
    text = setup.read_text(encoding="utf-8")
    wrong = f"<model_file>{GAIT_MODEL_IN_SETUP}</model_file>"
    if wrong in text:
        text = text.replace(wrong, f"<model_file>{GAIT_MODEL}</model_file>")
    elif f"<model_file>{GAIT_MODEL}</model_file>" not in text:
        raise RuntimeError(f"{GAIT_SETUP}: no <model_file> naming {GAIT_MODEL_IN_SETUP} or {GAIT_MODEL}")
    setup.write_text(text, encoding="utf-8")
    return setup


def bench_opensim(folder: Path, repeats: int, python: str) -> dict:
    setup = prepare_opensim_folder(folder)
    results_dir = folder / "results"
    results_dir.mkdir(exist_ok=True)
    out_path = folder / "opensim_times.json"
    spec = {"setup": str(setup), "results_dir": str(results_dir), "repeats": repeats, "out": str(out_path),
            "activation": "subject01_StaticOptimization_activation.sto"}
    times = run_opensim_worker(python, OPENSIM_WORKER, spec, folder)
    rows = times["output_rows"]
    result = {"interpreter": python, "version": times["version"], "model": GAIT_MODEL, "muscles": times["muscles"],
              "actuators": times["actuators"], "frames": rows, "output_columns": times["output_columns"],
              "repeats": repeats, "construct_s": min(times["construct_s"]), "run_s": min(times["run_s"]),
              "all_construct_s": times["construct_s"], "all_run_s": times["run_s"],
              "ms_per_frame": 1e3 * min(times["run_s"]) / rows, "measured": True}
    result["reference_check"] = compare_with_reference(results_dir / spec["activation"])
    return result


def compare_with_reference(path: Path) -> dict | str:
    """Max |difference| of this run's activations from the shipped OpenSim output (same setup)."""
    from lbmsk.errors import LbmskError
    from lbmsk.io.storage_reader import read_storage

    try:
        ours, ref = read_storage(path, in_degrees=False), read_storage(GAIT_DIR / GAIT_REFERENCE_ACTIVATION, in_degrees=False)
    except (LbmskError, OSError) as exc:  # information only
        return f"not compared: {exc}"
    common = [c for c in ref.column_names if c in ours.column_names]
    if ours.time.size != ref.time.size or not common:
        return f"not compared: {ours.time.size} x {len(ours.column_names)} vs {ref.time.size} x {len(ref.column_names)}"
    a = ours.data[:, [ours.column_names.index(c) for c in common]]
    b = ref.data[:, [ref.column_names.index(c) for c in common]]
    return {"columns": len(common), "max_abs_diff": float(np.abs(a - b).max())}


def opensim_ratios(ms_per_frame: float, lb: dict) -> dict:
    """How many times longer OpenSim takes per frame than lbmsk (its per-frame figures)."""
    variant = lb["variants"].get("gait") or lb["variants"]["synthetic"]
    ratios = {f"over_{name}": ms_per_frame * 1e3 / variant["solvers"][name]["us_per_frame"] for name in SOLVER_NAMES}
    ratios["over_static_optimization_call_exact"] = ms_per_frame * 1e3 / variant["whole_call"]["us_per_frame"]
    ratios["variant"] = "gait" if lb["variants"].get("gait") else "synthetic"
    if lb.get("gait_id"):
        ratios["over_id_plus_static_optimization_exact_real_trial"] = ms_per_frame * 1e3 / lb["gait_id"]["id_plus_so_us_per_frame"]
    if lb.get("rate_limited"):
        ratios["over_rate_limited_qp_batched"] = ms_per_frame / lb["rate_limited"]["ms_per_frame"]
    return ratios


# ------------------------------------------------------------------------------ report


def print_report(report: dict) -> None:
    lb, m = report["lbmsk"], report["machine"]
    print(f"lbmsk {m['lbmsk']} static optimisation, 14 DoFs / 28 MTGs; machine: {m['machine']}, {m['cores']} cores, "
          f"Python {m['python']}, NumPy {m['numpy']}, OSQP {m['osqp']}, qpsolvers {m['qpsolvers']}")
    base = lb["baseline"]
    print(f"baseline: {base['operation']}: {base['best_s'] * 1e3:.3f} ms ({base['best_s'] * 1e9 / lb['frames']:.1f} ns/frame)")
    if lb.get("gait_note"):
        print(f"gait variant: skipped ({lb['gait_note']})")
    for key, v in lb["variants"].items():
        if v is None:
            continue
        print(f"\n[{key}] {v['frames']} frames: {v['description']}")
        print(f"  (frame, DoF) targets beyond capacity: {100 * v['share_beyond_capacity']:.1f} %; "
              f"frames with a reserve: {100 * v['share_frames_with_a_reserve']:.1f} %")
        print(f"  {'solver':<38} {'best [ms]':>10} {'µs/frame':>9} {'frames/s':>12} {'x baseline':>11}  target")
        for name in SOLVER_NAMES:
            s = v["solvers"][name]
            verdict = "met" if s["target_met"] else "MISSED"
            print(f"  {name + ' (best of ' + str(s['repeats']) + ')':<38} {s['best_s'] * 1e3:10.2f} {s['us_per_frame']:9.3f} "
                  f"{s['frames_per_s']:12,.0f} {s['best_s'] / base['best_s']:11.0f}  >= {s['target_frames_per_s']:,}: {verdict}")
        w = v["whole_call"]
        t = w["timing_of_last_s"]
        print(f"  {'static_optimization(), exact (best of ' + str(w['repeats']) + ')':<38} {w['best_s'] * 1e3:10.2f} "
              f"{w['us_per_frame']:9.3f} {w['frames_per_s']:12,.0f} {w['best_s'] / base['best_s']:11.0f}  "
              f"(mtg {t['mtg_s'] * 1e3:.1f} ms, solve {t['solve_s'] * 1e3:.1f} ms, excitations {t['excitations_s'] * 1e3:.1f} ms)")
        for name in ("qp", "qp-batched"):
            d = v["solvers"][name]["max_abs_diff_vs_exact"]
            print(f"  {name} vs exact: max |activation diff| {d['activations']:.1e}, max |reserve diff| {d['reserves_Nm']:.1e} N*m")
        scaling = ", ".join(f"{k}: {x['frames_per_s']:,.0f}" for k, x in v["qp_batched_scaling"].items())
        print(f"  info, qp-batched on the first frames only (frames: frames/s), one run each: {scaling}")
        c = v["cocontraction_info"]
        print(f"  info, cocontraction={c['cocontraction']:g} (no closed form), one run: qp-batched "
              f"{c['qp-batched']['frames_per_s']:,.0f} frames/s, qp {c['qp']['frames_per_s']:,.0f} frames/s; "
              f"qp vs qp-batched max |activation diff| {c['qp_vs_qp_batched_max_abs_diff']['activations']:.1e}")
    if lb.get("gait_id"):
        g = lb["gait_id"]
        print(f"\nreal trial, {g['frames']} frames: inverse_dynamics() {g['id_s'] * 1e3:.1f} ms; + static_optimization() "
              f"exact: {g['id_plus_so_us_per_frame']:.1f} µs/frame")
    r = lb.get("rate_limited")
    if r:
        iters = ", ".join(f"{i['iterations']} iterations ({i['status']})" for i in r["osqp"]) or "iterations not recorded"
        print(f"info: rate-limited qp-batched (rate_limits=True), first {r['frames']} frames of the real trial, once: "
              f"{r['seconds']:.1f} s = {r['ms_per_frame']:.1f} ms/frame ({r['frames_per_s']:,.1f} frames/s); OSQP: {iters}")
        print(f"  max |reserve| {r['max_abs_reserve_Nm']:.2f} N*m (exact: {r['max_abs_reserve_exact_Nm']:.2f}); max |activation "
              f"diff| vs exact {r['max_abs_activation_diff_vs_exact']:.2f}; frames with an excitation outside [0, 1]: "
              f"{r['percent_frames_excitation_outside_0_1']:.1f} % (exact: {r['percent_frames_excitation_outside_0_1_exact']:.1f} %)")
        for w in r["warnings"]:
            print(f"  warning: {w}")
    elif lb.get("rate_limited_note"):
        print(f"info: rate-limited qp-batched skipped ({lb['rate_limited_note']})")
    o = report.get("opensim")
    if o is None:
        if report.get("opensim_note"):
            print(f"\nOpenSim: skipped ({report['opensim_note']})")
        return
    print()
    if o["measured"]:
        print(f"OpenSim {o['version']} Static Optimization (AnalyzeTool), Gait2392 tutorial setup: {o['frames']} frames "
              f"(every 10th 1 kHz row), {o['muscles']} Hill muscles + {o['actuators'] - o['muscles']} reserve/residual "
              f"actuators; best of {o['repeats']} in a subprocess")
        print(f"  THE MODELS DIFFER: {o['muscles']} Hill muscles (OpenSim, nonlinear optimisation with muscle physiology) "
              f"vs 28 MTGs (lbmsk); the ratios compare cost per frame, not results")
        print(f"  construction (model, force set, loads) {o['construct_s'] * 1e3:.0f} ms; tool.run() {o['run_s']:.2f} s "
              f"= {o['ms_per_frame']:.1f} ms/frame (runs: {', '.join(f'{x:.2f}' for x in o['all_run_s'])} s)")
        ref = o.get("reference_check")
        if isinstance(ref, dict):
            print(f"  check: activations vs the shipped {GAIT_REFERENCE_ACTIVATION}: max |diff| {ref['max_abs_diff']:.1e} "
                  f"over {ref['columns']} columns")
        elif ref:
            print(f"  check: {ref}")
    else:
        print(f"OpenSim: NOT MEASURED IN THIS RUN ({report.get('opensim_note')}); reference figure from "
              f"{GAIT_DIR}/README.md: about {o['ms_per_frame']:g} ms per frame (151 frames, about 14 s)")
    q = o["ratios"]
    print(f"  OpenSim ms/frame / lbmsk per frame ({q['variant']} frames): exact {q['over_exact']:,.0f}x, "
          f"qp {q['over_qp']:,.0f}x, qp-batched {q['over_qp-batched']:,.0f}x, "
          f"static_optimization() exact {q['over_static_optimization_call_exact']:,.0f}x")
    if "over_id_plus_static_optimization_exact_real_trial" in q:
        print(f"  / lbmsk inverse dynamics + static_optimization() exact on the real trial, per frame: "
              f"{q['over_id_plus_static_optimization_exact_real_trial']:,.0f}x")
    if "over_rate_limited_qp_batched" in q:
        print(f"  / lbmsk rate-limited qp-batched per frame: {q['over_rate_limited_qp_batched']:.2f}x")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=10_000, help="frames per problem, default 10000")
    parser.add_argument("--repeats", type=int, default=20, help="best of N for exact and the numpy baseline, default 20")
    parser.add_argument("--qp-repeats", type=int, default=3, help="best of N for qp and qp-batched, default 3")
    parser.add_argument("--call-repeats", type=int, default=10, help="best of N for the static_optimization() call")
    parser.add_argument("--rate-limited-frames", type=int, default=500,
                        help="frames of the real trial for the rate-limited qp-batched (0: skip), default 500")
    parser.add_argument("--opensim", action="store_true", help="also time OpenSim's Static Optimization")
    parser.add_argument("--opensim-python", metavar="PATH",
                        help="interpreter that can import opensim (default: $LBMSK_OPENSIM_PYTHON, else this one if it can)")
    parser.add_argument("--opensim-repeats", type=int, default=1, help="repeats for OpenSim (about 14 s each), default 1")
    parser.add_argument("--json", metavar="OUT", type=Path, help="also write the numbers as JSON")
    add_quick(parser, frames=100, repeats=1, qp_repeats=1, call_repeats=1, rate_limited_frames=50, opensim=True, opensim_repeats=1)
    args = apply_quick(parser.parse_args(argv))
    if args.frames < 10:
        parser.error("--frames must be at least 10")

    repeats = {"exact": args.repeats, "qp": args.qp_repeats, "qp-batched": args.qp_repeats}
    lb: dict = {"frames": args.frames, "variants": {}}
    lb["baseline"] = bench_baseline(args.frames, args.repeats)
    params = mtg_parameters(quiet_subject(**BENCH_SUBJECT))
    synthetic = synthetic_frames(params, args.frames)
    lb["variants"]["synthetic"] = bench_solvers(synthetic, repeats)
    lb["variants"]["synthetic"]["whole_call"] = bench_whole_call(synthetic, args.call_repeats)
    if (GAIT_DIR / GAIT_KINEMATICS).exists():
        trial = gait_trial(3)
        gait = gait_frames(trial, args.frames)
        lb["variants"]["gait"] = bench_solvers(gait, repeats)
        lb["variants"]["gait"]["whole_call"] = bench_whole_call(gait, args.call_repeats)
        identified = trial["identified"]
        so_args = (trial["params"], identified.time, identified.q, identified.qd, identified.generalized_forces)
        t_so, _, _ = best_of(lambda: static_optimization(*so_args), args.call_repeats)
        n_trial = identified.time.size
        lb["gait_id"] = {"frames": n_trial, "id_s": trial["id_s"], "static_optimization_exact_s": t_so,
                         "id_plus_so_us_per_frame": 1e6 * (trial["id_s"] + t_so) / n_trial}
        if args.rate_limited_frames > 0:
            lb["rate_limited"] = bench_rate_limited(trial, args.rate_limited_frames)
        else:
            lb["rate_limited_note"] = "--rate-limited-frames 0"
    else:
        lb["variants"]["gait"] = None
        lb["gait_note"] = f"{GAIT_DIR / GAIT_KINEMATICS} not found"
        skipped("the real gait trial", lb["gait_note"])
        lb["rate_limited_note"] = "needs the real trial (random frames have no time order)"

    osim, note = None, None
    if args.opensim:
        python, why = opensim_interpreter(args.opensim_python)
        if not (GAIT_DIR / GAIT_SETUP).exists():
            note = f"{GAIT_DIR / GAIT_SETUP} not found"
        elif python is None:
            note = why
        else:
            with tempfile.TemporaryDirectory(prefix="lbmsk_bench_so_") as tmp:
                try:
                    osim = bench_opensim(Path(tmp), args.opensim_repeats, python)
                except (RuntimeError, OSError, ValueError, KeyError) as exc:
                    note = str(exc)
        if note is not None:
            skipped("OpenSim's Static Optimization", note)
        if osim is None:  # quote the README's figure instead, clearly labelled
            osim = {"measured": False, "ms_per_frame": README_OPENSIM_MS_PER_FRAME,
                    "source": f"{GAIT_DIR}/README.md (not measured in this run)"}
        osim["ratios"] = opensim_ratios(osim["ms_per_frame"], lb)

    report = {"lbmsk": lb, "opensim": osim, "opensim_note": note,
              "machine": {"machine": platform.machine(), "cores": os.cpu_count(), "python": platform.python_version(),
                          "numpy": np.__version__, "osqp": osqp.__version__, "qpsolvers": qpsolvers.__version__,
                          "lbmsk": LBMSK_VERSION}}
    print_report(report)
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    return report


if __name__ == "__main__":
    main()
    sys.exit(exit_code())
