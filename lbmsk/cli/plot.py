"""``lbmsk plot``: figures of lbmsk's results (joint moments, powers, activations) against time
and % gait cycle, as PNGs and one self-contained HTML page (:mod:`lbmsk.report`)."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from lbmsk.cli._common import EXIT_OK, add_examples, add_load_check_arguments, check_outputs, load_checks_accepted
from lbmsk.conventions import GAIT_EVENT_MIN_DURATION_S as DEFAULT_MIN_DURATION_S
from lbmsk.conventions import GAIT_EVENT_THRESHOLD_N as DEFAULT_THRESHOLD_N
from lbmsk.errors import ArgumentError, OutputPathError

DESCRIPTION = """Plot lbmsk's results as PNGs and one self-contained HTML page (report.html, images inlined;
with one trial whose motion is known, the motion in 3D as lbmsk view draws it, when the view extra is installed).

INPUT is an ID table (lbmsk id -o X.sto), an lbmsk so output folder, a batch trial folder or a
batch output folder; several INPUTs are several trials. Figures: joint moments (N*m, and N*m/kg
when the body mass is known: from the header's subject or --mass), joint powers (moment x angular
velocity of the motion, W and W/kg), activations; against time and, where the ground reaction
forces give gait cycles, against % gait cycle (mean +- SD across cycles, and across trials).

Gait events: a foot is in contact where its vertical force is >= --threshold (default 20 N); a
contact or flight shorter than --min-duration (default 0.05 s) is noise. Heel strike: the first
contact sample; toe off: the first flight sample; a cycle runs heel strike to heel strike.
The motion and the force file default to those the ID (or SO) header records."""

EXAMPLES = (
    "lbmsk id data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml -o out/squat_id.sto",
    "lbmsk plot out/squat_id.sto -o out/squat_plots",
    "# needs the shared OpenSim data (opensim_gait2354_walk1, see the README's Tests): run in that folder",
    "lbmsk id subject01_walk1_ik.mot --loads subject01_walk1_grf.xml --profile opensim --source-model subject01_simbody.osim "
    "--sex male --age 25 --height 1.75 --mass 72.6 -o out/walk_id.sto",
    "lbmsk plot out/walk_id.sto --reference opensim_id_output.sto -o out/walk_plots",
)


def register(subparsers) -> None:
    p = subparsers.add_parser("plot", help="figures of lbmsk results (moments, powers, activations; %% gait cycle), PNG and HTML",
                              description=DESCRIPTION)
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT",
                   help="ID table, lbmsk so output folder, batch trial folder or batch output folder")
    p.add_argument("--so", type=Path, metavar="DIR", help="lbmsk so output folder whose activations go with the one ID table")
    p.add_argument("--motion", type=Path, metavar="FILE", help="motion for the joint powers (default: the header's motion_file)")
    loads = p.add_mutually_exclusive_group()
    loads.add_argument("--loads", type=Path, metavar="XML", help="OpenSim ExternalLoads file, for gait events")
    loads.add_argument("--grf", type=Path, metavar="FILE", help="force file, for gait events (see --grf-map)")
    p.add_argument("--grf-map", metavar="MAP", help="body=FORCE,POINT,TORQUE prefixes, ';'-separated, as for lbmsk id")
    p.add_argument("--reference", type=Path, metavar="ID.sto",
                   help="joint moments to overlay, lbmsk's or OpenSim's (subtalar_angle -> -ankle_eversion)")
    p.add_argument("--mass", type=float, metavar="KG", help="body mass for N*m/kg and W/kg (default: the header's subject)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD_N, metavar="N",
                   help=f"vertical force of foot contact (default {DEFAULT_THRESHOLD_N:g} N)")
    p.add_argument("--min-duration", type=float, default=DEFAULT_MIN_DURATION_S, metavar="S",
                   help=f"shortest contact or flight phase that counts (default {DEFAULT_MIN_DURATION_S:g} s)")
    add_load_check_arguments(p, lab_axes=False)
    p.add_argument("--no-recorded", action="store_true", help="do not use the motion and force files the headers record")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR",
                   help="folder of the PNGs and report.html (earlier lbmsk figures there are replaced)")
    add_examples(p, *EXAMPLES)
    p.set_defaults(func=run)


def _check_arguments(args: argparse.Namespace, n_trials: int, first_is_table: bool) -> None:
    if not math.isfinite(args.threshold) or not args.threshold > 0:
        raise ArgumentError("--threshold", f"must be > 0 N, got {args.threshold:g}")
    if not math.isfinite(args.min_duration) or not args.min_duration >= 0:
        raise ArgumentError("--min-duration", f"must be >= 0 s, got {args.min_duration:g}")
    if args.mass is not None and not args.mass > 0:
        raise ArgumentError("--mass", f"must be > 0 kg, got {args.mass:g}")
    if args.grf_map is not None and args.grf is None:
        raise ArgumentError("--grf-map", "needs --grf FILE")
    per_trial = [("--so", args.so), ("--motion", args.motion), ("--loads", args.loads), ("--grf", args.grf),
                 ("--reference", args.reference)]
    for flag, value in per_trial:
        if value is not None and n_trials > 1:
            raise ArgumentError(flag, f"belongs to one trial, but the inputs hold {n_trials} (each uses its recorded files)")
    if args.so is not None and not first_is_table:
        raise ArgumentError("--so", "goes with an ID table INPUT (a folder INPUT brings its own activations)")
    if args.output.exists() and not args.output.is_dir():
        raise ArgumentError("-o", f"{args.output}: exists and is not a folder")
    for folder in [p for p in args.inputs if p.is_dir()] + ([args.so] if args.so is not None else []):
        if args.output.is_dir() and os.path.samefile(args.output, folder):
            raise OutputPathError(f"{args.output}: is an input folder of this command; write the figures "
                                  "to another folder")


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.report.build 215 ms, lbmsk.report.inputs 19 ms, lbmsk.report.trial_data 213 ms
    from lbmsk.report.build import event_notes, figure_specs, render_report, report_title, write_report
    from lbmsk.report.inputs import discover
    from lbmsk.report.trial_data import load_trial

    found = discover(args.inputs)
    _check_arguments(args, len(found), found[0].so_dir is None and found[0].id_path is not None)
    explicit = [("input", p) for p in args.inputs if p.is_file()] + [
        ("so", args.so), ("motion", args.motion), ("loads", args.loads), ("grf", args.grf), ("reference", args.reference)]
    check_outputs([args.output / "report.html"], explicit)
    trials = [load_trial(t.name, t.id_path, args.so if args.so is not None else t.so_dir, motion=args.motion,
                         loads=args.loads, grf=args.grf, grf_map=args.grf_map, reference=args.reference,
                         mass_kg=args.mass, use_recorded=not args.no_recorded, threshold_n=args.threshold,
                         min_duration_s=args.min_duration, accept_loads=load_checks_accepted(args)) for t in found]
    specs = figure_specs(trials)
    outputs = [args.output / name for name, _ in specs] + [args.output / "report.html"]
    check_outputs(outputs, [item for trial in trials for item in trial.inputs] + explicit)
    figures = render_report(specs)
    notes = [note for trial in trials for note in event_notes(trial) + trial.notes]
    viewer = None
    if len(trials) == 1:  # the 3D view of the trial's motion (optional: a note says why it is absent)
        # deferred for start-up: lbmsk.report.embedded_view 40 ms
        from lbmsk.report.embedded_view import trial_viewer

        viewer, why_not = trial_viewer(trials[0])
        notes += [why_not] if why_not else []
    paths = write_report(args.output, figures, report_title(trials), notes, viewer)
    print(f"wrote {len(paths)} files to {args.output}: {len(figures)} figures of {len(trials)} trial(s) and report.html")
    for note in notes:
        print(f"  note: {note}")
    return EXIT_OK
