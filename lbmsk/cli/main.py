"""The ``lbmsk`` command: a thin layer over the library API.

Bad input prints one line ``lbmsk: error: ...`` naming the file, column or field, exits with code 2
and writes no output file. Warnings (e.g. a subject outside the paper's reference range) print one
line ``lbmsk: warning: ...`` each.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from lbmsk._version import __version__
from lbmsk.errors import LbmskError
from lbmsk.model.subject import Subject

EXIT_OK = 0
EXIT_FAILURE = 1  # the work ran but part of it failed (e.g. a batch with failed trials)
EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit code 2, no usage dump
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def add_subject_arguments(parser: argparse.ArgumentParser, required: bool = True) -> None:
    group = parser.add_argument_group("subject (a TOML file or the fields as flags)")
    group.add_argument("--subject", metavar="FILE.toml", type=Path, help="subject file ([subject] table or top-level keys)")
    group.add_argument("--sex", choices=["male", "female"], help="male or female")
    group.add_argument("--age", type=float, metavar="YEARS", help="age in years (>= 18)")
    group.add_argument("--height", type=float, metavar="M", help="height in m")
    group.add_argument("--mass", type=float, metavar="KG", help="body mass in kg")
    group.add_argument("--dominant", choices=["right", "left", "unknown"], help="dominant side (default unknown)")
    group.add_argument("--workouts", type=float, metavar="N", help="workout sessions per week (default 0)")
    group.add_argument("--skin-temp", type=float, metavar="DEGC", help="skin temperature in degC (default: no temperature factor)")
    parser.set_defaults(_subject_required=required)


def subject_from_args(args: argparse.Namespace) -> Subject | None:
    flags = {"sex": args.sex, "age": args.age, "height": args.height, "mass": args.mass,
             "dominant": args.dominant, "workouts_per_week": args.workouts, "skin_temperature": args.skin_temp}
    given = {key: value for key, value in flags.items() if value is not None}
    if args.subject is not None:
        subject = Subject.from_toml(args.subject)
        if given:  # flags override the file's fields
            subject = Subject.from_mapping({**subject.to_dict(), **given}, source=str(args.subject))
        return subject
    if not given:
        if args._subject_required:
            raise LbmskError("no subject: give --subject FILE.toml or --sex, --age, --height and --mass")
        return None
    return Subject.from_mapping(given, source="command line")


def _cmd_urdf(args: argparse.Namespace) -> int:
    from lbmsk.model.multibody import build_model
    from lbmsk.model.urdf import write_urdf

    model = build_model(subject_from_args(args))
    path = write_urdf(model, args.output)
    print(f"wrote {path} ({model.nq} coordinates, {len(model.skeleton.landmarks)} landmarks, {model.total_mass:.2f} kg)")
    return EXIT_OK


def _cmd_info(args: argparse.Namespace) -> int:
    from lbmsk.model.info import model_info_text
    from lbmsk.model.multibody import build_model

    print(model_info_text(build_model(subject_from_args(args))), end="")
    return EXIT_OK


def _progress_printer(label: str) -> Callable[[int, int], None] | None:
    """A progress callback printing to a terminal; None when stderr is not one (logs stay clean)."""
    if not sys.stderr.isatty():
        return None

    def report(done: int, total: int) -> None:
        end = "\n" if done >= total else ""
        print(f"\rlbmsk: {label} {100 * done // max(total, 1):3d} % ({done}/{total} frames)", end=end, file=sys.stderr, flush=True)

    return report


def add_motion_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("motion", type=Path, metavar="MOTION", help="coordinates: OpenSim .mot/.sto or .csv")
    loads = parser.add_mutually_exclusive_group()
    loads.add_argument("--loads", type=Path, metavar="XML", help="OpenSim ExternalLoads file (with its force data file)")
    loads.add_argument("--grf", type=Path, metavar="FILE", help="force file applied without XML (see --grf-map)")
    parser.add_argument("--grf-map", metavar="MAP", help="body=FORCE,POINT,TORQUE prefixes, ';'-separated "
                        "(default: detect OpenSim's ground_force_*/1_ground_force_* or right_/left_foot_* columns)")
    parser.add_argument("--lowpass", type=float, default=6.0, metavar="HZ", help="low-pass cutoff for coordinates and loads (default 6; 0: off)")
    parser.add_argument("--no-filter-loads", action="store_true", help="do not low-pass the external loads")
    parser.add_argument("--time-range", type=float, nargs=2, metavar=("T0", "T1"), help="s, frames to keep (after filtering)")
    parser.add_argument("--profile", choices=["none", "opensim"], default="none",
                        help="'opensim': map OpenSim gait-model coordinates and re-reference the pelvis")
    parser.add_argument("--missing", choices=["error", "zero"], default="error", help="what to do with absent coordinates")
    parser.add_argument("--units", choices=["deg", "rad"], help="angle unit when the file does not say (overrides the header)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--source-model", type=Path, metavar="OSIM", help="OpenSim model of the motion (hip offset for pelvis re-referencing)")
    source.add_argument("--source-hip-offset", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="m, right hip centre in the source pelvis frame (pelvis re-referencing)")


def read_motion_from_args(args: argparse.Namespace, model):
    """The motion named on the command line, mapped onto the model's coordinates."""
    from lbmsk.io.motion import motion_from_storage
    from lbmsk.io.storage import read_storage

    in_degrees = None if args.units is None else args.units == "deg"
    return motion_from_storage(read_storage(args.motion), model, profile=args.profile, missing=args.missing,
                               in_degrees=in_degrees, source_hip_offset=args.source_hip_offset,
                               source_model=args.source_model)


def run_inverse_dynamics_from_args(args: argparse.Namespace, model):
    """Read the motion and loads named on the command line and run inverse dynamics; returns
    (result, input files)."""
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.storage import read_storage

    motion = read_motion_from_args(args, model)
    inputs = [("motion", args.motion)]
    loads = None
    if args.loads is not None:
        from lbmsk.io.external_loads import read_external_loads

        loads = read_external_loads(args.loads)
        inputs.append(("loads", args.loads))
    elif args.grf is not None:
        from lbmsk.io.external_loads import default_grf_mapping, external_forces_from_storage, parse_grf_map

        grf = read_storage(args.grf)
        mapping = parse_grf_map(args.grf_map) if args.grf_map else default_grf_mapping(grf)
        loads = external_forces_from_storage(grf, mapping)
        inputs.append(("grf", args.grf))
    elif args.grf_map:
        raise LbmskError("--grf-map needs --grf FILE")
    time_range = tuple(args.time_range) if args.time_range else None
    result = inverse_dynamics(model, motion, loads, args.lowpass, filter_loads=not args.no_filter_loads,
                              time_range=time_range, progress=_progress_printer("inverse dynamics"))
    return result, inputs


def _cmd_id(args: argparse.Namespace) -> int:
    import numpy as np

    from lbmsk.dynamics.inverse import provenance_header, write_inverse_dynamics
    from lbmsk.model.multibody import build_model

    _check_output_suffix(args.output, (".sto", ".mot", ".csv"))
    model = build_model(subject_from_args(args))
    result, inputs = run_inverse_dynamics_from_args(args, model)
    header = provenance_header(model, inputs, profile=args.profile)
    write_inverse_dynamics(result, args.output, header)
    residual = np.abs(result.pelvis_residuals)
    print(f"wrote {args.output}: {result.time.size} frames, {result.time[0]:g} to {result.time[-1]:g} s; "
          f"max pelvis residual {residual[:, :3].max():.1f} N, {residual[:, 3:].max():.1f} N*m")
    for note in result.notes:
        print(f"  note: {note}")
    return EXIT_OK


def _check_output_suffix(path: Path, suffixes: tuple[str, ...]) -> None:
    if path.suffix.lower() not in suffixes:
        raise LbmskError(f"{path}: output must end in {', '.join(suffixes)}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="lbmsk", description="Subject-scaled lower-body musculoskeletal dynamics (Nasr & McPhee model).")
    parser.add_argument("--version", action="version", version=f"lbmsk {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("urdf", help="write the subject's scaled skeleton as a URDF file")
    add_subject_arguments(p)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.urdf")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("info", help="print the subject's segments and coordinates")
    add_subject_arguments(p)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("id", help="inverse dynamics of a motion file (with ground reaction forces)")
    add_motion_arguments(p)
    add_subject_arguments(p)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.sto", help=".sto/.mot (Storage v1) or .csv")
    p.set_defaults(func=_cmd_id)

    p = sub.add_parser("so", help="static optimisation: inverse dynamics, then MTG activations and excitations")
    add_motion_arguments(p)
    add_subject_arguments(p)
    p.add_argument("--torques", type=Path, metavar="ID.sto", help="start from a stored inverse-dynamics result (the motion still gives the angles)")
    p.add_argument("--solver", choices=importlib.import_module("lbmsk.conventions").SO_SOLVERS, default="exact", help="default exact (closed form)")
    p.add_argument("--rate-limits", action="store_true", help="activation-rate limits from Eq. 9 between frames (qp-batched only)")
    p.add_argument("--cocontraction", type=float, default=0.0, metavar="C", help="weight of a+ a- (> 0 penalises, < 0 rewards; qp solvers)")
    p.add_argument("--weights", type=Path, metavar="FILE.toml", help="per-MTG activation weights: [weights] 'knee_angle_r:+' = 2.0, 'KFE' = 1.5, ...")
    p.add_argument("--reserve-weight", type=float, metavar="W", help="with --rate-limits: cost of a reserve as large as the DoF's peak capacity, in fully active MTGs (default 1e3)")
    p.add_argument("--excitation-lowpass", type=float, metavar="HZ", help="low-pass the activations before differentiating for excitations")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides")
    p.add_argument("--format", choices=["sto", "csv"], default="sto", help="table format (default sto)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR")
    p.set_defaults(func=_cmd_so)

    p = sub.add_parser("strength", help="peak torques and strength curves of the 28 MTGs (CSV and PNG)")
    add_subject_arguments(p)
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides (see lbmsk.muscle.mtg.load_overrides)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR")
    p.set_defaults(func=_cmd_strength)

    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


# Commands that live beside the module they drive: each of these modules has register(subparsers),
# adding its sub-command(s) with a handler that returns an exit code (see _cmd_id for the pattern).
COMMAND_MODULES = ("lbmsk.cli.simulate", "lbmsk.cli.batch", "lbmsk.cli.export")


def _load_weights(path: Path | None):
    if path is None:
        return 1.0
    from lbmsk.resources import read_toml_table

    return read_toml_table(path, "weights file", "weights")


def _cmd_so(args: argparse.Namespace) -> int:
    import time

    from lbmsk.dynamics.inverse import kinematics, provenance_header, window_mask
    from lbmsk.model.multibody import build_model
    from lbmsk.muscle.mtg import load_overrides, mtg_parameters
    from lbmsk.optimisation.static import generalized_forces_from_storage, static_optimization, write_static_optimization

    subject = subject_from_args(args)
    model = build_model(subject)
    params = mtg_parameters(subject, load_overrides(args.mtg_params) if args.mtg_params else None)
    weights = _load_weights(args.weights)
    if args.rate_limits and args.solver != "qp-batched":
        raise LbmskError("--rate-limits couples frames: use --solver qp-batched")
    if args.cocontraction and args.solver == "exact":
        raise LbmskError("--cocontraction needs --solver qp or qp-batched")
    if args.reserve_weight is not None and not args.rate_limits:
        raise LbmskError("--reserve-weight applies with --rate-limits only (otherwise reserves are the exact shortfall)")
    start = time.perf_counter()
    if args.torques is not None:
        from lbmsk.io.storage import read_storage

        if args.loads is not None or args.grf is not None:
            raise LbmskError("--torques already holds the joint torques: drop --loads / --grf")
        motion = read_motion_from_args(args, model)
        kin = kinematics(motion, args.lowpass)
        t, q, qd = kin.time, kin.q, kin.qd
        if args.time_range:
            keep = window_mask(t, tuple(args.time_range))
            t, q, qd = t[keep], q[keep], qd[keep]
        tau = generalized_forces_from_storage(read_storage(args.torques), t, profile=args.profile)
        inputs = [("motion", args.motion), ("torques", args.torques)]
    else:
        id_result, inputs = run_inverse_dynamics_from_args(args, model)
        t, q, qd, tau = id_result.time, id_result.q, id_result.qd, id_result.generalized_forces
    id_seconds = time.perf_counter() - start
    result = static_optimization(params, t, q, qd, tau, solver=args.solver, weights=weights, cocontraction=args.cocontraction,
                                 rate_limits=args.rate_limits, reserve_weight=args.reserve_weight,
                                 excitation_lowpass_hz=args.excitation_lowpass)
    result.timing["inverse_dynamics_s"] = id_seconds
    header = provenance_header(model, inputs, profile=args.profile, lowpass_hz=args.lowpass or "none")
    paths = write_static_optimization(result, args.output, args.format, header)
    summary = result.summary()
    worst = max(summary["max_reserve_Nm"].items(), key=lambda item: item[1])
    print(f"wrote {len(paths)} files to {args.output}: {result.n_frames} frames, solver {args.solver}; "
          f"max reserve {worst[1]:.2f} N*m ({worst[0]}); excitations outside [0, 1] in "
          f"{summary['percent_frames_excitation_outside_0_1']['any']:.1f} % of frames")
    return EXIT_OK


def _cmd_strength(args: argparse.Namespace) -> int:
    from lbmsk.muscle.mtg import load_overrides, mtg_parameters
    from lbmsk.muscle.strength import write_strength_report

    subject = subject_from_args(args)
    overrides = load_overrides(args.mtg_params) if args.mtg_params else None
    paths = write_strength_report(subject, args.output, params=mtg_parameters(subject, overrides))
    print(f"wrote {len(paths)} files to {args.output}: {', '.join(p.name for p in paths)}")
    return EXIT_OK


def _print_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"lbmsk: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _print_warning
    try:
        return int(args.func(args))
    except LbmskError as exc:
        print(f"lbmsk: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FileNotFoundError as exc:
        print(f"lbmsk: error: {exc.filename}: file not found", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"lbmsk: error: {getattr(exc, 'filename', '') or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("lbmsk: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
