"""``lbmsk calibrate``: register a marker map on a static trial (the subject marker file for ``lbmsk ik``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lbmsk._version import __version__
from lbmsk.cli._common import EXIT_OK, add_subject_arguments, check_outputs, subject_from_args, subject_inputs
from lbmsk.conventions import LAB_AXES_HELP
from lbmsk.errors import ArgumentError, OutputPathError

EXAMPLES = """examples:
  lbmsk calibrate static.trc --subject subject.toml --markers gait2354 -o subject_markers.toml
  lbmsk calibrate static.c3d --sex female --age 30 --height 1.65 --mass 60 --markers plug_in_gait \\
      --estimate-height --lab-axes y,z,x -o subject_markers.toml
  lbmsk calibrate static.trc --subject subject.toml --markers my_lab_map.toml -o subject_markers.toml
marker maps: the shipped 'gait2354' and 'plug_in_gait', or a TOML file (format: data/markers/README.md)"""


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="register a marker map on a static trial (subject marker file)",
                              description="Solve the static pose from the anatomical markers (Table 2 landmarks) "
                              "and a-priori placed ones, place the technical markers in their segments, report "
                              "each marker's residual.", epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("static", type=Path, metavar="STATIC", help="static trial: .trc or .c3d")
    add_subject_arguments(p)
    p.add_argument("--markers", required=True, metavar="MAP", help="marker map: gait2354, plug_in_gait or a TOML file")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="SUBJECT_MARKERS.toml",
                   help="subject marker file (an existing one is replaced only if lbmsk wrote it)")
    p.add_argument("--estimate-height", action="store_true",
                   help="estimate the height from the static trial and warn when it contradicts the subject's")
    p.add_argument("--keep-landmarks", action="store_true",
                   help="keep anatomical markers at the model's landmarks for IK (default: place them as measured)")
    p.add_argument("--lab-axes", metavar="SPEC", help=f"lab frame of the marker file: {LAB_AXES_HELP}")
    p.set_defaults(func=run)


TOML_STAMP = "# lbmsk_version="


def check_toml_output(path: Path) -> None:
    if path.suffix.lower() != ".toml":
        raise ArgumentError("-o", f"{path}: output must end in .toml")
    if path.is_dir():
        raise OutputPathError(f"{path}: is a folder, cannot write an output file there")
    if path.exists():
        with open(path, encoding="utf-8", errors="replace") as stream:
            if not stream.readline().startswith(TOML_STAMP):
                raise OutputPathError(f"{path}: exists and was not written by lbmsk; move it away or choose another output")


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.io.atomic 18 ms, lbmsk.io.markers 161 ms, lbmsk.io.result_origin 1 ms, lbmsk.kinematics.calibrate 273 ms
    # deferred for start-up: lbmsk.kinematics.marker_map 183 ms, lbmsk.model.multibody 250 ms
    from lbmsk.io.atomic import atomic_write_text
    from lbmsk.io.markers import read_marker_file
    from lbmsk.io.result_origin import SUBJECT_KEY, subject_sha256
    from lbmsk.kinematics.calibrate import calibrate
    from lbmsk.kinematics.marker_map import marker_map_toml, read_marker_map
    from lbmsk.model.multibody import build_model

    map_path = Path(args.markers)
    check_toml_output(args.output)
    check_outputs([args.output], [("static", args.static), ("marker map", map_path), *subject_inputs(args)],
                  replace_own_only=False)
    model = build_model(subject_from_args(args))
    static = read_marker_file(args.static, args.lab_axes)
    marker_map = read_marker_map(args.markers, model.skeleton, model.subject.height)
    result = calibrate(model, static, marker_map, estimate_height=args.estimate_height,
                       register_landmarks=not args.keep_landmarks)
    comments = [f"lbmsk_version={__version__}", f"subject marker file from static trial {args.static}",
                f"marker map {marker_map.source}", f"subject {model.subject.describe()}",
                f"{SUBJECT_KEY}={subject_sha256(model.subject)}",
                f"static pose RMS residual {1000 * result.pose_rms:.1f} mm"]
    if result.height_estimate is not None:
        comments.append(f"height estimated from the static trial: {result.height_estimate:.3f} m")
    atomic_write_text(args.output, marker_map_toml(result.marker_map, comments))
    print(f"wrote {args.output}: {len(result.marker_map.markers)} markers; static pose RMS residual "
          f"{1000 * result.pose_rms:.1f} mm")
    for r in result.residuals:
        what = "movement in the static trial" if r.kind == "technical" else "distance at the static pose"
        print(f"  {r.name:<16} {r.kind:<9} {r.segment:<8} {1000 * r.residual:6.1f} mm  ({what})")
    if result.height_estimate is not None:
        print(f"  height from the markers: {result.height_estimate:.3f} m (subject: {model.subject.height:g} m)")
    return EXIT_OK
