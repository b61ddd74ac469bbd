"""``lbmsk track``: tracking dynamic optimisation of a measured trial (Eqs. 10-16, paper §6.2):
the MTG-driven model follows the motion under the measured ground reactions, with six small pelvis
residual actuators; CasADi + IPOPT. Library: :mod:`lbmsk.control.track`.

With the upper body (the default here) the trunk moves on a PRESCRIBED lumbar joint: it follows the
motion's lumbar angles (lumbar_extension, lumbar_bending, lumbar_rotation; filtered and differentiated
as the coordinates are), or stands neutral when the motion has none. No MTG acts at the lumbar joint
(the model has no trunk muscles): the torque it needs is reported (lumbar_moments table, summary.json),
as an ideal actuator tracking the measured trunk would give it, and not left to the pelvis residuals.
The kinematics tables carry the prescribed lumbar angles after the model's coordinates.

With --contact the ground reactions come from foot-floor contact (spheres on the feet, floor y = 0)
instead, the measured loads (optional) are tracked, and grf.mot holds the contact forces."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    activation_time_constants_note,
    add_activation_time_constants_argument,
    add_examples,
    add_motion_arguments,
    add_subject_arguments,
    check_output_folder,
    check_outputs,
    directory_outputs,
    external_loads_from_args,
    load_checks_accepted,
    loads_provenance,
    motion_inputs,
    mtg_parameters_from_args,
    overruled_options,
    read_motion_from_args,
    subject_from_args,
    subject_inputs,
)
from lbmsk.conventions import OUTPUT_FORMATS
from lbmsk.errors import ArgumentError, InputError, SolverError

NOTES = """weights.toml (Eq. 15; every field optional; data/examples/weights.toml):
  [weights]
  tracking = 1.0          # per (1 deg or 1 cm) of error squared
  velocity = 0.01         # per (10 deg/s or 0.1 m/s) squared
  activation = 1.0        # per activation squared, 28 MTGs
  activation_rate = 0.01  # per (10 /s) squared
  residual = 1.0          # per (1 % body weight) squared
  ground_reaction = 1.0   # --contact with loads: per (2 % body weight) of force error squared
  [weights.coordinates]
  knee_angle_r = 2.0

exit codes: 0 converged, 2 bad input or an output folder that cannot be written (nothing written, checked
before solving), 3 IPOPT did not converge (the last iterate is written as <stem>_not_converged.sto and
summary_not_converged.json, beside an earlier converged result, which is kept), 5 out of memory or a full disk
(nothing written), 130 interrupted (nothing written)."""

SHARED_WALK = "# needs the shared OpenSim data (opensim_gait2354_walk1, see the README's Tests): run in that folder"
EXAMPLES = (
    "# the bundled squat (lbmsk's own example files in data/examples), 0.5 s at 25 nodes",
    "lbmsk track data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml "
    "--start 0.5 --stop 1.0 --nodes 25 -o out/squat_track",
    "# 0.2 s at 10 nodes with the weights above",
    "lbmsk track data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml "
    "--start 0.5 --stop 0.7 --nodes 10 --weights data/examples/weights.toml -o out/squat_track_weights",
    SHARED_WALK,
    "# an OpenSim gait trial (IK result + ExternalLoads), 0.4 s at 20 nodes (the whole 1.2 s: --start 0.4 --stop 1.6 "
    "--nodes 50, and --compile to compile the derivatives to C, cached for the next run)",
    "lbmsk track subject01_walk1_ik.mot --loads subject01_walk1_grf.xml --profile opensim --source-model subject01_simbody.osim "
    "--sex male --age 25 --height 1.75 --mass 72.6 --start 0.6 --stop 1.0 --nodes 20 -o out/walk_track",
    "# the walk with foot-floor contact: the measured loads are tracked, not prescribed (0.6 s at 15 nodes; the "
    "issue's benchmark: --start 0.4 --stop 1.6 --nodes 50 --compile)",
    "lbmsk track subject01_walk1_ik.mot --loads subject01_walk1_grf.xml --profile opensim --source-model subject01_simbody.osim "
    "--sex male --age 25 --height 1.75 --mass 72.6 --start 0.4 --stop 1.0 --nodes 15 --contact -o out/walk_contact",
)


def register(subparsers) -> None:
    p = subparsers.add_parser("track", help="tracking dynamic optimisation of a trial (Eqs. 15-16, CasADi + IPOPT)",
                              description=__doc__, epilog=NOTES)
    add_motion_arguments(p)
    add_subject_arguments(p)
    p.add_argument("--no-upper-body", action="store_true",
                   help="the paper's lower body only (default here: with the upper body, which the measured forces carry)")
    p.add_argument("--free-floating", action="store_true",
                   help="track without --loads/--grf (refused otherwise): the pelvis residuals carry the body; recorded "
                   "in the outputs")
    p.add_argument("--contact", action="store_true",
                   help="foot-floor contact (4 spheres per foot, floor y = 0): the ground reactions come from the contact "
                   "model, --loads/--grf (optional) are tracked (weight ground_reaction); writes grf.mot. Without "
                   "--weights the velocity weight is 1 (contact forces depend on velocities)")
    p.add_argument("--pelvis-shift", default="auto", metavar="M|auto",
                   help="with --contact: m added to the motion's pelvis_ty, or 'auto' (default): the feet carry the weight")
    p.add_argument("--start", type=float, metavar="T0", help="s, first time of the window (or --time-range)")
    p.add_argument("--stop", type=float, metavar="T1", help="s, last time of the window")
    p.add_argument("--nodes", type=int, default=50, metavar="N", help="mesh intervals over the window (default 50)")
    p.add_argument("--weights", type=Path, metavar="FILE.toml", help="Eq. 15 weights (see weights.toml below)")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides")
    add_activation_time_constants_argument(p)
    p.add_argument("--max-iter", type=int, default=1000, metavar="N", help="IPOPT iterations (default 1000)")
    p.add_argument("--tolerance", type=float, default=1e-6, metavar="TOL", help="IPOPT tolerance (default 1e-6)")
    p.add_argument("--verbose", action="store_true", help="print IPOPT's iteration log")
    p.add_argument("--compile", action="store_true",
                   help="compile the NLP's per-node derivatives to C first (needs a C compiler; about a minute the first "
                        "time for a subject, then cached in $LBMSK_CACHE_DIR or ~/.cache/lbmsk/nlp)")
    p.add_argument("--format", choices=list(OUTPUT_FORMATS), default="sto", help="table format (default sto)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR",
                   help="folder of the tables and summary.json (an earlier lbmsk result there is replaced by a converged "
                        "one; a run that does not converge writes *_not_converged files beside it)")
    add_examples(p, *EXAMPLES)
    p.set_defaults(func=run)


def _free_floating(args: argparse.Namespace) -> bool:
    """--free-floating, which asks for tracking without ground reactions (and contradicts them)."""
    loads = args.loads is not None or args.grf is not None
    if args.free_floating and args.contact:
        raise ArgumentError("--free-floating", "contradicts --contact (the feet stand on the floor)")
    if args.contact:
        return False
    if args.free_floating and loads:
        raise ArgumentError("--free-floating", "contradicts --loads/--grf (a free-floating body has no ground reactions)")
    if not args.free_floating and not loads:
        raise ArgumentError("--loads/--grf", "none given: the pelvis residuals would carry the body's weight; give the "
                            "ground reactions, or --free-floating to track a free-floating body")
    return bool(args.free_floating)


def _pelvis_shift(args: argparse.Namespace) -> float | str:
    """--pelvis-shift as 'auto' or metres (only with --contact)."""
    if args.pelvis_shift == "auto":
        return "auto"
    if not args.contact:
        raise ArgumentError("--pelvis-shift", "needs --contact")
    try:
        value = float(args.pelvis_shift)
    except ValueError:
        raise ArgumentError("--pelvis-shift", f"must be 'auto' or a number in m, got {args.pelvis_shift!r}") from None
    if not (math.isfinite(value) and abs(value) <= 1.0):
        raise ArgumentError("--pelvis-shift", f"must be within +-1 m, got {args.pelvis_shift}")
    return value


def _window(args: argparse.Namespace) -> tuple[float | None, float | None] | None:
    if args.time_range and (args.start is not None or args.stop is not None):
        raise ArgumentError("--start/--stop", "give the window as --start/--stop or --time-range, not both")
    for option, value in (("--start", args.start), ("--stop", args.stop), *(("--time-range", t) for t in args.time_range or ())):
        if value is not None and not math.isfinite(value):
            raise ArgumentError(option, f"must be a finite time in s, got {value:g}")
    if args.time_range:
        if args.time_range[1] <= args.time_range[0]:
            raise ArgumentError("--time-range", f"T1 {args.time_range[1]:g} s must be after T0 {args.time_range[0]:g} s")
        return tuple(args.time_range)
    if args.start is None and args.stop is None:
        return None
    if args.start is not None and args.stop is not None and args.stop <= args.start:
        raise ArgumentError("--stop", f"{args.stop:g} s must be after --start {args.start:g} s")
    return (args.start, args.stop)


def _lumbar_header(problem, motion) -> str:
    """How the prescribed lumbar joint was posed, for the outputs' header."""
    if problem.lumbar is None:
        return "none (no upper body)"
    if problem.lumbar_source == "motion":
        return f"prescribed from the motion ({getattr(motion, 'lumbar_origin', '') or 'lumbar angles'})"
    return "prescribed, neutral (the motion has no lumbar angles)"


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.codegen.symbolic 177 ms, lbmsk.control.track 142 ms, lbmsk.control.weights 85 ms
    # deferred for start-up: lbmsk.model.multibody 198 ms, lbmsk.model.subject 37 ms, lbmsk.outputs.provenance 269 ms
    # deferred for start-up: lbmsk.outputs.tracking 134 ms
    from lbmsk.codegen.symbolic import require_casadi
    from lbmsk.control.track import MAX_NODES, MIN_NODES, solve_tracking, tracking_problem
    from lbmsk.control.weights import weights_from_toml
    from lbmsk.model.multibody import build_model
    from lbmsk.model.subject import Subject
    from lbmsk.outputs.provenance import provenance_header
    from lbmsk.outputs.tracking import all_output_names, write_tracking

    window = _window(args)
    _free_floating(args)
    shift = _pelvis_shift(args)
    check_output_folder(args.output, writable=True)
    if args.compile:  # before any work: the compiler is needed only at the NLP build
        # deferred for start-up: lbmsk.codegen.export 136 ms
        from lbmsk.codegen.export import find_compiler

        try:
            find_compiler()
        except InputError:
            wanted = os.environ.get("CC") or "cc, gcc or clang"
            raise ArgumentError("--compile", f"no C compiler found ({wanted} not on PATH): install one, set $CC, "
                                "or run without --compile") from None
    if not MIN_NODES <= args.nodes <= MAX_NODES:
        raise ArgumentError("--nodes", f"must be from {MIN_NODES} to {MAX_NODES}, got {args.nodes}")
    if args.max_iter < 1 or not args.tolerance > 0.0:
        raise ArgumentError("--max-iter/--tolerance", "must be >= 1 and > 0")
    check_outputs(directory_outputs(args.output, all_output_names(args.format)),
                  [*motion_inputs(args), *subject_inputs(args), ("mtg-params", args.mtg_params), ("weights", args.weights)])
    require_casadi()
    weights = weights_from_toml(args.weights) if args.weights else None  # None: the library's (contact's) defaults
    subject = subject_from_args(args)
    if not args.no_upper_body and not subject.upper_body:
        subject = Subject.from_mapping({**subject.to_dict(), "upper_body": True}, source="command line")
    if args.no_upper_body and args.upper_body:
        raise ArgumentError("--no-upper-body", "contradicts --upper-body")
    if args.no_upper_body and subject.upper_body:
        subject = Subject.from_mapping({**subject.to_dict(), "upper_body": False}, source="command line")
    model = build_model(subject)
    params = mtg_parameters_from_args(args, subject)
    motion = read_motion_from_args(args, model, window, "--time-range" if args.time_range else "--start/--stop", min_frames=2)
    loads = external_loads_from_args(args)
    contact = None
    if args.contact:
        # deferred for start-up: lbmsk.dynamics.foot_contact 5 ms
        from lbmsk.dynamics.foot_contact import model_contact

        contact = model_contact(model)
    say = (lambda message: print(f"lbmsk track: {message}", file=sys.stderr, flush=True))
    problem = tracking_problem(model, motion, loads, nodes=args.nodes, time_range=window, lowpass=args.lowpass,
                               filter_loads=not args.no_filter_loads, params=params, weights=weights,
                               tolerance=args.tolerance, max_iter=args.max_iter, progress=say,
                               free_floating=args.free_floating, accept_loads=load_checks_accepted(args),
                               contact=contact, pelvis_shift=shift)
    problem.print_level = 5 if args.verbose else 0
    problem.compile = bool(args.compile)  # the library says whether it compiles or loads from the cache
    say(f"IPOPT on {problem.nodes} intervals ({problem.time[0]:g} to {problem.time[-1]:g} s)")
    # deferred for start-up: lbmsk.optimisation.solver_progress 1 ms
    from lbmsk.optimisation.solver_progress import IterationProgress, reporting

    with reporting(IterationProgress(enabled=False if args.verbose else None)):  # --verbose: IPOPT's own log instead
        result = solve_tracking(problem)
    header = provenance_header(model, loads_provenance(args), profile=args.profile, lowpass_hz=args.lowpass or "none",
                               overruled=overruled_options(args),
                               nodes=problem.nodes, activation_time_constants=activation_time_constants_note(args, params),
                               lumbar_joint=_lumbar_header(problem, motion),
                               **({} if contact is None else {"contact_model": f"smooth sphere-floor contact, {contact.n_spheres} "
                                                               "spheres (data/contact.csv), floor y = 0",
                                                               "pelvis_shift_m": f"{problem.pelvis_shift_m:.6f}"}))
    paths = write_tracking(result, args.output, args.format, header)
    summary = result.summary()
    line = (f"{len(paths)} files in {args.output}: {result.status} after {result.iterations} iterations, "
            f"{result.wall_time_s:.1f} s; tracking RMS max {summary['tracking_rms_max_deg']:.2f} deg, "
            f"max residual force {summary['max_residual_force_percent_body_weight']:.2f} % body weight")
    if result.ground_reactions is not None:
        feet = summary["ground_reactions"]["feet"]
        line += "; contact " + ", ".join(f"{body} peak {foot['peak_vertical_percent_bw']:.0f} % BW" + (
            f" (vertical r {foot['vertical_r']:.2f}, RMS {foot['vertical_rms_percent_bw']:.1f} % BW vs measured)"
            if "vertical_r" in foot else "") for body, foot in feet.items())
    if not result.success:
        raise SolverError(f"IPOPT did not converge ({result.status}); the last iterate is in {line} "
                          "(the *_not_converged files; an earlier converged result there is kept)")
    print("wrote " + line)
    if summary["lumbar"] is not None:
        peaks = ", ".join(f"{name} {v['peak']:.1f}" for name, v in summary["lumbar"]["moments_Nm"].items())
        print(f"  lumbar joint prescribed ({summary['lumbar']['source']}): peak moments (N*m) {peaks}")
    for note in summary["notes"]:
        print(f"  note: {note}")
    return EXIT_OK
