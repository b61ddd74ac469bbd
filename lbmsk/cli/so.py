"""``lbmsk so``: static optimisation: inverse dynamics (or stored torques), then MTG activations
and excitations. The set of outputs is replaced whole (files lbmsk wrote only).

``--lock COORDS`` holds joint coordinates by constraint torques instead of MTGs; by default those
the motion does not determine are locked (``--profile opensim``: ankle_adduction_r/_l, which the
mapping sets to 0); ``--lock none`` locks nothing. ``--rate-limits`` is a hidden, deprecated alias of
``--solver dynamic`` (Eq. 9 exactly), which supersedes the tangent-line rate limits."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    activation_time_constants_note,
    add_activation_time_constants_argument,
    add_examples,
    add_motion_arguments,
    add_renamed_option,
    add_subject_arguments,
    check_lock_option,
    check_outputs,
    directory_outputs,
    loads_provenance,
    motion_inputs,
    mtg_parameters_from_args,
    overruled_options,
    read_motion_from_args,
    run_inverse_dynamics_from_args,
    subject_from_args,
    subject_inputs,
)
from lbmsk.conventions import OUTPUT_FORMATS, SO_SOLVERS
from lbmsk.errors import ArgumentError


def register(subparsers) -> None:
    p = subparsers.add_parser("so", help="static optimisation: inverse dynamics, then MTG activations and excitations")
    add_motion_arguments(p)
    add_subject_arguments(p)
    p.add_argument("--torques", type=Path, metavar="ID.sto", help="start from a stored inverse-dynamics result (the motion still gives the angles); "
                   "refused when its header names another motion or subject (SHA-256)")
    p.add_argument("--foreign-torques", action="store_true",
                   help="use --torques although its header names another motion or subject (recorded in the outputs' header)")
    p.add_argument("--solver", choices=list(SO_SOLVERS), default="exact", help="default exact (closed form)")
    # 0.1's tangent-line rate limits: superseded by --solver dynamic (Eq. 9 exactly), which it now runs
    add_renamed_option(p, "--rate-limits", "--solver", "solver", const="dynamic")
    p.add_argument("--lock", metavar="COORDS",
                   help="comma-separated joint coordinates whose torque is a constraint torque, not muscle work "
                        "(written to constraint_torques; their MTGs get no target). Default: the coordinates the motion "
                        "does not determine (--profile opensim: ankle_adduction_r,ankle_adduction_l); 'none': lock nothing")
    p.add_argument("--cocontraction", type=float, default=0.0, metavar="C",
                   help="weight of a+ a- in each frame's cost (> 0 penalises, < 0 rewards; solvers qp, qp-batched and dynamic)")
    p.add_argument("--weights", type=Path, metavar="FILE.toml", help="per-MTG activation weights: [weights] 'knee_angle_r:+' = 2.0, 'KFE' = 1.5, ...")
    p.add_argument("--reserve-weight", type=float, metavar="W", help="with --solver dynamic: cost of a reserve as large as the DoF's peak capacity, "
                   "in fully active MTGs (default 1e3)")
    p.add_argument("--excitation-lowpass", type=float, metavar="HZ", help="low-pass the activations before differentiating for excitations")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides")
    add_activation_time_constants_argument(p)
    p.add_argument("--format", choices=list(OUTPUT_FORMATS), default="sto", help="table format (default sto)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR",
                   help="folder of the seven tables and summary.json (earlier lbmsk outputs there are replaced)")
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk so data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml -o out/squat_so',
                 'lbmsk so data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml --solver dynamic --format csv -o out/squat_so_dynamic')  # noqa: E501


def output_files(out_dir: Path, fmt: str) -> list[Path]:
    # deferred for start-up: lbmsk.outputs.static_optimisation 455 ms
    from lbmsk.outputs.static_optimisation import OUTPUT_STEMS

    return directory_outputs(out_dir, [f"{stem}.{fmt}" for stem in OUTPUT_STEMS] + ["summary.json"])


def _load_weights(path: Path | None):
    if path is None:
        return 1.0
    # deferred for start-up: lbmsk.resources 17 ms
    from lbmsk.resources import read_toml_table

    return read_toml_table(path, "weights file", "weights")


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk._validate 1 ms, lbmsk.io.storage_reader 142 ms, lbmsk.model.multibody 277 ms, lbmsk.optimisation.static 500 ms
    # deferred for start-up: lbmsk.outputs.provenance 192 ms, lbmsk.outputs.static_optimisation 455 ms
    # deferred for start-up: lbmsk.dynamics.residual_report 1 ms
    from lbmsk import _validate
    from lbmsk.dynamics.residual_report import residual_figures
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.model.multibody import build_model
    from lbmsk.optimisation.static import inputs_from_stored_torques, locked_note, static_optimization
    from lbmsk.outputs.provenance import provenance_header
    from lbmsk.outputs.static_optimisation import write_static_optimization

    if args.cocontraction and args.solver == "exact":
        raise ArgumentError("--cocontraction", "needs --solver qp or qp-batched")
    if args.reserve_weight is not None and args.solver != "dynamic":
        raise ArgumentError("--reserve-weight", "applies with --solver dynamic only (otherwise reserves are the exact shortfall)")
    if args.torques is not None and (args.loads is not None or args.grf is not None):
        raise ArgumentError("--torques", "already holds the joint torques: drop --loads / --grf")
    _validate.real(args.cocontraction, "--cocontraction")
    if args.reserve_weight is not None:
        _validate.weight(args.reserve_weight, "--reserve-weight", zero=False)
    if args.excitation_lowpass is not None:
        _validate.non_negative(args.excitation_lowpass, "--excitation-lowpass", "Hz")
    if args.foreign_torques and args.torques is None:
        raise ArgumentError("--foreign-torques", "goes with --torques ID.sto")
    check_lock_option(args.lock, ", 'none' to lock nothing, or leave --lock out to lock the coordinates the motion does not determine")
    check_outputs(output_files(args.output, args.format),
                  [*motion_inputs(args), *subject_inputs(args), ("torques", args.torques),
                   ("mtg-params", args.mtg_params), ("weights", args.weights)])
    subject = subject_from_args(args)
    model = build_model(subject)
    params = mtg_parameters_from_args(args, subject)
    weights = _load_weights(args.weights)
    start = time.perf_counter()
    lumbar = None
    if args.torques is not None:
        motion = read_motion_from_args(args, model)
        torques = read_storage(args.torques)
        foreign = _foreign_torques(args, torques, model.subject)
        t, q, qd, tau = inputs_from_stored_torques(motion, torques, args.lowpass, args.time_range, profile=args.profile)
        inputs = [*loads_provenance(args), ("torques", args.torques)]
        unmeasured = motion.unmeasured
    else:
        id_result, inputs = run_inverse_dynamics_from_args(args, model)
        t, q, qd, tau = id_result.time, id_result.q, id_result.qd, id_result.generalized_forces
        unmeasured = id_result.unmeasured
        if id_result.lumbar_moments is not None:  # no MTG at the lumbar joint: reported, not optimised
            # deferred for start-up: lbmsk.dynamics.trunk 1 ms
            from lbmsk.dynamics.trunk import lumbar_moment_figures

            lumbar = lumbar_moment_figures(id_result.lumbar_moments, id_result.lumbar_origin)
    id_seconds = time.perf_counter() - start
    locked, why = _locked(args.lock, unmeasured)
    # deferred for start-up: lbmsk.optimisation.solver_progress 1 ms
    from lbmsk.optimisation.solver_progress import IterationProgress, reporting

    with reporting(IterationProgress()):  # the dynamic solver's iterations on stderr, when it is a terminal
        result = static_optimization(params, t, q, qd, tau, solver=args.solver, weights=weights, cocontraction=args.cocontraction,
                                     reserve_weight=args.reserve_weight, excitation_lowpass_hz=args.excitation_lowpass,
                                     locked=locked)
    result.timing["inverse_dynamics_s"] = id_seconds
    header = provenance_header(model, inputs, profile=args.profile, lowpass_hz=args.lowpass or "none",
                               overruled=overruled_options(args),
                               activation_time_constants=activation_time_constants_note(args, params))
    if lumbar is not None:
        header["lumbar_angles"] = id_result.lumbar_origin
    if args.torques is not None and foreign:
        header["foreign_torques"] = f"--foreign-torques: {'; '.join(foreign)}"
    if result.locked:
        header["locked"] = locked_note(result.locked, why)
    residuals = residual_figures(result.residuals, model)
    extra: dict[str, object] = {"pelvis_residuals": residuals,
                                "activation_time_constants_s": {"t_act": params.t_act, "t_deact": params.t_deact}}
    if lumbar is not None:
        extra["lumbar_moments"] = lumbar
    paths = write_static_optimization(result, args.output, args.format, header, summary_extra=extra)
    print(f"wrote {len(paths)} files to {args.output}: {result.n_frames} frames, solver {args.solver}; "
          + so_report(result))
    return EXIT_OK


def _foreign_torques(args: argparse.Namespace, torques, subject) -> list[str]:
    """What the --torques header records that differs from this motion and subject: refused
    (exit 2, one line) unless --foreign-torques, then returned for the outputs' header."""
    # deferred for start-up: lbmsk.io.result_origin 1 ms, lbmsk.io.storage 1 ms
    from lbmsk.io.result_origin import origin_conflicts
    from lbmsk.io.storage import file_sha256

    conflicts = origin_conflicts(torques.header, motion_sha256=file_sha256(args.motion), subject=subject)
    if conflicts and not args.foreign_torques:
        raise ArgumentError("--torques", f"{args.torques}: {'; '.join(conflicts)} (--foreign-torques uses it anyway)")
    return conflicts


def _locked(spec: str | None, unmeasured) -> tuple[list[str], str]:
    """(coordinates to lock, why) from --lock and the coordinates the motion does not determine."""
    # deferred for start-up: lbmsk.model.coordinates 24 ms, lbmsk.optimisation.static 500 ms
    from lbmsk.model.coordinates import locked_coordinates
    from lbmsk.optimisation.static import UNMEASURED_REASON

    if spec is None:
        return list(unmeasured), UNMEASURED_REASON
    if spec.strip().lower() == "none":
        return [], ""
    return locked_coordinates(spec, "--lock"), "--lock"


def so_report(result) -> str:
    """The reserve, lock and excitation part of the one-line message (worst cases named)."""
    summary = result.summary(include_timing=False)
    worst = max(summary["max_reserve_Nm"].items(), key=lambda item: item[1])
    parts = [f"max reserve {worst[1]:.2f} N*m ({worst[0]})"]
    if result.locked:
        name, peak = max(summary["max_constraint_torque_Nm"].items(), key=lambda item: item[1])
        parts.append(f"locked {', '.join(result.locked)} (max constraint torque {peak:.2f} N*m at {name})")
    share = summary["percent_frames_excitation_outside_0_1"]["any"]
    outside = summary["worst_excitation"]
    if outside is None:
        parts.append(f"excitations outside [0, 1] in {share:.1f} % of frames")
    else:
        per_mtg = summary["percent_frames_excitation_outside_0_1"]
        mtgs = sorted((k for k in per_mtg if k != "any" and per_mtg[k] > 0.0), key=lambda k: -per_mtg[k])
        listed = ", ".join(f"{k} {per_mtg[k]:.1f} %" for k in mtgs[:3]) + (f", {len(mtgs) - 3} more" if len(mtgs) > 3 else "")
        text = (f"excitations outside [0, 1] in {share:.1f} % of frames (worst {outside['value']:.3g} at {outside['mtg']}; "
                f"per MTG: {listed})")
        if result.solution.solver != "dynamic":
            text += ": no nervous system sends these; " + dynamic_cost(result.n_frames)
        parts.append(text)
    return "; ".join(parts)


# Measured on OpenSim's Gait2392 SO trial (benchmarks/compare_opensim_so.py, 1500 frames, 2-core
# machine, the CLI's default 6 Hz low-pass): the dynamic solver's time per frame, and Pearson r of the MTG activations against
# OpenSim's SO, mean over the 16 muscle groups, exact / dynamic with the paper's / with 15,50 ms.
DYNAMIC_SECONDS_PER_FRAME = 1e-3  # 0.6-1.5 ms measured, by the load on the machine
R_EXACT, R_DYNAMIC_PAPER, R_DYNAMIC_LITERATURE = 0.84, 0.67, 0.81


def dynamic_cost(frames: int) -> str:
    """The recommendation of --solver dynamic with its cost, in one line."""
    seconds = DYNAMIC_SECONDS_PER_FRAME * frames
    return (f"--solver dynamic gives excitations Eq. 9 can realise, at a cost: about {seconds:.2g} s for these {frames} frames "
            f"(this solver: milliseconds), and with the paper's slow deactivation (t_deact = 4 t_act) activations that follow "
            f"OpenSim's SO less (Gait2392 trial: mean r {R_DYNAMIC_PAPER:.2f} against exact's {R_EXACT:.2f}; "
            f"add --activation-time-constants 15,50 for {R_DYNAMIC_LITERATURE:.2f})")
