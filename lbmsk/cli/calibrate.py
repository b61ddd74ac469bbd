"""``lbmsk calibrate``: register a marker map on a static trial (the subject marker file for ``lbmsk ik``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lbmsk._version import __version__
from lbmsk.cli._common import EXIT_OK, add_examples, add_subject_arguments, check_outputs, subject_from_args, subject_inputs
from lbmsk.conventions import LAB_AXES_HELP
from lbmsk.errors import ArgumentError

NOTES = """Marker maps: the shipped 'gait2354' and 'plug_in_gait', or a TOML file (format: data/markers/README.md).
Several static trials are registered one by one and averaged. A .c3d static trial from a Z-up lab needs
--lab-axes y,z,x (or whatever its axes are).

The output is also a subject file: its [subject] table is the subject the markers are registered on (with
[subject.segment_scale] after --scale-segments); give it as --subject to ik, id and the other commands (ik
refuses a subject whose segments differ from it)."""

EXAMPLES = (
    "lbmsk calibrate data/examples/squat_static.trc --subject data/examples/subject.toml --markers gait2354 -o out/subject_markers.toml",
    "lbmsk calibrate data/examples/squat_static.trc --subject data/examples/subject.toml --markers gait2354 --scale-segments "
    "--scale-only pelvis,thigh,leg -o out/subject_markers_scaled.toml",
    "lbmsk calibrate data/examples/squat_static.trc --sex male --age 24 --height 1.80 --mass 78 --upper-body "
    "--markers data/markers/gait2354.toml --estimate-height -o out/subject_markers_flags.toml",
    "lbmsk ik data/examples/squat.trc --subject out/subject_markers.toml --markers out/subject_markers.toml -o out/squat_ik.mot",
)


def register(subparsers) -> None:
    p = subparsers.add_parser("calibrate", help="register a marker map on a static trial (subject marker file)",
                              description="Solve the static pose from the anatomical markers (Table 2 landmarks) "
                              "and a-priori placed ones, place the technical markers in their segments, report "
                              "each marker's residual. With torso markers, also the static lumbar angles (written "
                              "to the output's [lumbar] table: commands given the output as --subject, or as "
                              "--markers for a .trc/.c3d motion, hold the trunk there when the motion has no "
                              "lumbar angles).", epilog=NOTES)
    p.add_argument("static", type=Path, nargs="+", metavar="STATIC",
                   help="static trial(s): .trc or .c3d; several are registered one by one and averaged, and each "
                   "marker's movement between them is reported")
    add_subject_arguments(p)
    p.add_argument("--markers", required=True, metavar="MAP", help="marker map: gait2354, plug_in_gait or a TOML file")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="SUBJECT_MARKERS.toml",
                   help="subject marker file (an existing one is replaced only if lbmsk wrote it)")
    p.add_argument("--estimate-height", action="store_true",
                   help="estimate the height from the static trial and warn when it is more than 3 %% from the subject's")
    p.add_argument("--scale-segments", action="store_true",
                   help="scale pelvis, thighs, legs and feet from the static trial (ASIS distance, hip joint centre to "
                   "knee epicondyles, knee to malleoli, heel to toe tip), keeping the paper's masses; the factors go "
                   "into the output's [subject.segment_scale] table (segments without their markers stay height-scaled)")
    p.add_argument("--scale-only", metavar="SEGMENTS",
                   help="with --scale-segments: only these, comma-separated (e.g. pelvis,thigh,leg; thigh = both sides); "
                   "the others stay height-scaled")
    p.add_argument("--keep-landmarks", action="store_true",
                   help="keep anatomical markers at the model's landmarks for IK (default: place them as measured)")
    p.add_argument("--lab-axes", metavar="SPEC", help=f"lab frame of the marker file: {LAB_AXES_HELP}")
    p.add_argument("--marker-units", choices=("mm", "cm", "m"),
                   help="units of a .trc static trial, overriding its header's Units")
    add_examples(p, *EXAMPLES)
    p.set_defaults(func=run)


def check_toml_output(path: Path) -> None:
    """The output is a .toml file; whether an existing one may be replaced is the rule every command
    follows (lbmsk.io.output_paths.check_replaceable: lbmsk's own, by its first line, never a user's)."""
    if path.suffix.lower() != ".toml":
        raise ArgumentError("-o", f"{path}: output must end in .toml")


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.io.atomic 18 ms, lbmsk.io.markers 161 ms, lbmsk.io.output_paths 2 ms, lbmsk.io.result_origin 1 ms
    # deferred for start-up: lbmsk.kinematics.calibrate 273 ms
    # deferred for start-up: lbmsk.kinematics.marker_map 183 ms, lbmsk.model.multibody 250 ms
    from lbmsk.io.atomic import atomic_write_text
    from lbmsk.io.markers import read_marker_file
    from lbmsk.io.output_paths import TOML_STAMP
    from lbmsk.io.result_origin import SUBJECT_KEY, subject_sha256
    from lbmsk.kinematics.calibrate import calibrate, selected_segments
    from lbmsk.kinematics.marker_map import marker_map_toml, read_marker_map
    from lbmsk.model.multibody import build_model

    map_path = Path(args.markers)
    segments = _segments(args.scale_segments, args.scale_only)
    if not isinstance(segments, bool):
        selected_segments(segments)  # an unknown name is refused before any work
    check_toml_output(args.output)
    statics = list(args.static)
    check_outputs([args.output], [*((f"static {k + 1}" if len(statics) > 1 else "static", path)
                                    for k, path in enumerate(statics)), ("marker map", map_path),
                                  *subject_inputs(args)])
    model = build_model(subject_from_args(args))
    trials = [read_marker_file(path, args.lab_axes, args.marker_units) for path in statics]
    # the map is a prior here: a subject marker file of another geometry may seed a new calibration
    marker_map = read_marker_map(args.markers, model.skeleton, model.subject.height, check_subject=False,
                                 sex=model.subject.sex)
    result = calibrate(model, trials, marker_map, estimate_height=args.estimate_height,
                       register_landmarks=not args.keep_landmarks, scale_segments=segments)
    subject = result.subject or model.subject
    sources = ", ".join(str(path) for path in statics)
    comments = [f"{TOML_STAMP.removeprefix('# ')}{__version__}",
                f"subject marker file from static trial{'s' if len(statics) > 1 else ''} {sources}"
                + (" (marker places averaged)" if len(statics) > 1 else ""),
                f"marker map {marker_map.source}", f"subject {subject.describe()}",
                f"{SUBJECT_KEY}={subject_sha256(subject)}",
                f"static pose RMS residual {1000 * result.pose_rms:.1f} mm"]
    if args.marker_units is not None:
        comments.append(f"marker units {args.marker_units} (--marker-units, overriding the TRC header)")
    if result.height_estimate is not None:
        comments.append(f"height estimated from the static trial: {result.height_estimate:.3f} m "
                        f"(given {model.subject.height:g} m, {100 * (result.height_estimate / model.subject.height - 1):+.1f} %)")
    trunk_lines = _trunk_lines(result)
    comments += trunk_lines
    scale_lines = _scale_lines(result.segment_scales)
    movement_lines = _movement_lines(result.movement)
    comments += scale_lines + movement_lines
    atomic_write_text(args.output, marker_map_toml(result.marker_map, comments, subject))
    print(f"wrote {args.output}: {len(result.marker_map.markers)} markers; static pose RMS residual "
          f"{1000 * result.pose_rms:.1f} mm" + (f" (mean of {result.trials} trials)" if result.trials > 1 else ""))
    for r in result.residuals:
        what = "movement in the static trial" if r.kind == "technical" else "distance at the static pose"
        print(f"  {r.name:<16} {r.kind:<9} {r.segment:<8} {1000 * r.residual:6.1f} mm  ({what})")
    if result.height_estimate is not None:
        print(f"  height from the markers: {result.height_estimate:.3f} m (subject: {model.subject.height:g} m, "
              f"{100 * (result.height_estimate / model.subject.height - 1):+.1f} %)")
    for line in trunk_lines + scale_lines + movement_lines:
        print(f"  {line}")
    if result.segment_scales:
        print(f"  the scaled subject is {args.output}'s [subject] table: give --subject {args.output} to ik, id, ...")
    return EXIT_OK


def _segments(scale: bool, only: str | None) -> bool | list[str]:
    if only is None:
        return scale
    if not scale:
        raise ArgumentError("--scale-only", "needs --scale-segments")
    names = [name.strip() for name in only.split(",") if name.strip()]
    if not names:
        raise ArgumentError("--scale-only", f"'{only}' names no segment (e.g. pelvis,thigh,leg)")
    return names


def _trunk_lines(result) -> list[str]:
    """The static lumbar angles (what later commands hold the trunk at) and how they were solved."""
    # deferred for start-up: lbmsk.model.lumbar 0 ms
    import math

    from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES

    lines = [result.trunk_note] if result.trunk_note else []
    if result.lumbar_static is not None:
        angles = ", ".join(f"{name} {math.degrees(float(a)):.2f}" for name, a in zip(LUMBAR_COORDINATE_NAMES, result.lumbar_static))
        lines.append(f"static lumbar angles (deg): {angles}; torso pose RMS residual "
                     f"{1000 * (result.trunk_pose_rms or 0.0):.1f} mm")
    return lines


def _scale_lines(scales) -> list[str]:
    if not scales:
        return []
    lines = ["segment scale factors (static trial / height-scaled model):"]
    for s in scales:
        if s.factor is None:
            lines.append(f"  {s.segment:<8} not scaled (kept height-scaled): {s.reason}")
        else:
            lines.append(f"  {s.segment:<8} {s.factor:.4f}  {s.definition}: {1000 * s.measured:.1f} mm measured, "
                         f"{1000 * s.model:.1f} mm at the height")
    return lines


def _movement_lines(movement) -> list[str]:
    if not movement:
        return []
    trials = len(movement[0].movement) + 1
    lines = [f"marker movement between the {trials} static trials (in the marker's segment frame, from trial 1), mm:"]
    for m in sorted(movement, key=lambda m: -m.largest):
        lines.append(f"  {m.name:<16} {m.segment:<8} " + " ".join(f"{1000 * d:6.1f}" for d in m.movement))
    return lines
