"""lbmsk's inverse kinematics against OpenSim 4.6's InverseKinematicsTool on the same trials, timed in
the same run: the real Gait2354 walk (subject01_walk1.trc, 0.4-1.6 s, 73 frames at 60 Hz) and a
10,000-frame synthetic trial made of that walk's frames played forward and back (so that it has no
jumps) with 1 mm of Gaussian noise on every marker, written as one TRC file that both tools read.

lbmsk: ``calibrate`` on subject01_static.trc with the shipped ``gait2354`` map (male 25 y, 1.75 m,
72.6 kg), then ``inverse_kinematics`` in process (reading the TRC and writing excluded: the IK
solve alone, best of ``--repeats``), and the ``lbmsk ik`` command in a subprocess for the long trial
(interpreter start, reading, solving and writing all included). OpenSim: ``subject01_Setup_IK.xml``
with its scaled model ``subject01_simbody.osim`` (its marker set, weights and accuracy 1e-5), the
marker file and time range replaced per trial; ``tool.run()`` timed (model loading apart).

**The models differ** (Gait2354: 23 DoF with a torso and arm markers; lbmsk: 20 DoF, then the three
lumbar angles from the torso markers, arm markers unused), so the ratio compares the cost of
answering the same question on the same data.

OpenSim runs in a separate interpreter: ``--opensim-python`` or ``$LBMSK_OPENSIM_PYTHON``, else this
interpreter if it can import opensim. The data are read in place (no licence: never copied into the
repository).

    python benchmarks/bench_ik.py [--opensim-python VENV/bin/python] [--frames 10000] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _quick import add_quick, apply_quick, exit_code, skipped

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import numpy as np
from _gait_data import GAIT2354, SUBJECT, add_data_argument, data_folder, quiet_warnings, subject
from _opensim import opensim_interpreter

WALK = "subject01_walk1.trc"
STATIC = "subject01_static.trc"
SETUP = "subject01_Setup_IK.xml"
MODEL = "subject01_simbody.osim"
WINDOW = (0.4, 1.6)

WORKER = r"""
import json, sys, time
spec = json.load(open(sys.argv[1]))
import opensim as osim
osim.Logger.setLevelString("warn")
out = {"opensim_version": osim.__version__, "trials": {}}
for trial in spec["trials"]:
    start = time.perf_counter()
    model = osim.Model(spec["model"])
    model.initSystem()
    load = time.perf_counter() - start
    tool = osim.InverseKinematicsTool(spec["setup"])
    tool.setModel(model)
    tool.setMarkerDataFileName(trial["trc"])
    tool.setStartTime(trial["t0"])
    tool.setEndTime(trial["t1"])
    tool.setOutputMotionFileName(trial["out"])
    tool.set_report_errors(False)
    tool.set_report_marker_locations(False)
    start = time.perf_counter()
    tool.run()
    run = time.perf_counter() - start
    out["trials"][trial["name"]] = {"load_s": load, "run_s": run}
json.dump(out, open(spec["out"], "w"))
"""


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def long_trial(walk, frames: int, seed: int = 0):
    """``frames`` frames at the walk's rate: the walk's window forward, back, forward, ... + 1 mm noise."""
    from lbmsk.model.markers import MarkerTrajectories

    window = walk.between(*WINDOW)
    order = np.concatenate([np.arange(window.n_frames), np.arange(window.n_frames - 2, 0, -1)])
    index = np.resize(order, frames)
    rng = np.random.default_rng(seed)
    positions = window.ground_p_markers[index] + rng.normal(0.0, 1e-3, (frames, len(window.labels), 3))
    dt = float(np.median(np.diff(window.time)))
    return MarkerTrajectories(np.arange(frames) * dt, window.labels, positions)


def run_lbmsk(folder: Path, work: Path, frames: int, repeats: int) -> dict:
    from lbmsk.io.trc import read_trc, write_trc
    from lbmsk.kinematics.calibrate import calibrate
    from lbmsk.kinematics.ik import inverse_kinematics
    from lbmsk.kinematics.marker_map import marker_map_toml, read_marker_map
    from lbmsk.model.multibody import build_model

    model = build_model(subject())
    static = read_trc(folder / STATIC)
    start = time.perf_counter()
    calibrated = calibrate(model, static, read_marker_map("gait2354", model.skeleton, model.subject.height,
                                                                 sex=model.subject.sex))
    calibrate_s = time.perf_counter() - start
    (work / "subject_markers.toml").write_text(marker_map_toml(calibrated.marker_map, ["lbmsk_version=bench"]))
    walk_all = read_trc(folder / WALK)
    walk = walk_all.between(*WINDOW)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        result = inverse_kinematics(model, walk, calibrated.marker_map)
        best = min(best, time.perf_counter() - start)
    synthetic = long_trial(walk_all, frames)
    write_trc(work / "long.trc", synthetic, units="mm")
    synthetic = read_trc(work / "long.trc")  # as OpenSim reads it (mm to 1e-6 mm)
    start = time.perf_counter()
    long_result = inverse_kinematics(model, synthetic, calibrated.marker_map)
    long_s = time.perf_counter() - start
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    flags = ["--sex", SUBJECT["sex"], "--age", str(SUBJECT["age"]), "--height", str(SUBJECT["height"]),
             "--mass", str(SUBJECT["mass"])]
    command = [sys.executable, "-W", "ignore", "-m", "lbmsk", "ik", str(work / "long.trc"), *flags,
               "--markers", str(work / "subject_markers.toml"), "-o", str(work / "long_lbmsk.mot")]
    start = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    cli_s = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"lbmsk ik failed: {done.stderr.strip()}")
    return {"calibrate_s": calibrate_s, "walk_frames": walk.n_frames, "walk_ik_s": best,
            "walk_frames_per_s": walk.n_frames / best, "walk_iterations_mean": float(result.iterations.mean()),
            "walk_marker_rms_mean_mm": 1e3 * float(result.marker_rms.mean()),
            "walk_marker_rms_max_mm": 1e3 * float(result.marker_rms.max()),
            "long_frames": synthetic.n_frames, "long_ik_s": long_s, "long_frames_per_s": synthetic.n_frames / long_s,
            "long_marker_rms_mean_mm": 1e3 * float(long_result.marker_rms.mean()),
            "long_cli_wall_s": cli_s, "long_cli_frames_per_s": synthetic.n_frames / cli_s}


def run_opensim(python: str, folder: Path, work: Path, frames: int) -> dict:
    for name in (SETUP, MODEL, WALK):
        shutil.copy(folder / name, work / name)
        (work / name).chmod(0o644)
    dt = 1.0 / 60.0
    spec = {"model": MODEL, "setup": SETUP, "out": str(work / "opensim_result.json"),
            "trials": [{"name": "walk", "trc": WALK, "t0": WINDOW[0], "t1": WINDOW[1], "out": "walk_osim.mot"},
                       {"name": "long", "trc": "long.trc", "t0": 0.0, "t1": (frames - 1) * dt * 1.0000001,
                        "out": "long_osim.mot"}]}
    (work / "spec.json").write_text(json.dumps(spec), encoding="utf-8")
    with open(work / "opensim.log", "w", encoding="utf-8") as log:
        done = subprocess.run([python, "-c", WORKER, str(work / "spec.json")], cwd=work, stdout=log,
                              stderr=subprocess.STDOUT, check=False)
    if done.returncode != 0 or not Path(spec["out"]).exists():
        tail = (work / "opensim.log").read_text(encoding="utf-8", errors="replace").splitlines()[-12:]
        return {"error": f"OpenSim worker failed (exit {done.returncode}):\n    " + "\n    ".join(tail)}
    result = json.loads(Path(spec["out"]).read_text(encoding="utf-8"))
    walk_frames = 73
    result["walk_frames_per_s"] = walk_frames / result["trials"]["walk"]["run_s"]
    result["long_frames_per_s"] = frames / result["trials"]["long"]["run_s"]
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--opensim-python", help="interpreter that can import opensim 4.6 (or $LBMSK_OPENSIM_PYTHON)")
    parser.add_argument("--frames", type=int, default=10_000, help="frames of the synthetic trial (default 10000)")
    parser.add_argument("--repeats", type=int, default=3, help="best of N for the walk (default 3)")
    parser.add_argument("--skip-opensim", action="store_true", help="time lbmsk only")
    parser.add_argument("--json", type=Path, help="write the numbers here")
    add_quick(parser, frames=200, repeats=1)
    args = apply_quick(parser.parse_args(argv))
    quiet_warnings()
    folder = data_folder(args, GAIT2354)
    print(f"Python {platform.python_version()}, {os.cpu_count()} cores, load average {load_average()}")
    report: dict = {"load_average_start": load_average(), "frames": args.frames}
    with tempfile.TemporaryDirectory(prefix="bench_ik_") as tmp:
        work = Path(tmp)
        ours = run_lbmsk(folder, work, args.frames, args.repeats)
        report["lbmsk"] = ours
        print(f"lbmsk calibrate {ours['calibrate_s'] * 1e3:.0f} ms; IK walk {ours['walk_frames']} frames in "
              f"{ours['walk_ik_s'] * 1e3:.0f} ms = {ours['walk_frames_per_s']:.0f} frames/s "
              f"({ours['walk_iterations_mean']:.1f} iterations/frame, marker RMS mean {ours['walk_marker_rms_mean_mm']:.1f} mm, "
              f"worst frame {ours['walk_marker_rms_max_mm']:.1f} mm)")
        print(f"lbmsk IK synthetic {ours['long_frames']} frames: {ours['long_ik_s']:.2f} s = "
              f"{ours['long_frames_per_s']:.0f} frames/s in process; 'lbmsk ik' command {ours['long_cli_wall_s']:.2f} s = "
              f"{ours['long_cli_frames_per_s']:.0f} frames/s")
        python, why = (None, "--skip-opensim") if args.skip_opensim else opensim_interpreter(args.opensim_python)
        if python is None:
            print(f"OpenSim not run: {why}")
            skipped("OpenSim's InverseKinematicsTool", why)
            report["opensim"] = {"error": why}
        else:
            theirs = run_opensim(python, folder, work, args.frames)
            report["opensim"] = theirs
            if "error" in theirs:
                print(theirs["error"])
            else:
                walk, long = theirs["trials"]["walk"], theirs["trials"]["long"]
                print(f"OpenSim {theirs['opensim_version']} InverseKinematicsTool ({why}): walk tool.run() "
                      f"{walk['run_s']:.2f} s = {theirs['walk_frames_per_s']:.0f} frames/s; synthetic "
                      f"{long['run_s']:.1f} s = {theirs['long_frames_per_s']:.0f} frames/s (model load "
                      f"{long['load_s']:.2f} s apart)")
                report["ratio_walk"] = ours["walk_frames_per_s"] / theirs["walk_frames_per_s"]
                report["ratio_long_in_process"] = ours["long_frames_per_s"] / theirs["long_frames_per_s"]
                report["ratio_long_cli"] = ours["long_cli_frames_per_s"] / theirs["long_frames_per_s"]
                print(f"lbmsk / OpenSim frames per second: walk {report['ratio_walk']:.1f}x; synthetic "
                      f"{report['ratio_long_in_process']:.1f}x in process, {report['ratio_long_cli']:.1f}x "
                      "as the whole 'lbmsk ik' command (target >= 20x)")
    report["load_average_end"] = load_average()
    print(f"load average at the end {report['load_average_end']}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1, default=float), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
