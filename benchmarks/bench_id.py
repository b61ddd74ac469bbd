"""Benchmark: inverse dynamics of a 10,000-frame trial, stage by stage, against baselines in the same run.

Run as ``python benchmarks/bench_id.py [--frames 10000] [--repeats 5] [--opensim] [--json OUT]``.

What is measured (wall clock, ``time.perf_counter``, best of ``--repeats``):

- A synthetic trial is written to a temporary folder: smooth sinusoids for all 20 coordinates at
  1 kHz (angles in degrees), a ground-reaction file with loads under both feet and an OpenSim
  ExternalLoads XML that points at it.
- Each stage of the in-process pipeline, alone, on the previous stage's output: read (motion
  Storage + ExternalLoads), map (columns -> model coordinates), filter (6 Hz zero-lag Butterworth),
  spline (quintic-spline velocities and accelerations), loads (wrenches about the ground origin,
  filtered and resampled), RNEA (Pinocchio, external wrenches through ``fext``) and write (the
  generalized forces as a .sto).
- The whole ``inverse_dynamics(model, read_motion(motion_path, model), read_external_loads(xml_path), 6.0)`` call (files in, result in
  memory; the model is built once beforehand, its build time is reported apart), and that call
  followed by ``write_inverse_dynamics`` (files in, file out).

Baselines, in the same run so that the ratios do not depend on the machine:

- a bare Python loop of ``pin.rnea(model, data, q[k], v[k], a[k])`` into a preallocated array over
  the same frames; the ratio RNEA stage / bare loop shows what the per-frame bookkeeping for the
  external forces costs (target <= 1.5x). ``pin.rneaInParallel`` (ModelPool, 1 and 2 threads, no
  external forces) is shown for information.
- with ``--opensim``: OpenSim 4.6's InverseDynamicsTool on a trial of the same length for the
  Gait2354 model in ``../shared/data/opensim_gait2354_walk1`` (23 DoF, with torso; lbmsk's
  model has 20 DoF and no torso, so the two do not compute the same thing; the comparison is of
  pipeline cost per trial). OpenSim runs in a subprocess under ``--opensim-python`` (default: this
  interpreter if it can import opensim), so lbmsk's environment does not need it. Model loading
  (``opensim.Model(file)``) is timed apart from ``tool.run()``. Targets (issue 16): the whole
  in-process call >= 100x faster than ``tool.run()``, file in to file out (call + write) >= 80x.

Where the time goes and what was done about it (issue 16; A/B against the previous version in the
same session: benchmarks/README.md, "Issue 16 throughput work"): reading is numpy's ``loadtxt``
C parser (about 0.1 µs a number, the floor of what numpy offers); writing is
:mod:`lbmsk.io.number_format` (15 significant digits, unchanged bytes, ~0.12 µs a number); the RNEA
is Pinocchio's ``rneaInParallel`` (one thread per core: on a loaded machine it has one core) plus
the loads as J^T w in numpy; the spline is the bit-exact replica of scipy's ``make_interp_spline``.

The allocator is tuned as the ``lbmsk`` command tunes its own process (:mod:`lbmsk.cli.allocator`:
numpy's freed temporaries are reused instead of faulting in fresh pages); ``--default-allocator``
measures with glibc's defaults, as a program that calls lbmsk without tuning gets.

Nothing here asserts on timings; the verdicts printed against the targets are information.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

try:
    import lbmsk  # noqa: F401
except ImportError:  # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import pinocchio as pin
from _opensim import opensim_interpreter, run_opensim_worker
from _quick import add_quick, apply_quick, exit_code, skipped

from lbmsk import Subject
from lbmsk._version import __version__ as LBMSK_VERSION
from lbmsk.dynamics.inverse import (
    DEFAULT_FILTER_ORDER,
    InverseDynamicsResult,
    inverse_dynamics,
    rnea_frames,
    wrenches_from_external_forces,
)
from lbmsk.examples import FORCE_XML, LOADS_XML
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import motion_from_storage, read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.multibody import Model, build_model
from lbmsk.outputs.inverse_dynamics import write_inverse_dynamics
from lbmsk.signal.filtering import lowpass, sample_rate, spline_derivatives

RATE_HZ = 1000.0
LOWPASS_HZ = 6.0
GRAVITY = 9.80665
TARGET_RNEA_OVER_BARE = 1.5
TARGET_SPEEDUP_OVER_OPENSIM = 100.0  # whole in-process call (issue 16)
TARGET_FILE_SPEEDUP_OVER_OPENSIM = 80.0  # file in to file out (issue 16)
GAIT2354_DIR = Path(os.environ.get("LBMSK_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")) / "opensim_gait2354_walk1"
GAIT2354_MODEL = GAIT2354_DIR / "subject01_simbody.osim"
GAIT2354_IK = GAIT2354_DIR / "subject01_walk1_ik.mot"
GAIT2354_MASS_KG = 72.6
ALLOCATOR = "glibc's default (--default-allocator)"
BENCH_SUBJECT = {"sex": "male", "age": 25, "height": 1.80, "mass": 80.0, "dominant": "right"}


def best_of(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    """(best wall-clock seconds over ``repeats`` calls, the last call's result)."""
    best, result = math.inf, None
    for _ in range(repeats):
        gc.collect()
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


# ------------------------------------------------------------------------------ synthetic inputs


def opensim_precision(values: np.ndarray) -> np.ndarray:
    """Values rounded to 8 decimals, the precision of OpenSim's own .mot/.sto output, so that both
    tools read files like the ones users have (17-digit numbers take twice as long to parse)."""
    return np.round(values, 8)


def synthetic_coordinates(time_s: np.ndarray) -> np.ndarray:
    """q (n, 20) in SI units: the sinusoids of tests/unit/dynamics/test_inverse_dynamics.py ``_analytic_motion``."""
    rng = np.random.default_rng(11)
    amp = rng.uniform(0.1, 0.5, 20)
    amp[:3] = [0.3, 0.05, 0.1]
    freq = rng.uniform(0.5, 2.0, 20)
    phase = rng.uniform(0, 2 * math.pi, 20)
    offset = np.zeros(20)
    offset[1] = 0.95
    return offset + amp * np.sin(np.outer(time_s, 2 * math.pi * freq) + phase)


def write_grf(path: Path, time_s: np.ndarray, weight_n: float, cop_right: np.ndarray, cop_left: np.ndarray) -> None:
    """A GRF Storage with both feet loaded throughout: each foot carries half the weight +-30 %
    (the feet in antiphase at 1 Hz), +-10 % anterior-posterior and +-3 % mediolateral shear, a
    centre of pressure that rolls +-5 cm about ``cop_*`` (n, 3), and a +-2 N*m free moment about
    vertical. Columns ``ground_force_v*``, ``ground_force_p*``, ``ground_torque_*`` (right) and the
    same with prefix ``1_`` (left), as OpenSim's examples."""
    labels, columns = [], []
    for prefix, cop, phase in (("", cop_right, 0.0), ("1_", cop_left, math.pi)):
        s = np.sin(2 * math.pi * time_s + phase)
        c = np.cos(2 * math.pi * time_s + phase)
        force = np.column_stack([0.1 * weight_n * c, 0.5 * weight_n * (1.0 + 0.3 * s), 0.03 * weight_n * s])
        point = cop + np.column_stack([0.05 * c, np.zeros_like(s), np.zeros_like(s)])
        torque = np.column_stack([np.zeros_like(s), 2.0 * s, np.zeros_like(s)])
        labels += [f"{prefix}ground_force_v{a}" for a in "xyz"] + [f"{prefix}ground_force_p{a}" for a in "xyz"]
        labels += [f"{prefix}ground_torque_{a}" for a in "xyz"]
        columns += [force, point, torque]
    write_storage(path, time_s, labels, opensim_precision(np.hstack(columns)), name=path.stem)


def write_loads_xml(path: Path, grf_path: Path) -> None:
    """ExternalLoads XML in lbmsk.examples' format: right foot on calcn_r (no prefix), left on calcn_l (1_)."""
    forces = "".join(FORCE_XML.format(name=name, side=side, prefix=prefix)
                     for name, side, prefix in (("right", "r", ""), ("left", "l", "1_")))
    text = LOADS_XML.format(forces=forces, datafile=grf_path.resolve()).replace("squat_loads", path.stem)
    path.write_text(text, encoding="utf-8")


def write_lbmsk_trial(folder: Path, model: Model, n_frames: int) -> tuple[Path, Path]:
    """Motion (degrees) + GRF + ExternalLoads XML for the lbmsk model; returns (motion, xml)."""
    time_s = np.arange(n_frames) / RATE_HZ
    q = synthetic_coordinates(time_s)
    q_file = q.copy()
    rotational = [not c.translational for c in model.coordinates]
    q_file[:, rotational] = np.degrees(q_file[:, rotational])
    motion = folder / "bench.mot"
    write_storage(motion, time_s, model.coordinate_names, opensim_precision(q_file), in_degrees=True, name="bench")
    # Centres of pressure under the feet of the mean pose, carried along with the pelvis.
    q_mean = q.mean(axis=0)
    cops = []
    for side in ("r", "l"):
        foot = model.frame_position(f"foot_{side}", q_mean)
        cop = np.tile([foot[0], 0.0, foot[2]], (n_frames, 1))
        cop[:, 0] += q[:, 0] - q_mean[0]
        cops.append(cop)
    grf = folder / "bench_grf.mot"
    # the subject's whole weight (inverse_dynamics refuses feet that do not carry it, issue 24), not the
    # lower body's (the model's total mass): the benchmark figures do not depend on the loads' size
    write_grf(grf, time_s, model.subject.mass * GRAVITY, *cops)
    xml = folder / "bench_loads.xml"
    write_loads_xml(xml, grf)
    return motion, xml


def write_gait2354_trial(folder: Path, n_frames: int) -> tuple[Path, Path]:
    """A 1 kHz motion for Gait2354's 23 coordinates (names from the real IK trial's header):
    sinusoids of small amplitude (half the real trial's s.d., 1-10 deg or 0.5-5 cm) at 0.5-2 Hz
    around the real trial's means, in degrees; plus GRF and ExternalLoads XML on calcn_r/calcn_l."""
    ik = read_storage(GAIT2354_IK)
    names = list(ik.column_names)
    translational = np.array([name in ("pelvis_tx", "pelvis_ty", "pelvis_tz") for name in names])
    mean, spread = ik.data.mean(axis=0), ik.data.std(axis=0)
    amp = np.where(translational, np.clip(0.5 * spread, 0.005, 0.05), np.clip(0.5 * spread, 1.0, 10.0))
    rng = np.random.default_rng(23)
    freq, phase = rng.uniform(0.5, 2.0, len(names)), rng.uniform(0, 2 * math.pi, len(names))
    time_s = np.arange(n_frames) / RATE_HZ
    q = mean + amp * np.sin(np.outer(time_s, 2 * math.pi * freq) + phase)
    motion = folder / "gait2354_bench.mot"
    write_storage(motion, time_s, names, opensim_precision(q), in_degrees=True, name="gait2354_bench")
    pelvis_tx = q[:, names.index("pelvis_tx")]
    cops = [np.column_stack([pelvis_tx + 0.05, np.zeros(n_frames), np.full(n_frames, z)]) for z in (0.09, -0.09)]
    grf = folder / "gait2354_bench_grf.mot"
    write_grf(grf, time_s, GAIT2354_MASS_KG * GRAVITY, *cops)
    xml = folder / "gait2354_bench_loads.xml"
    write_loads_xml(xml, grf)
    return motion, xml


# ------------------------------------------------------------------------------ lbmsk stages


def stage_read(motion_path: Path, xml_path: Path):
    return read_storage(motion_path), read_external_loads(xml_path)


def stage_map(storage, model: Model):
    return motion_from_storage(storage, model)


def stage_filter(motion) -> np.ndarray:
    return lowpass(motion.q, sample_rate(motion.time), LOWPASS_HZ, DEFAULT_FILTER_ORDER)


def stage_spline(time_s: np.ndarray, q_filtered: np.ndarray):
    return spline_derivatives(time_s, q_filtered)


def stage_loads(forces, time_s: np.ndarray):
    return wrenches_from_external_forces(forces, time_s, LOWPASS_HZ, DEFAULT_FILTER_ORDER)


def stage_rnea(model: Model, q, qd, qdd, wrenches) -> np.ndarray:
    return rnea_frames(model, q, qd, qdd, wrenches)


def stage_write(result: InverseDynamicsResult, out_path: Path) -> Path:
    return write_inverse_dynamics(result, out_path)


def whole_call(model: Model, motion_path: Path, xml_path: Path) -> InverseDynamicsResult:
    return inverse_dynamics(model, read_motion(motion_path, model), read_external_loads(xml_path), LOWPASS_HZ)


def bare_rnea_loop(model: Model, q: np.ndarray, v: np.ndarray, a: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The floor for a per-frame Python loop: pin.rnea, no external forces, preallocated output."""
    pm, pd = model.pin_model, model.pin_data
    for k in range(q.shape[0]):
        tau[k] = pin.rnea(pm, pd, q[k], v[k], a[k])
    return tau


def rnea_in_parallel(pool, threads: int, q_cols, v_cols, a_cols, tau_cols) -> np.ndarray:
    """pin.rneaInParallel over (nv, n) column-major batches, no external forces."""
    pin.rneaInParallel(threads, pool, q_cols, v_cols, a_cols, tau_cols)
    return tau_cols


def bench_lbmsk(folder: Path, n_frames: int, repeats: int) -> dict:
    """Time every stage, the whole call and the baselines; returns seconds (best of ``repeats``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject(**BENCH_SUBJECT)
    t_build, model = best_of(lambda: build_model(subject), repeats)
    motion_path, xml_path = write_lbmsk_trial(folder, model, n_frames)
    out_path = folder / "bench_id.sto"

    s: dict[str, float] = {}
    s["read"], (storage, forces) = best_of(lambda: stage_read(motion_path, xml_path), repeats)
    s["map"], motion = best_of(lambda: stage_map(storage, model), repeats)
    s["filter"], q_filtered = best_of(lambda: stage_filter(motion), repeats)
    s["spline"], (q, qd, qdd) = best_of(lambda: stage_spline(motion.time, q_filtered), repeats)
    s["loads"], wrenches = best_of(lambda: stage_loads(forces, motion.time), repeats)
    s["rnea"], tau = best_of(lambda: stage_rnea(model, q, qd, qdd, wrenches), repeats)
    result = InverseDynamicsResult(motion.time.copy(), q, qd, qdd, tau, LOWPASS_HZ, list(motion.notes))
    s["write"], _ = best_of(lambda: stage_write(result, out_path), repeats)

    t_whole, whole = best_of(lambda: whole_call(model, motion_path, xml_path), repeats)
    t_file_to_file, _ = best_of(lambda: write_inverse_dynamics(whole_call(model, motion_path, xml_path), out_path),
                                repeats)
    same = float(np.abs(whole.generalized_forces - tau).max())  # the staged chain reproduces the whole call

    q_c, qd_c, qdd_c = (np.ascontiguousarray(x) for x in (q, qd, qdd))
    t_bare, _ = best_of(lambda: bare_rnea_loop(model, q_c, qd_c, qdd_c, np.empty((n_frames, model.pin_model.nv))),
                        repeats)
    t_rnea_noloads, _ = best_of(lambda: rnea_frames(model, q, qd, qdd), repeats)
    pool = pin.ModelPool(model.pin_model, 2)
    cols = [np.asfortranarray(x.T) for x in (q, qd, qdd)]
    tau_cols = np.zeros((model.pin_model.nv, n_frames), order="F")
    parallel = {}
    for threads in (1, 2):
        parallel[threads], _ = best_of(lambda n=threads: rnea_in_parallel(pool, n, *cols, tau_cols), repeats)
    bare = bare_rnea_loop(model, q_c, qd_c, qdd_c, np.empty((n_frames, model.pin_model.nv)))
    parallel_error = float(np.abs(tau_cols.T - bare).max())

    return {
        "frames": n_frames, "rate_hz": RATE_HZ, "dof": model.pin_model.nv, "repeats": repeats,
        "model_build_s": t_build, "stages_s": s, "stages_sum_s": sum(s.values()),
        "whole_call_s": t_whole, "whole_call_plus_write_s": t_file_to_file,
        "whole_call_frames_per_s": n_frames / t_whole,
        "staged_vs_whole_max_abs_diff": same,
        "bare_rnea_loop_s": t_bare, "rnea_stage_over_bare_loop": s["rnea"] / t_bare,
        "rnea_frames_without_loads_s": t_rnea_noloads,
        "rnea_in_parallel_s": {str(k): v for k, v in parallel.items()},
        "rnea_in_parallel_max_abs_diff": parallel_error,
    }


# ------------------------------------------------------------------------------ OpenSim

# Runs under the OpenSim interpreter (which need not have lbmsk): argv[1] is a JSON spec, the
# timings go to spec["out"] as JSON. A fresh Model and tool each repeat, so no state carries over.
OPENSIM_WORKER = r"""
import json, sys, time
import opensim as osim
spec = json.load(open(sys.argv[1]))
load, run = [], []
for i in range(spec["repeats"]):
    t0 = time.perf_counter()
    model = osim.Model(spec["model"])
    t1 = time.perf_counter()
    tool = osim.InverseDynamicsTool()
    tool.setModel(model)
    tool.setCoordinatesFileName(spec["coordinates"])
    tool.setExternalLoadsFileName(spec["external_loads"])
    tool.setLowpassCutoffFrequency(spec["lowpass_hz"])
    tool.setStartTime(spec["t0"])
    tool.setEndTime(spec["t1"])
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(spec["results_dir"])
    tool.setOutputGenForceFileName(spec["output"])
    ok = tool.run()
    t2 = time.perf_counter()
    if not ok:
        sys.exit("InverseDynamicsTool.run() returned false")
    load.append(t1 - t0)
    run.append(t2 - t1)
storage = osim.Storage(spec["results_dir"] + "/" + spec["output"])
json.dump({"version": osim.__version__, "load_s": load, "run_s": run, "output_rows": storage.getSize(),
           "output_columns": storage.getColumnLabels().getSize() - 1}, open(spec["out"], "w"))
"""


def bench_opensim(folder: Path, n_frames: int, repeats: int, python: str) -> dict:
    motion, xml = write_gait2354_trial(folder, n_frames)
    results_dir = folder / "opensim_results"
    results_dir.mkdir(exist_ok=True)
    out_path = folder / "opensim_times.json"
    spec = {"model": str(GAIT2354_MODEL), "coordinates": str(motion), "external_loads": str(xml),
            "lowpass_hz": LOWPASS_HZ, "t0": 0.0, "t1": (n_frames - 1) / RATE_HZ, "repeats": repeats,
            "results_dir": str(results_dir), "output": "gait2354_bench_id.sto", "out": str(out_path)}
    times = run_opensim_worker(python, OPENSIM_WORKER, spec, folder)
    return {
        "interpreter": python, "version": times["version"], "model": str(GAIT2354_MODEL), "dof": 23,
        "frames": n_frames, "repeats": repeats, "output_rows": times["output_rows"],
        "output_columns": times["output_columns"],
        "model_load_s": min(times["load_s"]), "run_s": min(times["run_s"]),
        "load_plus_run_s": min(a + b for a, b in zip(times["load_s"], times["run_s"])),
        "all_load_s": times["load_s"], "all_run_s": times["run_s"],
    }


def speedups_over_opensim(lb: dict, osim: dict) -> dict[str, float]:
    """How many times longer OpenSim takes than lbmsk, for three matching pairs of measurements."""
    return {
        "run_over_whole_call": osim["run_s"] / lb["whole_call_s"],
        "run_over_whole_call_plus_write": osim["run_s"] / lb["whole_call_plus_write_s"],
        "load_run_over_build_call_write":
            osim["load_plus_run_s"] / (lb["whole_call_plus_write_s"] + lb["model_build_s"]),
    }


# ------------------------------------------------------------------------------ report

STAGE_LABELS = {
    "read": "read    read_storage + read_external_loads",
    "map": "map     motion_from_storage",
    "filter": "filter  lowpass 6 Hz (coordinates)",
    "spline": "spline  spline_derivatives",
    "loads": "loads   wrenches_from_external_forces",
    "rnea": "RNEA    rnea_frames with wrenches",
    "write": "write   write_inverse_dynamics",
}


def print_report(lb: dict, osim: dict | None, osim_note: str | None) -> None:
    n = lb["frames"]

    def row(label: str, seconds: float, extra: str = "") -> None:
        print(f"  {label:<46} {seconds * 1e3:10.2f} {seconds * 1e6 / n:9.3f}  {extra}")

    print(f"lbmsk {LBMSK_VERSION} inverse dynamics: {n} frames at {lb['rate_hz']:g} Hz ({n / lb['rate_hz']:g} s), "
          f"{lb['dof']} DoF, GRF under both feet; best of {lb['repeats']}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"Pinocchio {pin.__version__}, NumPy {np.__version__}; allocator: {ALLOCATOR}")
    print(f"  {'stage':<46} {'best [ms]':>10} {'µs/frame':>9}  share of stages")
    for key, label in STAGE_LABELS.items():
        row(label, lb["stages_s"][key], f"{100 * lb['stages_s'][key] / lb['stages_sum_s']:5.1f} %")
    row("sum of the stages", lb["stages_sum_s"])
    row("whole inverse_dynamics(model, mot, xml, 6.0)", lb["whole_call_s"],
        f"{lb['whole_call_frames_per_s']:,.0f} frames/s")
    row("whole call + write_inverse_dynamics", lb["whole_call_plus_write_s"],
        f"{n / lb['whole_call_plus_write_s']:,.0f} frames/s")
    row("(model build, once per subject)", lb["model_build_s"])
    print("baselines, same run:")
    row("bare pin.rnea loop, no fext, preallocated", lb["bare_rnea_loop_s"])
    row("rnea_frames without loads", lb["rnea_frames_without_loads_s"])
    for threads, seconds in lb["rnea_in_parallel_s"].items():
        row(f"pin.rneaInParallel, {threads} thread(s), no fext", seconds)
    ratio = lb["rnea_stage_over_bare_loop"]
    verdict = "within target" if ratio <= TARGET_RNEA_OVER_BARE else "ABOVE TARGET"
    print(f"  RNEA stage / bare loop: {ratio:.2f}x (target <= {TARGET_RNEA_OVER_BARE}x: {verdict})")
    print(f"  check: staged chain vs whole call max |diff| {lb['staged_vs_whole_max_abs_diff']:.1e}; "
          f"rneaInParallel vs loop {lb['rnea_in_parallel_max_abs_diff']:.1e}")
    if osim is None:
        if osim_note:
            print(f"OpenSim: skipped ({osim_note})")
        return
    print(f"OpenSim {osim['version']} InverseDynamicsTool, Gait2354 ({osim['dof']} DoF, with torso; lbmsk's model: "
          f"{lb['dof']} DoF, no torso; the models differ, so this compares pipeline cost, not results)")
    print(f"  {osim['frames']} frames at {lb['rate_hz']:g} Hz, lowpass 6 Hz, muscles excluded, GRF on calcn_r/calcn_l; "
          f"best of {osim['repeats']} in a subprocess; output {osim['output_rows']} rows x {osim['output_columns']}")
    print(f"  {'':<46} {'best [ms]':>10} {'µs/frame':>9}")
    row("model loading  opensim.Model(osim)", osim["model_load_s"])
    row("tool.run()  (excludes model loading)", osim["run_s"])
    row("model loading + tool.run()", osim["load_plus_run_s"])
    speedup = osim["speedup"]
    verdict = "within target" if speedup["run_over_whole_call"] >= TARGET_SPEEDUP_OVER_OPENSIM else "BELOW TARGET"
    print(f"  OpenSim tool.run() / lbmsk whole inverse_dynamics() call: {speedup['run_over_whole_call']:.0f}x "
          f"(target >= {TARGET_SPEEDUP_OVER_OPENSIM:g}x: {verdict})")
    verdict = ("within target" if speedup["run_over_whole_call_plus_write"] >= TARGET_FILE_SPEEDUP_OVER_OPENSIM
               else "BELOW TARGET")
    print(f"  OpenSim tool.run() / lbmsk whole call + write (both file in, file out): "
          f"{speedup['run_over_whole_call_plus_write']:.0f}x (target >= {TARGET_FILE_SPEEDUP_OVER_OPENSIM:g}x: {verdict})")
    print(f"  OpenSim model loading + run / lbmsk model build + whole call + write: "
          f"{speedup['load_run_over_build_call_write']:.0f}x")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=10_000, help="frames in the trial (1 kHz), default 10000")
    parser.add_argument("--repeats", type=int, default=5, help="best of N repeats per measurement, default 5")
    parser.add_argument("--opensim", action="store_true", help="also time OpenSim's InverseDynamicsTool")
    parser.add_argument("--opensim-python", metavar="PATH",
                        help="interpreter that can import opensim (default: $LBMSK_OPENSIM_PYTHON, else this one if it can)")
    parser.add_argument("--opensim-repeats", type=int, default=None, help="repeats for OpenSim (default: --repeats)")
    parser.add_argument("--json", metavar="OUT", type=Path, help="also write the numbers as JSON")
    parser.add_argument("--default-allocator", action="store_true",
                        help="leave glibc's allocator as it is (default: tuned as the lbmsk command tunes its process)")
    add_quick(parser, frames=200, repeats=1, opensim=True, opensim_repeats=1)
    args = apply_quick(parser.parse_args(argv))
    if args.frames < 100:
        parser.error("--frames must be at least 100")
    global ALLOCATOR
    if not args.default_allocator:
        from lbmsk.cli.allocator import tune_allocator

        ALLOCATOR = "tuned as the lbmsk command tunes it (lbmsk.cli.allocator)" if tune_allocator() else "default (no glibc)"

    with tempfile.TemporaryDirectory(prefix="lbmsk_bench_id_") as tmp:
        folder = Path(tmp)
        lb = bench_lbmsk(folder, args.frames, args.repeats)
        osim, note = None, None
        if args.opensim:
            python, why = opensim_interpreter(args.opensim_python)
            if not GAIT2354_MODEL.exists():
                note = f"{GAIT2354_MODEL} not found"
            elif python is None:
                note = why
            else:
                try:
                    osim = bench_opensim(folder, args.frames, args.opensim_repeats or args.repeats, python)
                    osim["speedup"] = speedups_over_opensim(lb, osim)
                except (RuntimeError, OSError) as exc:
                    note = str(exc)
            if note is not None:
                skipped("OpenSim's InverseDynamicsTool", note)
        print_report(lb, osim, note)

    report = {"lbmsk": lb, "opensim": osim, "opensim_note": note,
              "machine": {"machine": platform.machine(), "cores": os.cpu_count(), "python": platform.python_version(),
                          "pinocchio": pin.__version__, "numpy": np.__version__, "lbmsk": LBMSK_VERSION},
              "allocator": ALLOCATOR}
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    return report


if __name__ == "__main__":
    main()
    sys.exit(exit_code())
