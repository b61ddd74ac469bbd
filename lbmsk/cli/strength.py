"""``lbmsk strength``: peak torques and strength curves of the 28 MTGs (CSV and PNG)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    add_examples,
    add_subject_arguments,
    check_outputs,
    directory_outputs,
    mtg_parameters_from_args,
    subject_from_args,
    subject_inputs,
)

FILES = ("peak_torques.csv", "isometric.csv", "isokinetic.csv", "isometric.png", "isokinetic.png")


def register(subparsers) -> None:
    p = subparsers.add_parser("strength", help="peak torques and strength curves of the 28 MTGs (CSV and PNG)")
    add_subject_arguments(p)
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides (see lbmsk.muscle.overrides.load_overrides)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                   help=f"folder ({', '.join(FILES)}; earlier lbmsk outputs are replaced, a file lbmsk did not write never)")
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk strength --subject data/examples/subject.toml -o out/strength')


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.experiments.strength 163 ms, lbmsk.outputs.strength 172 ms
    from lbmsk.experiments.strength import strength_curves
    from lbmsk.outputs.strength import write_strength_report

    check_outputs(directory_outputs(args.output, FILES), [*subject_inputs(args), ("mtg-params", args.mtg_params)])
    subject = subject_from_args(args)
    curves = strength_curves(subject, params=mtg_parameters_from_args(args, subject))
    paths = write_strength_report(curves, subject, args.output)
    print(f"wrote {len(paths)} files to {args.output}: {', '.join(p.name for p in paths)}")
    return EXIT_OK
