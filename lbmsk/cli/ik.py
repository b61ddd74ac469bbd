"""``lbmsk ik``: inverse kinematics of a marker file (.trc, .c3d) with a subject marker file."""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    add_examples,
    add_subject_arguments,
    check_output_suffix,
    check_outputs,
    progress_printer,
    subject_from_args,
    subject_inputs,
)
from lbmsk.conventions import LAB_AXES_HELP
from lbmsk.errors import ArgumentError, ForeignInputWarning

# the defaults (m) of lbmsk.kinematics.ik, repeated so that --help does not import the solver
DEFAULT_MAX_MARKER_RMS_M = 0.030
DEFAULT_MAX_MARKER_OFFSET_M = 0.050
DEFAULT_MAX_TORSO_MARKER_RMS_M = 0.080

OUTPUT_SUFFIXES = (".mot", ".sto")
EXAMPLES = (
    "lbmsk calibrate data/examples/squat_static.trc --subject data/examples/subject.toml --markers gait2354 -o out/subject_markers.toml",
    "lbmsk ik data/examples/squat.trc --subject out/subject_markers.toml --markers out/subject_markers.toml -o out/squat_ik.mot",
    "lbmsk ik data/examples/squat.trc --subject out/subject_markers.toml --markers out/subject_markers.toml --time-range 0.5 1.5 "
    "--lock ankle_adduction_r=0 --lock ankle_adduction_l=0 -o out/squat_ik_locked.mot",
    "lbmsk id out/squat_ik.mot --loads data/examples/squat_loads.xml --subject out/subject_markers.toml -o out/squat_ik_id.sto",
)
NOTES = ("A .c3d marker file from a Z-up lab needs --lab-axes y,z,x (or whatever its axes are; C3D files that state "
         "them need none).")


def register(subparsers) -> None:
    p = subparsers.add_parser("ik", help="inverse kinematics: joint angles from marker trajectories",
                              description="Per frame, the 20 coordinates minimising the weighted squared distances "
                              "between measured and model markers within Table 4's range of motion; with 3 or more "
                              "torso markers (segment upper_body) in the map and the trial, also the 3 lumbar angles "
                              "(lumbar_* columns, +-90 deg), fitted after the pelvis.",
                              epilog=NOTES)
    p.add_argument("marker_file", type=Path, metavar="MARKERS", help="marker trajectories: .trc or .c3d")
    add_subject_arguments(p)
    p.add_argument("--markers", type=Path, required=True, metavar="SUBJECT_MARKERS.toml",
                   help="subject marker file written by 'lbmsk calibrate'")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="IK.mot",
                   help="coordinates (.mot/.sto, angles in degrees) that 'lbmsk id' reads")
    p.add_argument("--errors", type=Path, metavar="FILE.sto",
                   help="per-frame marker RMS, max and per-marker errors in m (default: OUT_marker_errors.sto)")
    p.add_argument("--lab-axes", metavar="SPEC", help=f"lab frame of the marker file: {LAB_AXES_HELP} "
                   "(default: TRC 'x,y,z'; C3D from its header)")
    p.add_argument("--time-range", type=float, nargs=2, metavar=("T0", "T1"), help="s, frames to solve")
    add_marker_units_argument(p)
    fit = p.add_argument_group("fit checks and range of motion (each use is recorded in the output header)")
    fit.add_argument("--max-marker-rms", type=float, default=1000 * DEFAULT_MAX_MARKER_RMS_M, metavar="MM",
                     help="a frame whose marker RMS exceeds this is an error (default %(default)g mm)")
    fit.add_argument("--max-torso-marker-rms", type=float, default=1000 * DEFAULT_MAX_TORSO_MARKER_RMS_M, metavar="MM",
                     help="a frame whose torso markers (the lumbar fit) have an RMS above this is an error (default "
                     "%(default)g mm, or --max-marker-rms if larger: shoulder and head markers move on the lumped upper body)")
    fit.add_argument("--max-marker-offset", type=float, default=1000 * DEFAULT_MAX_MARKER_OFFSET_M, metavar="MM",
                     help="a calibrated marker further than this from its landmark is an error (default %(default)g mm)")
    fit.add_argument("--widen-bound", action="append", default=[], metavar="COORD=DEG",
                     help="move both range-of-motion bounds of a joint coordinate outward by DEG (repeatable)")
    fit.add_argument("--free-bound", action="append", default=[], metavar="COORD",
                     help="remove a joint coordinate's range-of-motion bounds (+-180 deg; repeatable)")
    fit.add_argument("--lock", action="append", default=[], metavar="COORD=DEG",
                     help="hold a joint coordinate at DEG, e.g. ankle_adduction_r=0 (repeatable)")
    add_examples(p, *EXAMPLES)
    p.set_defaults(func=run)


def add_marker_units_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--marker-units", choices=("mm", "cm", "m"),
                        help="units of a .trc marker file, overriding its header's Units")


def _assignments(values: list[str], option: str) -> dict[str, float]:
    """{coordinate: rad} from COORD=DEG texts; ArgumentError naming the option."""
    out: dict[str, float] = {}
    for text in values:
        name, sep, number = text.partition("=")
        try:
            degrees = float(number)
        except ValueError:
            degrees = math.nan
        if not sep or not name.strip() or not math.isfinite(degrees):
            raise ArgumentError(option, f"'{text}' must be COORD=DEG, e.g. hip_flexion_r=10")
        if name.strip() in out:
            raise ArgumentError(option, f"{name.strip()} is given twice")
        out[name.strip()] = math.radians(degrees)
    return out


def _check_limit(value: float, option: str) -> float:
    if not math.isfinite(value) or value <= 0.0:
        raise ArgumentError(option, f"{value:g} mm must be a positive number")
    return value / 1000.0


def errors_path(args: argparse.Namespace) -> Path:
    return args.errors if args.errors is not None else args.output.with_name(f"{args.output.stem}_marker_errors.sto")


def _warn_other_subject(path: Path, subject, result) -> None:
    """ForeignInputWarning, with the fit's RMS, for a subject marker file that ``lbmsk calibrate``
    wrote for another subject (its segment-frame marker positions are that body's)."""
    # deferred for start-up: lbmsk.io.result_origin 1 ms, lbmsk.kinematics.marker_map 0 ms (run() loaded it)
    from lbmsk.io.result_origin import subject_sha256
    from lbmsk.kinematics.marker_map import calibrated_subject

    description, digest = calibrated_subject(path)
    other = digest != subject_sha256(subject) if digest else description is not None and description != subject.describe()
    if other:
        warnings.warn(f"{path} was calibrated for another subject ('{description or digest}', not '{subject.describe()}'): "
                      f"its markers fit this one with RMS {1000 * result.marker_rms.mean():.1f} mm mean, "
                      f"{1000 * result.marker_rms.max():.1f} mm worst frame (calibrate this subject's static trial)",
                      ForeignInputWarning, stacklevel=2)


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.io.markers 204 ms, lbmsk.io.output_paths 3 ms, lbmsk.kinematics.ik 397 ms
    # deferred for start-up: lbmsk.kinematics.marker_map 218 ms, lbmsk.model.multibody 242 ms
    # deferred for start-up: lbmsk.outputs.inverse_kinematics 412 ms, lbmsk.outputs.provenance 262 ms
    from lbmsk.io.markers import read_marker_file
    from lbmsk.io.output_paths import check_distinct_outputs
    from lbmsk.kinematics.ik import adjusted_bounds, inverse_kinematics, motion_from_ik
    from lbmsk.kinematics.marker_map import read_marker_map
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.inverse_kinematics import write_inverse_kinematics
    from lbmsk.outputs.provenance import provenance_header

    check_output_suffix(args.output, OUTPUT_SUFFIXES)
    errors = errors_path(args)
    check_output_suffix(errors, OUTPUT_SUFFIXES + (".csv",), "--errors")
    check_distinct_outputs([("-o", args.output), ("--errors", errors)])
    check_outputs([args.output, errors], [("markers", args.marker_file), ("subject markers", args.markers),
                                          *subject_inputs(args)])
    max_rms = _check_limit(args.max_marker_rms, "--max-marker-rms")
    max_offset = _check_limit(args.max_marker_offset, "--max-marker-offset")
    max_torso = _check_limit(args.max_torso_marker_rms, "--max-torso-marker-rms")
    widen, fix = _assignments(args.widen_bound, "--widen-bound"), _assignments(args.lock, "--lock")
    model = build_model(subject_from_args(args))
    bounds = adjusted_bounds(model, widen, args.free_bound, fix, options=("--widen-bound", "--free-bound", "--lock"))
    markers = read_marker_file(args.marker_file, args.lab_axes, args.marker_units)
    if args.time_range:
        markers = markers.between(*args.time_range)
        if markers.n_frames == 0:
            raise ArgumentError("--time-range", f"no frames of {args.marker_file} between {args.time_range[0]:g} "
                                f"and {args.time_range[1]:g} s")
    marker_map = read_marker_map(args.markers, model.skeleton, model.subject.height, sex=model.subject.sex)
    result = inverse_kinematics(model, markers, marker_map, progress=progress_printer("inverse kinematics"),
                                bounds=bounds, max_marker_rms=max_rms, max_marker_offset=max_offset,
                                max_torso_marker_rms=max_torso)
    motion_from_ik(result)  # refuses gaps before anything is written
    _warn_other_subject(args.markers, model.subject, result)
    header = provenance_header(model, [("markers", args.marker_file), ("subject_markers", args.markers)])
    header.update(fit_header(args, widen, fix))
    write_inverse_kinematics(result, args.output, errors, header)
    print(f"wrote {args.output} and {errors}: {result.time.size} frames, {result.time[0]:g} to {result.time[-1]:g} s; "
          f"marker RMS mean {1000 * result.marker_rms.mean():.1f} mm, worst frame {1000 * result.marker_rms.max():.1f} mm, "
          f"largest marker error {1000 * result.marker_max.max():.1f} mm")
    print(result.trunk_note)
    for contact in result.bound_contacts:
        print(f"on a range-of-motion bound: {contact.describe()} (--widen-bound / --free-bound to let it go)")
    return EXIT_OK


def fit_header(args: argparse.Namespace, widen: dict[str, float], fix: dict[str, float]) -> dict[str, object]:
    """What the run was allowed: the fit limits, and every bound it changed."""
    items: dict[str, object] = {"ik_max_marker_rms_mm": f"{args.max_marker_rms:g}",
                                "ik_max_marker_offset_mm": f"{args.max_marker_offset:g}",
                                "ik_max_torso_marker_rms_mm": f"{args.max_torso_marker_rms:g}"}
    if args.marker_units is not None:
        items["ik_marker_units"] = args.marker_units
    for name, amount in widen.items():
        items[f"ik_widen_bound_{name}_deg"] = f"{math.degrees(amount):g}"
    for name in args.free_bound:
        items[f"ik_free_bound_{name}"] = "yes"
    for name, value in fix.items():
        items[f"ik_lock_{name}_deg"] = f"{math.degrees(value):g}"
    return items
