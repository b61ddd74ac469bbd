"""OpenSim Moco's MocoInverse against lbmsk's time-coupled static optimisation (``so --solver dynamic``) on
the same window of the real Gait2392 walking trial, timed in the same run.

MocoInverse (OpenSim 4.6, CasADi + IPOPT) solves the muscle-redundancy problem with activation dynamics
over the prescribed kinematics, as in OpenSim's exampleMocoInverse: the tutorial's
``subject01_simbody_adjusted_StaticOp.osim`` with ``foot_floor_loads.xml`` (ModOpAddExternalLoads),
rigid tendons (ModOpIgnoreTendonCompliance), its 92 Thelen muscles replaced by DeGroote-Fregly 2016
muscles without passive fibre force and with the active force-length curve widened 1.5x, reserve
actuators of optimal force 1 on every coordinate (the pelvis's are its residuals), kinematics
``subject01_walk1_Kinematics.sto`` unfiltered (as the tutorial's SO setup), mesh interval 0.02 s,
Moco's default tolerances. lbmsk runs ``python -m lbmsk so`` with ``--solver dynamic`` on the same
file, loads and window (no low-pass, ``--profile opensim --source-model`` that .osim, male 25 y,
1.75 m, 72.6 kg) in a subprocess (interpreter start, reading, inverse dynamics, solve and writing all
included), and the same in process (``inverse_dynamics`` + ``static_optimization``).

**The models differ**: 92 Hill muscles on 23 coordinates, transcribed on a 0.02 s mesh, against 28
MTGs on 14 joint coordinates at every 1 kHz frame. The ratio compares the cost of answering the same
question on the same data, not the answers. For information the script also gives Pearson r between
Moco's activations of the muscle groups of ``compare_opensim_so.py`` and lbmsk's MTGs.

OpenSim runs in a separate interpreter (lbmsk's environment does not need it): ``--opensim-python``
or ``$LBMSK_OPENSIM_PYTHON``, else this interpreter if it can import opensim. MocoInverse took 6.5 min
for a 0.5 s window on this 2-core machine, so the default window is 0.5-1.0 s (``--window``).

    python benchmarks/bench_moco_inverse.py --opensim-python VENV/bin/python [--window 0.5 1.0] [--json out.json]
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
from _gait_data import GAIT2392, SO_KINEMATICS, SO_LOADS, SO_MODEL, SUBJECT, add_data_argument, data_folder, quiet_warnings, subject
from _opensim import OPENSIM_PYTHON_ENV as OPENSIM_ENV
from _opensim import opensim_interpreter
from compare_opensim_so import GROUPS, POS, max_isometric_forces, pearson

MESH_INTERVAL_S = 0.02
DEFAULT_WINDOW = (0.5, 1.0)

WORKER = r"""
import json, sys, time
spec = json.load(open(sys.argv[1]))
import opensim as osim
osim.Logger.setLevelString("warn")
start = time.perf_counter()
processor = osim.ModelProcessor(spec["model"])
processor.append(osim.ModOpAddExternalLoads(spec["loads"]))
processor.append(osim.ModOpIgnoreTendonCompliance())
processor.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
processor.append(osim.ModOpIgnorePassiveFiberForcesDGF())
processor.append(osim.ModOpScaleActiveFiberForceCurveWidthDGF(1.5))
processor.append(osim.ModOpAddReserves(1.0))
inverse = osim.MocoInverse()
inverse.setModel(processor)
table = osim.TableProcessor(spec["kinematics"])
table.append(osim.TabOpUseAbsoluteStateNames())
inverse.setKinematics(table)
inverse.set_initial_time(spec["t0"])
inverse.set_final_time(spec["t1"])
inverse.set_mesh_interval(spec["mesh_interval"])
inverse.set_kinematics_allow_extra_columns(True)
setup = time.perf_counter() - start
start = time.perf_counter()
inverse_solution = inverse.solve()  # keep it: the MocoSolution below is a reference into it
solve = time.perf_counter() - start
solution = inverse_solution.getMocoSolution()
out = {"opensim_version": osim.__version__, "setup_s": setup, "solve_s": solve,
       "success": bool(solution.success()), "status": solution.getStatus(),
       "iterations": int(solution.getNumIterations()), "objective": float(solution.getObjective()),
       "solver_duration_s": float(solution.getSolverDuration()) if hasattr(solution, "getSolverDuration") else None,
       "n_states": int(solution.getNumStates()), "n_controls": int(solution.getNumControls()),
       "n_times": int(solution.getNumTimes())}
json.dump(out, open(spec["out"], "w"))  # the timing first, should reading the trajectories fail
if solution.success():
    names = list(solution.getStateNames())
    wanted = [n for n in names if n.endswith("/activation")]
    out["time"] = list(solution.getTimeMat())
    out["activations"] = {n.split("/")[2]: list(solution.getStateMat(n)) for n in wanted}
json.dump(out, open(spec["out"], "w"))
"""


def run_moco(python: str, folder: Path, window: tuple[float, float], work: Path, timeout: float) -> dict:
    for name in (SO_MODEL, SO_LOADS, SO_KINEMATICS, "subject01_walk1_grf.mot"):  # the XML names its data file
        shutil.copy(folder / name, work / name)
        (work / name).chmod(0o644)
    spec = {"model": SO_MODEL, "loads": SO_LOADS, "kinematics": SO_KINEMATICS, "t0": window[0], "t1": window[1],
            "mesh_interval": MESH_INTERVAL_S, "out": str(work / "moco_result.json")}
    (work / "spec.json").write_text(json.dumps(spec), encoding="utf-8")
    log = work / "moco.log"
    start = time.perf_counter()
    try:
        with open(log, "w", encoding="utf-8") as handle:
            done = subprocess.run([python, "-c", WORKER, str(work / "spec.json")], cwd=work, stdout=handle,
                                  stderr=subprocess.STDOUT, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"MocoInverse did not finish within --moco-timeout {timeout:g} s"}
    wall = time.perf_counter() - start
    if done.returncode != 0 or not Path(spec["out"]).exists():
        tail = log.read_text(encoding="utf-8", errors="replace").splitlines()[-12:]
        return {"error": f"OpenSim worker failed (exit {done.returncode}):\n    " + "\n    ".join(tail)}
    result = json.loads(Path(spec["out"]).read_text(encoding="utf-8"))
    result["process_wall_s"] = wall
    return result


def run_lbmsk_cli(folder: Path, window: tuple[float, float], work: Path) -> dict:
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")])),
               PYTHONWARNINGS="ignore")
    command = [sys.executable, "-m", "lbmsk", "so", str(folder / SO_KINEMATICS), "--loads", str(folder / SO_LOADS),
               "--lowpass", "0", "--time-range", repr(window[0]), repr(window[1]), "--profile", "opensim",
               "--source-model", str(folder / SO_MODEL), "--sex", SUBJECT["sex"], "--age", repr(SUBJECT["age"]),
               "--height", repr(SUBJECT["height"]), "--mass", repr(SUBJECT["mass"]), "--solver", "dynamic",
               "-o", str(work / "lbmsk_so")]
    start = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"lbmsk so failed (exit {done.returncode}): {done.stderr[-2000:]}")
    return {"wall_s": wall, "command": " ".join(["python", "-m", "lbmsk", *command[3:]])}


def run_lbmsk_in_process(folder: Path, window: tuple[float, float]):
    import lbmsk
    from lbmsk.io import read_external_loads, read_motion
    from lbmsk.muscle import mtg_parameters

    sub = subject()
    start = time.perf_counter()
    model = lbmsk.build_model(sub)
    motion = read_motion(folder / SO_KINEMATICS, model, profile="opensim", source_model=folder / SO_MODEL)
    result = lbmsk.inverse_dynamics(model, motion, read_external_loads(folder / SO_LOADS), None, time_range=window)
    id_s = time.perf_counter() - start
    so = lbmsk.static_optimization(mtg_parameters(sub), result.time, result.q, result.qd, result.generalized_forces,
                                   solver="dynamic")
    total = time.perf_counter() - start
    return {"frames": int(result.time.size), "id_s": id_s, "so_s": total - id_s, "total_s": total,
            "solve_s": so.timing["solve_s"], "status": so.solution.status}, so


def moco_correlations(moco: dict, so, folder: Path) -> list[dict]:
    """Pearson r of Moco's force-weighted group activations and lbmsk's MTG activations, on Moco's times."""
    from lbmsk.model.coordinates import JOINT_NAMES

    fmax = max_isometric_forces(folder / SO_MODEL)
    t = np.asarray(moco["time"])
    rows = []
    for group, muscles, coordinate, direction in GROUPS:
        for side in ("r", "l"):
            names = [f"{m}_{side}" for m in muscles]
            if not all(n in moco["activations"] for n in names):
                continue
            w = np.array([fmax[n] for n in names])
            ref = np.stack([moco["activations"][n] for n in names], axis=1) @ w / w.sum()
            a = np.interp(t, so.time, so.activations[direction, :, JOINT_NAMES.index(f"{coordinate}_{side}")])
            rows.append({"group": group, "side": side, "mtg": f"{coordinate}_{side}_{'pos' if direction == POS else 'neg'}",
                         "r": pearson(a, ref), "moco_mean": float(ref.mean()), "lbmsk_mean": float(a.mean())})
    return rows


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--opensim-python", help=f"interpreter that can import opensim 4.6 (or ${OPENSIM_ENV})")
    parser.add_argument("--window", type=float, nargs=2, default=DEFAULT_WINDOW, metavar=("T0", "T1"),
                        help="s, within the trial's 0.5-1.999 s (default 0.5 1.0)")
    parser.add_argument("--moco-timeout", type=float, default=3600.0, help="s, give up on MocoInverse after this")
    parser.add_argument("--skip-moco", action="store_true", help="time lbmsk only")
    parser.add_argument("--json", type=Path, help="write the numbers here")
    add_quick(parser, window=(0.5, 0.54))
    args = apply_quick(parser.parse_args(argv))
    quiet_warnings()
    window = (float(args.window[0]), float(args.window[1]))
    folder = data_folder(args, GAIT2392)
    started = time.perf_counter()
    print(f"Python {platform.python_version()}, {os.cpu_count()} cores, load average {load_average()}; window "
          f"{window[0]}-{window[1]} s of {SO_KINEMATICS}")
    report: dict = {"window_s": window, "mesh_interval_s": MESH_INTERVAL_S, "load_average_start": load_average()}

    with tempfile.TemporaryDirectory(prefix="bench_moco_") as tmp:
        work = Path(tmp)
        inproc, so = run_lbmsk_in_process(folder, window)
        cli = run_lbmsk_cli(folder, window, work)
        report.update(lbmsk_in_process=inproc, lbmsk_cli=cli)
        print(f"lbmsk so --solver dynamic (CLI, subprocess): {cli['wall_s']:.2f} s for {inproc['frames']} frames at 1 kHz\n"
              f"  in process: inverse dynamics {inproc['id_s'] * 1e3:.0f} ms + static_optimization {inproc['so_s']:.2f} s "
              f"(solve {inproc['solve_s']:.2f} s, {inproc['status']}) = {inproc['total_s']:.2f} s")
        if args.skip_moco:
            python, why = None, "--skip-moco"
        else:
            python, why = opensim_interpreter(args.opensim_python)
        if python is None:
            print(f"MocoInverse not run: {why}")
            skipped("MocoInverse", why)
            report["moco"] = {"error": why}
        else:
            print(f"MocoInverse with {python} ({why}), mesh interval {MESH_INTERVAL_S} s; this takes minutes ...", flush=True)
            moco = run_moco(python, folder, window, work, args.moco_timeout)
            report["moco"] = {k: v for k, v in moco.items() if k not in ("time", "activations")}
            if "error" in moco:
                print(f"MocoInverse failed: {moco['error']}")
            else:
                print(f"MocoInverse (OpenSim {moco['opensim_version']}): inverse.solve() {moco['solve_s']:.1f} s (of it "
                      f"Moco's solver duration {moco['solver_duration_s']:.1f} s; model processing, initSystem and "
                      f"CasADi set-up the rest), worker process {moco['process_wall_s']:.1f} s; {moco['status']}, "
                      f"{moco['iterations']} IPOPT iterations, {moco['n_states']} states, {moco['n_controls']} controls, "
                      f"{moco['n_times']} time points, objective {moco['objective']:.3f}")
                ratio_cli = moco["solve_s"] / cli["wall_s"]
                ratio_in = moco["solve_s"] / inproc["total_s"]
                report["ratio_moco_solve_over_lbmsk_cli"] = ratio_cli
                report["ratio_moco_solve_over_lbmsk_in_process"] = ratio_in
                print(f"ratio MocoInverse inverse.solve() / lbmsk so --solver dynamic: {ratio_cli:.0f}x (CLI, whole command), "
                      f"{ratio_in:.0f}x (in process, ID + SO)")
                print("NOTE: the models differ -- OpenSim: 92 Hill (DeGroote-Fregly) muscles + 23 reserves on a "
                      f"{MESH_INTERVAL_S} s mesh; lbmsk: 28 MTGs on 14 joint DoFs at every 1 kHz frame.")
                if moco.get("activations"):
                    rows = moco_correlations(moco, so, folder)
                    report["moco_vs_lbmsk_dynamic"] = rows
                    print(f"\nfor information, Pearson r of Moco's force-weighted group activation vs lbmsk dynamic "
                          f"(on Moco's {moco['n_times']} times):")
                    for row in rows:
                        print(f"  {row['group']:34s} {row['side']} {row['mtg']:22s} r {row['r']:+.2f}  mean Moco "
                              f"{row['moco_mean']:.3f} lbmsk {row['lbmsk_mean']:.3f}")
    report["load_average_end"] = load_average()
    report["wall_s"] = time.perf_counter() - started
    print(f"\nload average at the end {report['load_average_end']}; script wall time {report['wall_s']:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1, default=float), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
