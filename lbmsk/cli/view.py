"""``lbmsk view``: the motion in the browser, as one self-contained HTML file (meshcat's 3D viewer)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lbmsk.cli._common import EXIT_OK, add_examples, check_output_suffix, check_outputs
from lbmsk.conventions import GAIT_EVENT_MIN_DURATION_S, GAIT_EVENT_THRESHOLD_N
from lbmsk.errors import ArgumentError

DESCRIPTION = """Write one HTML file that plays MOTION in 3D, offline (no request leaves the file): the
subject's segments (the URDF's shapes; the upper body when the subject has one, posed by the motion's
lumbar angles when it has them), the markers of --markers with their model counterparts, the ground
reactions at the centre of pressure (--loads/--grf, read as lbmsk id reads them), a second skeleton for
--reference; play, pause, scrub, speed, front/side/top cameras, the time and % gait cycle (heel strike
to heel strike, vertical force >= 20 N for >= 0.05 s, as lbmsk plot finds them).

MOTION is a motion file (.mot/.sto/.csv) or an lbmsk track or ik output folder, whose files and headers
give the motion, the subject, the force file, the markers and the tracked reference. SUBJECT is a subject
file (or a subject marker file of lbmsk calibrate); without it, the subject an lbmsk output header records.
An OpenSim gait trial: lbmsk view subject01_walk1_ik.mot subject.toml --profile opensim --source-model
subject01_simbody.osim --loads subject01_walk1_grf.xml --markers subject01_walk1.trc -o walk.html
(the track folder of the second example below is what lbmsk track's own example writes).

Needs the view extra: pip install 'lbmsk[view]' (meshcat's viewer, inlined into the file)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("view", help="the motion in 3D in the browser: one self-contained HTML file (meshcat)",
                              description=DESCRIPTION)
    p.add_argument("motion", type=Path, metavar="MOTION", help="motion file, or an lbmsk track / ik output folder")
    p.add_argument("subject", type=Path, nargs="?", metavar="SUBJECT",
                   help="subject file (default: the subject the motion's lbmsk header records)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.html",
                   help="the page; an existing file is replaced only if lbmsk wrote it")
    loads = p.add_mutually_exclusive_group()
    loads.add_argument("--loads", type=Path, metavar="XML", help="OpenSim ExternalLoads file (with its force data file)")
    loads.add_argument("--grf", type=Path, metavar="FILE", help="force file applied without XML (see --grf-map)")
    p.add_argument("--grf-map", metavar="MAP", help="body=FORCE,POINT,TORQUE prefixes, ';'-separated, as for lbmsk id")
    p.add_argument("--markers", type=Path, metavar="TRC", help="measured markers (.trc/.c3d) to draw beside the skeleton")
    p.add_argument("--marker-map", metavar="MAP", help="where the markers sit on the model: a subject marker file of lbmsk "
                   "calibrate, a marker map, or 'gait2354'/'plug_in_gait' (default: the shipped map sharing most names)")
    p.add_argument("--marker-units", choices=("mm", "cm", "m"), help="units of a .trc, overriding its header's Units")
    p.add_argument("--lab-axes", metavar="AXES", help="lab frame of the markers and of .c3d force plates, as for lbmsk id")
    p.add_argument("--reference", type=Path, metavar="OTHER.mot", help="a second motion drawn as a translucent skeleton")
    p.add_argument("--profile", choices=["none", "opensim"], default="none",
                   help="'opensim': map OpenSim gait-model coordinates and re-reference the pelvis (for MOTION and "
                   "--reference files without lbmsk's own coordinate names)")
    p.add_argument("--source-model", type=Path, metavar="OSIM", help="OpenSim model of such a motion, mapping its coordinates")
    p.add_argument("--units", choices=["deg", "rad"], help="angle unit when the file does not say")
    p.add_argument("--missing", choices=["error", "zero"], default="error", help="what to do with absent coordinates")
    p.add_argument("--no-recorded", action="store_true", help="do not use the files an lbmsk header or folder records")
    p.add_argument("--title", help="the page's title (default: the motion and subject)")
    p.set_defaults(func=run)
    add_examples(p, "lbmsk view data/examples/squat.mot data/examples/subject.toml --loads data/examples/squat_loads.xml -o out/squat.html",
                 "# an ik (or track) output: the motion, subject and markers come from its headers",
                 "lbmsk calibrate data/examples/squat_static.trc --subject data/examples/subject.toml --markers gait2354 "
                 "-o out/subject_markers.toml",
                 "lbmsk ik data/examples/squat.trc --subject out/subject_markers.toml --markers out/subject_markers.toml "
                 "-o out/squat_ik.mot",
                 "lbmsk view out/squat_ik.mot -o out/squat_ik.html")


def _marker_map(found, markers, model):
    """(marker name, segment, position m) of the markers the model places, and a note."""
    # deferred for start-up: lbmsk.kinematics.marker_map 218 ms
    from lbmsk.kinematics.marker_map import SHIPPED_MAPS, read_marker_map

    if found.marker_map is not None:
        chosen = read_marker_map(found.marker_map, model.skeleton, model.subject.height, check_subject=False,
                                 sex=model.subject.sex)
    else:
        candidates = [read_marker_map(name, model.skeleton, model.subject.height, sex=model.subject.sex) for name in SHIPPED_MAPS]
        chosen = max(candidates, key=lambda m: len(set(m.names) & set(markers.labels)))
        if not set(chosen.names) & set(markers.labels):
            return [], f"no shipped marker map names the markers of {found.markers}: no model markers (give --marker-map)"
    placed = [(spec.name, spec.segment, spec.position) for spec in chosen.placed().markers if spec.name in markers.labels]
    where = chosen.source.name if chosen.source is not None else "marker map"
    return placed, f"model markers: {len(placed)} of {len(markers.labels)} placed by {where}"


def _mapping_options(path: Path, args: argparse.Namespace) -> dict:
    """How to read MOTION or --reference: a file with lbmsk's own 20 coordinate names is lbmsk's
    (written by ik, track, simulate); any other goes through --profile / --source-model / --missing."""
    # deferred for start-up: lbmsk.io.storage_reader 12 ms, lbmsk.model.coordinates 0 ms
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.model.coordinates import COORDINATE_NAMES

    in_degrees = None if args.units is None else args.units == "deg"
    if set(COORDINATE_NAMES) <= set(read_storage(path).column_names):
        return {"profile": "none", "in_degrees": in_degrees}
    return {"profile": args.profile, "source_model": args.source_model, "missing": args.missing, "in_degrees": in_degrees}


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.io.external_loads 169 ms, lbmsk.io.markers 186 ms, lbmsk.io.motion 198 ms
    # deferred for start-up: lbmsk.model.multibody 238 ms, lbmsk.outputs.provenance 254 ms, lbmsk.report.gait_events 2 ms
    # deferred for start-up: lbmsk.report.scene 30 ms, lbmsk.report.view_inputs 5 ms, lbmsk.report.viewer_html 3 ms
    from lbmsk.io.external_loads import external_loads_from_files
    from lbmsk.io.markers import read_marker_file
    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.provenance import provenance_header
    from lbmsk.report.gait_events import gait_events_from_loads
    from lbmsk.report.scene import build_scene
    from lbmsk.report.view_inputs import view_inputs, view_subject
    from lbmsk.report.viewer_html import require_viewer, viewer_page, write_viewer

    check_output_suffix(args.output, (".html", ".htm"))
    if args.grf_map is not None and args.grf is None:
        raise ArgumentError("--grf-map", "needs --grf FILE")
    bundle = require_viewer()  # before any work: a missing extra says how to install it
    found = view_inputs(args.motion, args.subject, loads=args.loads, grf=args.grf, markers=args.markers,
                        marker_map=Path(args.marker_map) if args.marker_map and Path(args.marker_map).exists() else args.marker_map,
                        reference=args.reference, use_recorded=not args.no_recorded)
    # deferred for start-up: lbmsk.io.output_paths 2 ms
    from lbmsk.io.output_paths import loads_inputs

    check_outputs([args.output], [*found.files(), *loads_inputs(found.loads), ("source model", args.source_model)])
    subject = view_subject(found)
    model = build_model(subject)
    motion = read_motion(found.motion, model, **_mapping_options(found.motion, args))
    forces = external_loads_from_files(found.loads, found.grf, args.grf_map, args.lab_axes) if (found.loads or found.grf) else None
    markers = placed = None
    notes = list(found.notes)
    if found.markers is not None:
        markers = read_marker_file(found.markers, args.lab_axes, args.marker_units)
        placed, note = _marker_map(found, markers, model)
        notes.append(note)
    reference = None
    if found.reference is not None:
        reference = read_motion(found.reference, model, **_mapping_options(found.reference, args))
    events = gait_events_from_loads(forces, GAIT_EVENT_THRESHOLD_N, GAIT_EVENT_MIN_DURATION_S) if forces else None
    title = args.title or f"lbmsk view: {found.motion.name}"
    scene = build_scene(model, motion, title=title, subtitle=subject.describe(), forces=forces, markers=markers, placed_markers=placed or (),
                        reference=reference, reference_name=found.reference.name if found.reference else "", events=events)
    scene.notes = [*notes, *motion.notes, *scene.notes]
    if getattr(motion, "lumbar", None) is None and subject.upper_body:
        scene.notes.append("the motion has no lumbar angles: the upper body stays as the pelvis holds it")
    header = provenance_header(model, found.files(), profile=args.profile)
    write_viewer(args.output, viewer_page(scene, bundle, header))
    size_mb = args.output.stat().st_size / 1e6
    print(f"wrote {args.output}: {motion.n_frames} frames, {motion.time[0]:g} to {motion.time[-1]:g} s, {size_mb:.1f} MB "
          "(open it in a browser; it needs no network)")
    for note in scene.notes:
        print(f"  note: {note}")
    return EXIT_OK
