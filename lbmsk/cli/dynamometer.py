"""``lbmsk dynamometer SUBJECT [--dof KFE ...] -o DIR`` runs the isometric and isokinetic sweeps of
:mod:`lbmsk.experiments.dynamometer` and writes its CSV, PNG and summary files.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    add_examples,
    add_subject_arguments,
    check_outputs,
    directory_outputs,
    mtg_parameters_from_args,
    progress_printer,
    subject_from_args,
    subject_inputs,
)
from lbmsk.errors import ArgumentError


def register(subparsers) -> None:
    p = subparsers.add_parser("dynamometer", help="virtual dynamometer: isometric and isokinetic strength by forward simulation")
    add_subject_arguments(p)
    p.add_argument("--dof", action="append", metavar="DOF", help="DoF code (HFE HAA HIER KFE ADPF AEI AAA) or joint coordinate; "
                   "repeat or comma-separate (default all 7)")
    p.add_argument("--side", choices=["r", "l", "both"], default="r", help="limb(s) for DoF codes (default r)")
    p.add_argument("--direction", choices=["pos", "neg", "both"], default="both", help="MTG direction(s): pos (+), neg (-) or both")
    p.add_argument("--test", choices=["isometric", "isokinetic", "both"], default="both", help="which sweeps (default both)")
    p.add_argument("--angles", type=int, default=13, metavar="N", help="isometric angles over the ROM (default 13)")
    p.add_argument("--velocities", type=int, default=11, metavar="N", help="isokinetic velocities over ±|ωmax| (default 11)")
    p.add_argument("--stiffness", type=float, metavar="NM_PER_RAD", help="minimum servo stiffness (default 5e4 N·m/rad, at most 1e10)")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR",
                   help="folder (isometric.csv, isokinetic.csv, their PNGs and summary.json; earlier lbmsk outputs are "
                        "replaced, a file lbmsk did not write never)")
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk dynamometer --subject data/examples/subject.toml --dof KFE --test isometric -o out/dynamometer')


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.experiments.dynamometer 297 ms, lbmsk.model.multibody 248 ms
    # deferred for start-up: lbmsk.outputs.dynamometer 312 ms, lbmsk.report.dynamometer_figure 196 ms
    from lbmsk.experiments.dynamometer import FILES, MAX_SERVO_STIFFNESS, TESTS, Servo, resolve_coordinates, run_dynamometer
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.dynamometer import write_dynamometer_report
    from lbmsk.report.dynamometer_figure import dynamometer_pngs

    if args.angles < 1 or args.velocities < 1:
        raise ArgumentError("--angles and --velocities", "must be >= 1")
    dofs = [item for value in (args.dof or []) for item in value.split(",") if item.strip()] or None
    sides = ("r", "l") if args.side == "both" else (args.side,)
    coordinates = resolve_coordinates(dofs, sides)
    directions = {"pos": ("+",), "neg": ("-",), "both": ("+", "-")}[args.direction]
    tests = TESTS if args.test == "both" else (args.test,)
    if args.stiffness is not None and not (math.isfinite(args.stiffness) and 0.0 < args.stiffness <= MAX_SERVO_STIFFNESS):
        raise ArgumentError("--stiffness", f"must be > 0 and at most {MAX_SERVO_STIFFNESS:g} N*m/rad, got {args.stiffness:g}")
    servo = Servo() if args.stiffness is None else Servo(min_stiffness=args.stiffness)
    check_outputs(directory_outputs(args.output, FILES), [*subject_inputs(args), ("mtg-params", args.mtg_params)])
    subject = subject_from_args(args)
    model = build_model(subject)
    params = mtg_parameters_from_args(args, subject)
    report = run_dynamometer(model, params, coordinates, directions=directions, tests=tests, n_angles=args.angles,
                             n_velocities=args.velocities, servo=servo,
                             progress=progress_printer("dynamometer", "sweeps", percent=False))
    paths = write_dynamometer_report(report, args.output, dynamometer_pngs(report, subject.describe()))
    summary = report.summary()
    print(f"wrote {len(paths)} files to {args.output}: {len(report.sweeps)} sweeps of {', '.join(coordinates)}; "
          f"max deviation from the direct MTG evaluation {summary['worst_error_pct']:.3g} % of the sweep's peak")
    return EXIT_OK
