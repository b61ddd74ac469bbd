"""``lbmsk track`` on the real Gait2354 walk (1.2 s, 0.4-1.6 s) at 50 and 100 mesh intervals, beside
OpenSim Moco's ``MocoTrack`` on the same trial with the same number of mesh intervals, timed in the
same run.

lbmsk: :func:`lbmsk.control.track.tracking_problem` (inverse dynamics, dynamic SO for the initial
guess) and :func:`lbmsk.control.track.solve_tracking` (CasADi + IPOPT/MUMPS, trapezoidal, MTG-driven,
six pelvis residuals), the subject of ``_gait_data`` with the upper body. Reported: wall time
(problem set-up, NLP build, IPOPT), iterations, tracking RMS per coordinate, residual RMS, and the
correlation of track's activations with ``so --solver dynamic``'s on the same window.

Moco (torque-driven, so that both track the same skeleton): an OpenSim model of lbmsk's own
skeleton built through the opensim Python API from lbmsk's description (the same bodies, masses,
inertias, joint centres and axes: pelvis a CustomJoint Tx Ty Tz + Z X Y, hips and ankles
CustomJoints Z X Y, knees Z), a CoordinateActuator on each of the 14 joint coordinates (optimal
force 250 N·m) and on the 6 pelvis coordinates (residuals, optimal force 100), the trial's
ExternalLoads on the feet, MocoTrack of lbmsk's reference coordinates (the same filtered
kinematics lbmsk tracks) with trapezoidal transcription and the same number of mesh intervals.
OpenSim runs in its own interpreter: ``--opensim-python`` or ``$LBMSK_OPENSIM_PYTHON`` (never
assumed); without one the Moco side is skipped with the reason.

    python benchmarks/bench_track.py [--nodes 50 100] [--opensim-python VENV/bin/python] [--json out.json]

Measured 2026-12-16 20:19-20:26 UTC, no other job (load average 0.4-1.7 on 2 cores), lbmsk with
``--compile`` (the per-node derivatives in C, cached; the first run of a subject compiles them:
36 s of its 41 s at 50 intervals), same run as Moco (torque-driven, limited-memory Hessian,
tolerances 1e-4):

    intervals  lbmsk: status, iterations, IPOPT s, total s   Moco: iterations, solve s   ratio IPOPT (total)
    50         Solve_Succeeded, 31, 4.2, 6.0                 96, 94.3                    22.6x (15.8x)
    100        Solved_To_Acceptable_Level, 39, 9.0, 11.0     68, 190.3                   21.2x (17.5x)

Without ``--compile`` (``--no-compile``, 2 min later, load 0.4-1.1): 50 intervals 7.6 s of IPOPT,
9.2 s total (10.4x Moco's total above); 100 intervals 14.2 and 15.2 s (12.6x). lbmsk's tracking RMS
<= 1.71 deg (ankle_angle_r), residual force RMS <= 5.6 N (0.79 % body weight), pelvis_tilt moment
RMS 23.4 N*m; activations against so --solver dynamic: median Pearson r 0.88 over the 28 MTGs.
At 100 intervals IPOPT stops at its acceptable level (lbmsk.control.track.ACCEPTABLE): the optimum
puts an ankle at rest on Eq. 8's kink at zero velocity, where the dual infeasibility cycles at 2e-4.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _quick import add_quick, apply_quick, exit_code, skipped

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from _gait_data import GAIT2354, ID_KINEMATICS, ID_LOADS, ID_LOWPASS_HZ, ID_MODEL, add_data_argument, data_folder, quiet_warnings, subject

OPENSIM_ENV = "LBMSK_OPENSIM_PYTHON"
WINDOW = (0.4, 1.6)

WORKER = r"""
import json, sys, time
import numpy as np
spec = json.load(open(sys.argv[1]))
import opensim as osim
osim.Logger.setLevelString("warn")
start = time.perf_counter()
model = osim.Model()
model.setName("lbmsk_skeleton")
model.setGravity(osim.Vec3(*spec["gravity"]))
bodies = {"ground": model.getGround()}
for b in spec["bodies"]:
    I = b["inertia"]
    body = osim.Body(b["name"], b["mass"], osim.Vec3(*b["com"]), osim.Inertia(I[0][0], I[1][1], I[2][2], I[0][1], I[0][2], I[1][2]))
    model.addBody(body)
    bodies[b["name"]] = body
for j in spec["joints"]:
    st = osim.SpatialTransform()
    rot = [c for c in j["coords"] if not c["translational"]]
    tra = [c for c in j["coords"] if c["translational"]]
    names = []
    for k in range(3):
        axis = st.updTransformAxis(k)
        if k < len(rot):
            axis.setCoordinateNames(osim.ArrayStr(rot[k]["name"], 1)); axis.setAxis(osim.Vec3(*rot[k]["axis"]))
            axis.set_function(osim.LinearFunction(1.0, 0.0))
        else:
            used = [int(np.argmax(np.abs(c["axis"]))) for c in rot]
            unused = [i for i in range(3) if i not in used]
            axis.setAxis(osim.Vec3(*[[1, 0, 0], [0, 1, 0], [0, 0, 1]][unused[k - len(rot)] if len(rot) < 3 else 0]))
            axis.set_function(osim.Constant(0.0))
    for k in range(3):
        axis = st.updTransformAxis(3 + k)
        if k < len(tra):
            axis.setCoordinateNames(osim.ArrayStr(tra[k]["name"], 1)); axis.setAxis(osim.Vec3(*tra[k]["axis"]))
            axis.set_function(osim.LinearFunction(1.0, 0.0))
        else:
            axis.setAxis(osim.Vec3(*[[1, 0, 0], [0, 1, 0], [0, 0, 1]][k]))
            axis.set_function(osim.Constant(0.0))
    joint = osim.CustomJoint(j["name"], bodies[j["parent"]], osim.Vec3(*j["origin"]), osim.Vec3(0, 0, 0),
                             bodies[j["child"]], osim.Vec3(0, 0, 0), osim.Vec3(0, 0, 0), st)
    model.addJoint(joint)
    for c in j["coords"]:
        coord = joint.upd_coordinates(j["coords"].index(c))
        coord.setRangeMin(c["lower"]); coord.setRangeMax(c["upper"])
for c in spec["actuated"]:
    act = osim.CoordinateActuator(c["name"])
    act.setName("tau_" + c["name"]); act.setOptimalForce(c["optimal_force"])
    act.setMinControl(-np.inf); act.setMaxControl(np.inf)
    model.addForce(act)
model.finalizeConnections()
model.printToXML(spec["osim"])
processor = osim.ModelProcessor(spec["osim"])
processor.append(osim.ModOpAddExternalLoads(spec["loads"]))
track = osim.MocoTrack()
track.setName("lbmsk_track_benchmark")
track.setModel(processor)
table = osim.TableProcessor(spec["reference"])
table.append(osim.TabOpUseAbsoluteStateNames())
track.setStatesReference(table)
track.set_states_global_tracking_weight(10.0)
track.set_allow_unused_references(True)
track.set_track_reference_position_derivatives(True)
track.set_apply_tracked_states_to_guess(True)
track.set_initial_time(spec["t0"])
track.set_final_time(spec["t1"])
track.set_mesh_interval((spec["t1"] - spec["t0"]) / spec["intervals"])
study = track.initialize()
solver = osim.MocoCasADiSolver.safeDownCast(study.updSolver())
solver.set_num_mesh_intervals(spec["intervals"])
solver.set_transcription_scheme("trapezoidal")
solver.set_optim_convergence_tolerance(1e-4)
solver.set_optim_constraint_tolerance(1e-4)
setup = time.perf_counter() - start
start = time.perf_counter()
solution = study.solve()
solve = time.perf_counter() - start
solution.unseal()
json.dump({"setup_s": setup, "solve_s": solve, "iterations": int(solution.getNumIterations()),
           "status": solution.getStatus(), "success": bool(solution.success())}, open(spec["out"], "w"))
"""


def skeleton_spec(model) -> dict:
    """lbmsk's skeleton as the worker builds it: bodies with mass properties, one CustomJoint per
    anatomical joint (its DoF chain through the massless links collapsed), coordinates with axes."""
    links = {link.name: link for link in model.skeleton.links}
    joints, current = [], None
    for joint in model.skeleton.joints:
        c = joint.coordinate
        key = (c.joint, c.side)
        if current is None or current["key"] != key:
            current = {"key": key, "name": f"{c.joint}{'' if c.side is None else '_' + c.side}", "parent": joint.parent,
                       "origin": joint.origin.tolist(), "coords": []}
            joints.append(current)
        current["coords"].append({"name": c.name, "axis": list(c.axis), "translational": c.translational,
                                  "lower": joint.lower, "upper": joint.upper})
        current["child"] = joint.child
    body_names = [j["child"] for j in joints]
    bodies = [{"name": n, "mass": links[n].mass, "com": links[n].com.tolist(), "inertia": links[n].inertia.tolist()}
              for n in body_names]
    for j in joints:
        if j["parent"] not in ("ground", *body_names):  # the parent is the last massless link of the previous joint
            j["parent"] = next(k["child"] for k in joints if any(j["parent"] == f"{cc['name']}_link" for cc in k["coords"]))
        del j["key"]
    return {"bodies": bodies, "joints": joints, "gravity": model.skeleton.gravity.tolist()}


def run_lbmsk(folder: Path, nodes: int, compile: bool = True) -> tuple[dict, object]:
    from lbmsk.control.track import solve_tracking, tracking_problem
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model

    model = build_model(subject(upper_body=True))
    start = time.perf_counter()
    motion = read_motion(folder / ID_KINEMATICS, model, profile="opensim", source_model=folder / ID_MODEL)
    problem = tracking_problem(model, motion, read_external_loads(folder / ID_LOADS), nodes=nodes, time_range=WINDOW,
                               lowpass=ID_LOWPASS_HZ)
    setup = time.perf_counter() - start
    problem.compile = compile
    result = solve_tracking(problem)
    summary = result.summary()
    out = {"nodes": nodes, "status": result.status, "iterations": result.iterations, "setup_s": setup,
           "build_s": result.timing["build_s"], "solve_s": result.timing["solve_s"],
           "total_s": setup + result.wall_time_s, "tracking_rms": {k: v for k, v in summary["tracking_rms"].items() if k != "unit"},
           "residual_rms": {k: [v["rms"], v.get("rms_percent_body_weight", v.get("rms_percent_body_weight_height"))]
                            for k, v in summary["residuals"].items() if k != "reference"}}
    return out, result


def so_correlation(folder: Path, result) -> dict:
    """Pearson r of track's activations with so --solver dynamic's (same window and subject) per
    MTG, at the nodes, over the MTGs that either activates above 0.02."""
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.model.coordinates import JOINT_NAMES
    from lbmsk.muscle.parameters import mtg_parameters
    from lbmsk.optimisation.static import static_optimization

    model = result.problem.model
    motion = read_motion(folder / ID_KINEMATICS, model, profile="opensim", source_model=folder / ID_MODEL)
    ident = inverse_dynamics(model, motion, read_external_loads(folder / ID_LOADS), ID_LOWPASS_HZ, time_range=WINDOW)
    so = static_optimization(mtg_parameters(model.subject), ident.time, ident.q, ident.qd, ident.generalized_forces, solver="dynamic")
    out = {}
    for d, sign in enumerate(("pos", "neg")):
        for j, name in enumerate(JOINT_NAMES):
            a_so = np.interp(result.time, ident.time, so.activations[d, :, j])
            a_tr = result.activations[d, :, j]
            if max(a_so.max(), a_tr.max()) > 0.02 and a_so.std() > 0 and a_tr.std() > 0:
                out[f"{name}_{sign}"] = float(np.corrcoef(a_so, a_tr)[0, 1])
    return out


def run_moco(python: str, folder: Path, result, intervals: int, work: Path, timeout: float) -> dict:
    from lbmsk.io.storage_writer import write_storage
    from lbmsk.model.coordinates import COORDINATE_NAMES

    model = result.problem.model
    spec = skeleton_spec(model)
    spec["actuated"] = [{"name": n, "optimal_force": 100.0 if i < 6 else 250.0} for i, n in enumerate(COORDINATE_NAMES)]
    # The reference: lbmsk's (filtered) kinematics at 1 ms, radians, lbmsk's coordinate names, held
    # 20 ms beyond both ends (Moco refuses a reference that ends a rounding error before its final time).
    problem = result.problem
    ref = work / "reference.sto"
    t = np.round(np.arange(problem.time[0] - 0.02, problem.time[-1] + 0.0205, 0.001), 6)
    q = np.column_stack([np.interp(t, problem.time, problem.q_ref[:, j]) for j in range(20)])
    write_storage(ref, t, list(COORDINATE_NAMES), q, in_degrees=False)
    xml = (folder / ID_LOADS).read_text().replace("calcn_r", "foot_r").replace("calcn_l", "foot_l")
    data = folder / "subject01_walk1_grf.mot"
    (work / "loads.xml").write_text(xml.replace("subject01_walk1_grf.mot", str(data)))
    spec.update({"osim": str(work / "lbmsk_skeleton.osim"), "loads": str(work / "loads.xml"), "reference": str(ref),
                 "t0": round(float(problem.time[0]), 6), "t1": round(float(problem.time[-1]), 6), "intervals": intervals,
                 "out": str(work / "moco.json")})
    (work / "spec.json").write_text(json.dumps(spec))
    start = time.perf_counter()
    try:
        with open(work / "moco.log", "w") as log:
            done = subprocess.run([python, "-c", WORKER, str(work / "spec.json")], cwd=work, stdout=log, stderr=subprocess.STDOUT,
                                  timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"MocoTrack did not finish within {timeout:g} s"}
    if done.returncode != 0 or not (work / "moco.json").exists():
        tail = (work / "moco.log").read_text(errors="replace").splitlines()[-10:]
        return {"error": f"OpenSim worker failed (exit {done.returncode}): " + " | ".join(tail)}
    out = json.loads((work / "moco.json").read_text())
    out["process_wall_s"] = time.perf_counter() - start
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--nodes", type=int, nargs="+", default=[50, 100], help="mesh intervals (default 50 100)")
    parser.add_argument("--opensim-python", help=f"interpreter with opensim 4.6 (default ${OPENSIM_ENV}; none: skip Moco)")
    parser.add_argument("--moco-timeout", type=float, default=3600.0, help="s per MocoTrack solve")
    parser.add_argument("--json", type=Path, help="write the numbers here")
    parser.add_argument("--no-compile", action="store_true", help="lbmsk without compiling its per-node derivatives to C")
    add_quick(parser, nodes=[6], no_compile=True, moco_timeout=600.0)
    args = apply_quick(parser.parse_args(argv))
    quiet_warnings()
    folder = data_folder(args, GAIT2354)
    python = args.opensim_python or os.environ.get(OPENSIM_ENV)
    if not python:
        skipped("MocoTrack", f"no OpenSim interpreter (--opensim-python or ${OPENSIM_ENV})")
    report = {"machine": f"{platform.node()} {os.cpu_count()} cores", "load_before": os.getloadavg(), "runs": []}
    print(f"lbmsk track on {GAIT2354}, {WINDOW[0]}-{WINDOW[1]} s; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if not args.no_compile:  # what a user's first run of a subject pays: generating and compiling the C
        with tempfile.TemporaryDirectory(prefix="bench_track_cache_") as cache:
            os.environ["LBMSK_CACHE_DIR"] = cache
            first, _ = run_lbmsk(folder, args.nodes[0])
            report["first_run_with_compile"] = first
            print(f"  lbmsk {args.nodes[0]} intervals, first run (compiles the per-node derivatives to C): NLP build "
                  f"{first['build_s']:.1f} s, IPOPT {first['solve_s']:.1f} s, total {first['total_s']:.1f} s; the runs below reuse "
                  "the compiled library, as every later run of the subject does")
            for n in args.nodes:
                lb, result = run_lbmsk(folder, n)
                entry = run_entry(folder, n, lb, result, python, args)
                report["runs"].append(entry)
                if args.json:  # after every run: a long Moco solve that is stopped leaves the earlier numbers
                    args.json.write_text(json.dumps(report, indent=2))
    else:
        for n in args.nodes:
            lb, result = run_lbmsk(folder, n, compile=False)
            report["runs"].append(run_entry(folder, n, lb, result, python, args))
            if args.json:
                args.json.write_text(json.dumps(report, indent=2))
    report["load_after"] = os.getloadavg()
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0


def run_entry(folder: Path, n: int, lb: dict, result, python: str | None, args: argparse.Namespace) -> dict:
    """Print lbmsk's run at ``n`` intervals, run Moco on the same problem and return both."""
    lb["so_dynamic_activation_r"] = so_correlation(folder, result)
    r = np.array(list(lb["so_dynamic_activation_r"].values()))
    print(f"  lbmsk {n} intervals: {lb['status']}, {lb['iterations']} iterations; set-up (ID + dynamic SO) {lb['setup_s']:.1f} s, "
          f"NLP build {lb['build_s']:.1f} s, IPOPT {lb['solve_s']:.1f} s, total {lb['total_s']:.1f} s")
    print("    tracking RMS (deg; m): " + ", ".join(f"{k} {v:.2f}" for k, v in lb["tracking_rms"].items()))
    print("    residual RMS (N, N*m; % BW): " + ", ".join(f"{k} {v[0]:.1f} ({v[1]:.2f} %)" for k, v in lb["residual_rms"].items()))
    print(f"    activations vs so --solver dynamic: Pearson r median {np.median(r):.2f} over {r.size} MTGs "
          f"(min {r.min():.2f}, max {r.max():.2f})")
    entry = {"lbmsk": lb}
    if python:
        with tempfile.TemporaryDirectory(prefix="bench_track_") as work:
            moco = run_moco(python, folder, result, n, Path(work), args.moco_timeout)
        entry["moco"] = moco
        if "error" in moco:
            print(f"  Moco {n} intervals: {moco['error']}")
        else:
            ratio = moco["solve_s"] / lb["solve_s"]
            entry["ratio_solve"] = ratio
            entry["ratio_total"] = (moco["setup_s"] + moco["solve_s"]) / lb["total_s"]
            print(f"  Moco {n} intervals: {moco['status']}, {moco['iterations']} iterations; set-up {moco['setup_s']:.1f} s, "
                  f"solve {moco['solve_s']:.1f} s -> lbmsk IPOPT is {ratio:.1f}x faster (total {entry['ratio_total']:.1f}x)")
    else:
        print(f"  Moco skipped: no OpenSim interpreter (--opensim-python or ${OPENSIM_ENV})")
    return entry


if __name__ == "__main__":
    sys.exit(exit_code(main()))
