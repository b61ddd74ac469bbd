"""``lbmsk ik``: inverse kinematics of a marker file (.trc, .c3d) with a subject marker file."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    add_subject_arguments,
    check_output_suffix,
    check_outputs,
    progress_printer,
    subject_from_args,
    subject_inputs,
)
from lbmsk.conventions import LAB_AXES_HELP
from lbmsk.errors import ArgumentError, ForeignInputWarning

OUTPUT_SUFFIXES = (".mot", ".sto")
EXAMPLES = """examples:
  lbmsk calibrate static.trc --subject subject.toml --markers gait2354 -o subject_markers.toml
  lbmsk ik walk.trc --subject subject.toml --markers subject_markers.toml -o walk_ik.mot
  lbmsk id walk_ik.mot --subject subject.toml --loads walk_grf.xml -o walk_id.sto
  lbmsk ik walk.c3d --subject subject.toml --markers subject_markers.toml --lab-axes y,z,x -o walk_ik.mot"""


def register(subparsers) -> None:
    p = subparsers.add_parser("ik", help="inverse kinematics: joint angles from marker trajectories",
                              description="Per frame, the 20 coordinates minimising the weighted squared distances "
                              "between measured and model markers within Table 4's range of motion.",
                              epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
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
    p.set_defaults(func=run)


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
    from lbmsk.kinematics.ik import inverse_kinematics, motion_from_ik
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
    model = build_model(subject_from_args(args))
    markers = read_marker_file(args.marker_file, args.lab_axes)
    if args.time_range:
        markers = markers.between(*args.time_range)
        if markers.n_frames == 0:
            raise ArgumentError("--time-range", f"no frames of {args.marker_file} between {args.time_range[0]:g} "
                                f"and {args.time_range[1]:g} s")
    marker_map = read_marker_map(args.markers, model.skeleton, model.subject.height)
    result = inverse_kinematics(model, markers, marker_map, progress=progress_printer("inverse kinematics"))
    motion_from_ik(result)  # refuses gaps before anything is written
    _warn_other_subject(args.markers, model.subject, result)
    header = provenance_header(model, [("markers", args.marker_file), ("subject_markers", args.markers)])
    write_inverse_kinematics(result, args.output, errors, header)
    print(f"wrote {args.output} and {errors}: {result.time.size} frames, {result.time[0]:g} to {result.time[-1]:g} s; "
          f"marker RMS mean {1000 * result.marker_rms.mean():.1f} mm, worst frame {1000 * result.marker_rms.max():.1f} mm, "
          f"largest marker error {1000 * result.marker_max.max():.1f} mm")
    return EXIT_OK
