"""lbmsk static optimisation against OpenSim's on the real Gait2392 walking trial, and pelvis residuals
with and without the optional upper body against OpenSim's.

Part 1 (``opensim_gait2392_so``, OpenSim's Estimating_Joint_Reaction_Loads tutorial): lbmsk inverse
dynamics of ``subject01_walk1_Kinematics.sto`` with ``foot_floor_loads.xml`` (``profile="opensim"``,
``source_model`` = the tutorial's ``subject01_simbody_adjusted_StaticOp.osim``, no low-pass, as the
tutorial's ``setup_static_optimization.xml`` has ``lowpass_cutoff_frequency_for_coordinates`` = -1),
then ``static_optimization`` with the solvers ``exact`` (frame by frame, closed form) and ``dynamic``
(frames coupled through Eq. 9). The activations of the MTGs are compared with OpenSim's SO activations
(``opensim_so_activation.sto``, 92 Thelen muscles, activation exponent 2) of the muscle groups that
drive the same joint and direction; a group's activation is the mean of its muscles weighted by their
``max_isometric_force`` in the .osim (the plain mean is given too). lbmsk's 1 kHz activations are
interpolated linearly onto OpenSim's 151 times in the common window; Pearson r per group, side and
solver. Also: max reserve per DoF, excitation range and share of frames with an excitation outside
[0, 1] (by more than lbmsk's EXCITATION_TOLERANCE), solve times.

Part 2, pelvis residuals (RMS and max per component; forces in N along ground X, Y, Z, moments in N*m,
the generalized forces of pelvis tilt (Z), list (X), rotation (Y)) without and with
``Subject(..., upper_body=True)``:

* on the Gait2392 trial, against the residual actuators of OpenSim's SO (``FX`` ... ``MZ`` in
  ``opensim_so_force.sto``: point/torque actuators on the pelvis whose directions are -X, -Y, -Z, so
  their values are minus the residuals; the model was adjusted by RRA, hence their small size);
* on the Gait2354 walk (``opensim_gait2354_walk1``: ``subject01_walk1_ik.mot`` + ``subject01_walk1_grf.xml``,
  ``source_model`` ``subject01_simbody.osim``, 6 Hz, 0.4-1.6 s as its ID setup), against OpenSim's own
  inverse dynamics (``opensim_id_output.sto``, pelvis columns), with Pearson r per component.

The pelvis moments are taken about different points (lbmsk: the lumbar joint centre; OpenSim's ID: its
pelvis origin; OpenSim's SO torque actuators: pure torques, global axes, with the forces applied at
(-0.072, 0, 0) m in the pelvis), so moments compare in size, not to the newton-metre.

Part 1 runs the dynamic solver three times: with the paper's Eq. 9 time constants (t_act = 40 + 0.25 age
ms, t_deact = 4 t_act) and with the literature's (``--activation-time-constants thelen2003``, 15 / 50 ms,
and ``opensim``, 10 / 40 ms), and reports the calf and tibialis MTGs' mean activation in swing and stance.

    python benchmarks/compare_opensim_so.py [--data-dir DIR] [--lowpass HZ] [--quick] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import numpy as np
from _gait_data import (
    GAIT2354,
    GAIT2392,
    ID_KINEMATICS,
    ID_LOADS,
    ID_LOWPASS_HZ,
    ID_MODEL,
    ID_RESULT,
    ID_TIME_RANGE,
    SO_ACTIVATIONS,
    SO_FORCES,
    SO_KINEMATICS,
    SO_LOADS,
    SO_MODEL,
    SUBJECT,
    add_data_argument,
    data_folder,
    quiet_warnings,
    subject,
)
from _quick import add_quick, apply_quick, exit_code  # noqa: E402

import lbmsk
from lbmsk._version import __version__ as LBMSK_VERSION
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.coordinates import JOINT_NAMES, PELVIS_NAMES
from lbmsk.muscle.activation import time_constant_overrides
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import EXCITATION_TOLERANCE

POS, NEG = 0, 1  # index of the "+" and "-" MTG in lbmsk's (2, n, 14) arrays
# (group, OpenSim muscles without the _r/_l suffix, lbmsk coordinate without the side, MTG direction).
# Signs: ankle_angle + is dorsiflexion, knee_angle + extension, hip_flexion + flexion, hip_adduction + adduction.
GROUPS = (
    ("plantarflexors (sol, gas med/lat)", ("soleus", "med_gas", "lat_gas"), "ankle_angle", NEG),
    ("tibialis anterior", ("tib_ant",), "ankle_angle", POS),
    ("vasti + rectus femoris", ("vas_med", "vas_int", "vas_lat", "rect_fem"), "knee_angle", POS),
    ("hamstrings -> knee flexion", ("semimem", "semiten", "bifemlh", "bifemsh"), "knee_angle", NEG),
    ("hamstrings -> hip extension", ("semimem", "semiten", "bifemlh"), "hip_flexion", NEG),  # bifemsh spans the knee only
    ("gluteus maximus (1-3)", ("glut_max1", "glut_max2", "glut_max3"), "hip_flexion", NEG),
    ("iliopsoas (iliacus, psoas)", ("iliacus", "psoas"), "hip_flexion", POS),
    ("gluteus medius (1-3)", ("glut_med1", "glut_med2", "glut_med3"), "hip_adduction", NEG),
)
# (label, solver, Eq. 9 time constants): the frame-by-frame solution, and the dynamic solver with the
# paper's time constants (t_act = 40 + 0.25 age ms, t_deact = 4 t_act: 46.25 / 185 ms at 25 y) and with the
# literature's (lbmsk.muscle.activation.LITERATURE_TIME_CONSTANTS_S: 15 / 50 ms, OpenSim's Thelen2003Muscle
# defaults; 10 / 40 ms, FirstOrderMuscleActivationDynamics' and this model's 92 muscles').
RUNS = (("exact", "exact", "paper"), ("dynamic", "dynamic", "paper"), ("dynamic 15/50", "dynamic", "thelen2003"),
        ("dynamic 10/40", "dynamic", "opensim"))
SOLVERS = tuple(label for label, _, _ in RUNS)
# OpenSim SO residual actuators -> lbmsk pelvis coordinate; each acts along minus its axis.
SO_RESIDUALS = {"FX": "pelvis_tx", "FY": "pelvis_ty", "FZ": "pelvis_tz", "MZ": "pelvis_tilt", "MX": "pelvis_list", "MY": "pelvis_rotation"}


def max_isometric_forces(osim: Path) -> dict[str, float]:
    """Muscle name -> max_isometric_force (N) of every muscle in the model's ForceSet (not <defaults>)."""
    forces = {}
    for element in ET.parse(osim).getroot().find("Model").find("ForceSet").iter():
        if element.tag.endswith("Muscle") and element.get("name") and element.find("max_isometric_force") is not None:
            forces[element.get("name")] = float(element.find("max_isometric_force").text)
    return forces


def pearson(x: np.ndarray, y: np.ndarray) -> float:
    if np.std(x) == 0.0 or np.std(y) == 0.0:
        return math.nan
    return float(np.corrcoef(x, y)[0, 1])


def group_activation(storage, muscles: tuple[str, ...], side: str, fmax: dict[str, float], weighted: bool) -> np.ndarray:
    names = [f"{m}_{side}" for m in muscles]
    columns = np.stack([storage.column(n) for n in names], axis=1)
    weights = np.array([fmax[n] for n in names]) if weighted else np.ones(len(names))
    return columns @ weights / weights.sum()


def best_time(call, repeats: int):
    best, out = math.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = call()
        best = min(best, time.perf_counter() - start)
    return best, out


def residual_stats(residuals: np.ndarray) -> dict[str, dict[str, float]]:
    """RMS and max |.| per pelvis coordinate ((n, 6) in PELVIS_NAMES order) and of |F|, |M|."""
    out = {name: {"rms": float(np.sqrt(np.mean(residuals[:, i] ** 2))), "max": float(np.abs(residuals[:, i]).max())}
           for i, name in enumerate(PELVIS_NAMES)}
    for label, block in (("|F|", residuals[:, :3]), ("|M|", residuals[:, 3:])):
        norm = np.linalg.norm(block, axis=1)
        out[label] = {"rms": float(np.sqrt(np.mean(norm ** 2))), "max": float(norm.max())}
    return out


def print_residual_table(title: str, columns: dict[str, dict], correlations: dict[str, dict] | None = None) -> None:
    print(f"\n{title}")
    head = "".join(f" | {name:>22s}" for name in columns)
    print(f"{'component':22s}{head}" + ("".join(f" | r({n})" for n in correlations) if correlations else ""))
    for comp in (*PELVIS_NAMES, "|F|", "|M|"):
        unit = "N" if comp.endswith(("tx", "ty", "tz")) or comp == "|F|" else "N*m"
        row = f"{comp + ' [' + unit + ']':22s}"
        for stats in columns.values():
            s = stats.get(comp)
            row += " | " + (f"RMS {s['rms']:7.1f} max {s['max']:7.1f}" if s else f"{'-':>22s}")
        if correlations:
            row += "".join(f" | {c[comp]:+.2f}" if comp in c else " | -" for c in correlations.values())
        print(row)


def run_so_comparison(folder: Path, lowpass: float | None, repeats: int) -> dict:
    sub = subject()
    model = lbmsk.build_model(sub)
    id_s, result = best_time(lambda: lbmsk.inverse_dynamics(
        model, read_motion(folder / SO_KINEMATICS, model, profile="opensim", source_model=folder / SO_MODEL),
        read_external_loads(folder / SO_LOADS), lowpass), repeats)
    runs, times, constants = {}, {}, {}
    for label, solver, choice in RUNS:
        params = mtg_parameters(sub, time_constant_overrides(choice) or None)  # the CLI's --activation-time-constants path
        constants[label] = [params.t_act, params.t_deact]
        n = repeats if solver == "exact" else 1  # dynamic: about 2 s a call
        times[label], runs[label] = best_time(lambda params=params, solver=solver: lbmsk.static_optimization(
            params, result.time, result.q, result.qd, result.generalized_forces, solver=solver), n)

    osim_act = read_storage(folder / SO_ACTIVATIONS)
    fmax = max_isometric_forces(folder / SO_MODEL)
    t0, t1 = max(result.time[0], osim_act.time[0]), min(result.time[-1], osim_act.time[-1])
    keep = (osim_act.time >= t0 - 1e-9) & (osim_act.time <= t1 + 1e-9)
    times_common = osim_act.time[keep]
    rows = []
    for group, muscles, coordinate, direction in GROUPS:
        for side in ("r", "l"):
            joint = JOINT_NAMES.index(f"{coordinate}_{side}")
            ref = {w: group_activation(osim_act, muscles, side, fmax, w)[keep] for w in (True, False)}
            row = {"group": group, "side": side, "mtg": f"{coordinate}_{side}_{'pos' if direction == POS else 'neg'}",
                   "opensim_mean": float(ref[True].mean()), "opensim_max": float(ref[True].max())}
            for solver, so in runs.items():
                a = np.interp(times_common, so.time, so.activations[direction, :, joint])
                row[f"r_{solver}"] = pearson(a, ref[True])
                row[f"r_{solver}_plain_mean"] = pearson(a, ref[False])
                row[f"lbmsk_mean_{solver}"] = float(a.mean())
            rows.append(row)

    # Where the paper's slow deactivation shows: mean activation of the calf and tibialis anterior
    # MTGs in the left and right swing phases (vertical GRF of that foot below 20 N), and in stance.
    swing = swing_masks(folder, result.time)
    phases = {}
    for label, so in runs.items():
        out = {}
        for side in ("r", "l"):
            ankle = JOINT_NAMES.index(f"ankle_angle_{side}")
            for name, direction in (("calf (ankle_angle_neg)", NEG), ("tibialis (ankle_angle_pos)", POS)):
                a = so.activations[direction, :, ankle]
                out[f"{name} {side}"] = {"swing": float(a[swing[side]].mean()), "stance": float(a[~swing[side]].mean())}
        phases[label] = out

    solvers = {}
    for solver, so in runs.items():
        summary = so.summary()
        outside = (so.excitations < -EXCITATION_TOLERANCE) | (so.excitations > 1.0 + EXCITATION_TOLERANCE)
        solvers[solver] = {
            "call_s": times[solver], "solve_s": so.timing["solve_s"], "status": so.solution.status,
            "max_reserve_Nm": summary["max_reserve_Nm"],
            "excitation_min": float(so.excitations.min()), "excitation_max": float(so.excitations.max()),
            "percent_frames_excitation_outside": summary["percent_frames_excitation_outside_0_1"]["any"],
            "percent_values_excitation_outside": 100.0 * float(outside.mean()),
        }
    return {"frames": int(result.time.size), "time_range_s": [float(result.time[0]), float(result.time[-1])],
            "lowpass_hz": lowpass, "id_s": id_s, "common_frames": int(times_common.size),
            "common_window_s": [float(times_common[0]), float(times_common[-1])],
            "groups": rows, "solvers": solvers, "muscles_with_fmax": len(fmax), "time_constants_s": constants,
            "phase_mean_activation": phases}


def swing_masks(folder: Path, time: np.ndarray) -> dict[str, np.ndarray]:
    """Per side, the frames at ``time`` where that foot's vertical ground reaction is below 20 N
    (lbmsk.conventions.GAIT_EVENT_THRESHOLD_N), from the trial's GRF file."""
    from lbmsk.conventions import GAIT_EVENT_THRESHOLD_N

    grf = read_storage(folder / "subject01_walk1_grf.mot")
    columns = {"r": "right_foot_force_vy", "l": "left_foot_force_vy"}
    return {side: np.interp(time, grf.time, grf.column(name)) < GAIT_EVENT_THRESHOLD_N for side, name in columns.items()}


def so_residual_reference(folder: Path) -> dict:
    forces = read_storage(folder / SO_FORCES)
    residuals = np.zeros((forces.n_rows, 6))
    for actuator, coordinate in SO_RESIDUALS.items():
        residuals[:, PELVIS_NAMES.index(coordinate)] = -forces.column(actuator)  # actuator acts along -axis
    return residual_stats(residuals)


def run_residuals_2392(folder: Path, lowpass: float | None) -> dict:
    out = {}
    for upper in (False, True):
        model = lbmsk.build_model(subject(upper))
        motion = read_motion(folder / SO_KINEMATICS, model, profile="opensim", source_model=folder / SO_MODEL)
        result = lbmsk.inverse_dynamics(model, motion, read_external_loads(folder / SO_LOADS), lowpass)
        out["lbmsk, upper body" if upper else "lbmsk, no upper body"] = residual_stats(result.generalized_forces[:, :6])
    out["OpenSim SO residual actuators"] = so_residual_reference(folder)
    return out


def run_residuals_2354(folder: Path) -> tuple[dict, dict]:
    ref = read_storage(folder / ID_RESULT)
    names = {c: f"{c}_force" if c.endswith(("tx", "ty", "tz")) else f"{c}_moment" for c in PELVIS_NAMES}
    reference = np.stack([ref.column(names[c]) for c in PELVIS_NAMES], axis=1)
    keep = (ref.time >= ID_TIME_RANGE[0] - 1e-6) & (ref.time <= ID_TIME_RANGE[1] + 1e-6)
    stats, correlations = {}, {}
    for upper in (False, True):
        model = lbmsk.build_model(subject(upper))
        motion = read_motion(folder / ID_KINEMATICS, model, profile="opensim", source_model=folder / ID_MODEL)
        result = lbmsk.inverse_dynamics(model, motion, read_external_loads(folder / ID_LOADS), ID_LOWPASS_HZ,
                                        time_range=ID_TIME_RANGE)
        label = "lbmsk, upper body" if upper else "lbmsk, no upper body"
        residuals = result.generalized_forces[:, :6]
        stats[label] = residual_stats(residuals)
        on_ref = np.stack([np.interp(ref.time[keep], result.time, residuals[:, i]) for i in range(6)], axis=1)
        correlations["upper" if upper else "no upper"] = {c: pearson(on_ref[:, i], reference[keep, i]) for i, c in enumerate(PELVIS_NAMES)}
    stats["OpenSim ID (Gait2354)"] = residual_stats(reference[keep])
    return stats, correlations


def model_masses() -> dict[str, float]:
    out = {}
    for upper in (False, True):
        model = lbmsk.build_model(subject(upper))
        out["upper body" if upper else "no upper body"] = float(model.total_mass)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_data_argument(parser)
    parser.add_argument("--lowpass", type=float, default=None,
                        help="Hz for the Gait2392 trial's ID (default: none, as OpenSim's SO setup)")
    parser.add_argument("--repeats", type=int, default=3, help="best of N for ID and the exact solver (dynamic: once)")
    parser.add_argument("--json", type=Path, help="write the numbers here")
    add_quick(parser, repeats=1)
    args = apply_quick(parser.parse_args(argv))
    quiet_warnings()
    start = time.perf_counter()
    so_folder, id_folder = data_folder(args, GAIT2392), data_folder(args, GAIT2354)
    print(f"lbmsk {LBMSK_VERSION}, Python {platform.python_version()}, NumPy {np.__version__}; subject {SUBJECT} "
          "(height outside the paper's male reference range 1.78-1.85 m: the strength regression extrapolates)")

    so = run_so_comparison(so_folder, args.lowpass, args.repeats)
    print(f"\nGait2392 trial: {so['frames']} frames, {so['time_range_s'][0]:.3f}-{so['time_range_s'][1]:.3f} s, low-pass "
          f"{so['lowpass_hz'] or 'none'}; compared on OpenSim's {so['common_frames']} SO times "
          f"{so['common_window_s'][0]:.3f}-{so['common_window_s'][1]:.3f} s. Group activation: mean weighted by "
          f"max_isometric_force ({so['muscles_with_fmax']} muscles in the .osim); r(plain) uses the unweighted mean.")
    print("Eq. 9 time constants: " + "; ".join(f"{k} {v[0] * 1e3:.4g} / {v[1] * 1e3:.4g} ms" for k, v in so["time_constants_s"].items()))
    print(f"{'group':34s} {'side':4s} {'MTG':22s}" + "".join(f" {'r ' + s:>16s}" for s in SOLVERS)
          + f" {'mean OS':>8s}" + "".join(f" {'mean ' + s:>19s}" for s in SOLVERS))
    for row in so["groups"]:
        print(f"{row['group']:34s} {row['side']:4s} {row['mtg']:22s}" + "".join(f" {row[f'r_{s}']:+16.2f}" for s in SOLVERS)
              + f" {row['opensim_mean']:8.3f}" + "".join(f" {row[f'lbmsk_mean_{s}']:19.3f}" for s in SOLVERS))
    for solver in SOLVERS:
        r = np.array([row[f"r_{solver}"] for row in so["groups"]])
        plain = np.array([row[f"r_{solver}_plain_mean"] for row in so["groups"]])
        print(f"  {solver}: mean r {np.nanmean(r):+.2f}, median {np.nanmedian(r):+.2f}, range {np.nanmin(r):+.2f} to "
              f"{np.nanmax(r):+.2f} (r(plain) mean {np.nanmean(plain):+.2f})")
    print("\nmean activation, swing / stance (vertical GRF of that foot < 20 N)")
    for name in next(iter(so["phase_mean_activation"].values())):
        print(f"  {name:30s}" + "".join(f" | {s}: {so['phase_mean_activation'][s][name]['swing']:.3f} / "
                                       f"{so['phase_mean_activation'][s][name]['stance']:.3f}" for s in SOLVERS))

    print(f"\n{'max |reserve| [N*m]':22s}" + "".join(f"{s:>15s}" for s in SOLVERS))
    for name in JOINT_NAMES:
        print(f"{name:22s}" + "".join(f"{so['solvers'][s]['max_reserve_Nm'][name]:15.2f}" for s in SOLVERS))
    for s in SOLVERS:
        d = so["solvers"][s]
        print(f"{s:8s} excitation range [{d['excitation_min']:+.3g}, {d['excitation_max']:+.3g}], frames with an "
              f"excitation outside [0, 1] (tol {EXCITATION_TOLERANCE:g}): {d['percent_frames_excitation_outside']:.1f} % "
              f"({d['percent_values_excitation_outside']:.1f} % of all values); static_optimization() {d['call_s'] * 1e3:.1f} ms "
              f"(solve {d['solve_s'] * 1e3:.1f} ms, status {d['status']})")
    print(f"inverse dynamics of the trial: {so['id_s'] * 1e3:.1f} ms (best of {args.repeats})")
    if args.quick:
        wall = time.perf_counter() - start
        print(f"\nscript wall time {wall:.1f} s (--quick: no pelvis residuals)")
        if args.json:
            args.json.write_text(json.dumps({"so": so, "wall_s": wall}, indent=1, default=float), encoding="utf-8")
        return 0

    masses = model_masses()
    res2392 = run_residuals_2392(so_folder, args.lowpass)
    print_residual_table(f"Pelvis residuals, Gait2392 trial (low-pass {args.lowpass or 'none'}; lbmsk model mass "
                         f"{masses['no upper body']:.1f} kg without, {masses['upper body']:.1f} kg with the upper body; "
                         "OpenSim: SO residual actuators of the RRA-adjusted model)",
                         res2392)
    res2354, corr2354 = run_residuals_2354(id_folder)
    print_residual_table(f"Pelvis residuals, Gait2354 walk ({ID_TIME_RANGE[0]}-{ID_TIME_RANGE[1]} s, 6 Hz; OpenSim: its ID, "
                         "model 72.6 kg with a 33 kg torso), r = Pearson r of lbmsk's vs OpenSim's time series", res2354, corr2354)
    wall = time.perf_counter() - start
    print(f"\nscript wall time {wall:.1f} s")
    if args.json:
        args.json.write_text(json.dumps({"so": so, "residuals_gait2392": res2392, "residuals_gait2354": res2354,
                                         "r_residuals_gait2354": corr2354, "model_mass_kg": masses, "wall_s": wall},
                                        indent=1, default=float), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
