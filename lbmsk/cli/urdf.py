"""``lbmsk urdf``: the subject's scaled skeleton as a URDF file."""

from __future__ import annotations

import argparse
from pathlib import Path

from lbmsk.cli._common import (EXIT_OK, add_examples, add_subject_arguments, check_output_suffix, check_outputs, subject_from_args,
                               subject_inputs)


def register(subparsers) -> None:
    p = subparsers.add_parser("urdf", help="write the subject's scaled skeleton as a URDF file")
    add_subject_arguments(p)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.urdf",
                   help="an existing file is replaced only if lbmsk wrote it")
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk urdf --subject data/examples/subject.toml -o out/subject.urdf',
                 'lbmsk urdf --sex female --age 30 --height 1.65 --mass 60 -o out/female.urdf')


def run(args: argparse.Namespace) -> int:
    from lbmsk.model.multibody import build_model
    from lbmsk.model.urdf import write_urdf

    check_outputs([args.output], subject_inputs(args))
    check_output_suffix(args.output, (".urdf",))
    model = build_model(subject_from_args(args, uses_strength=False))
    path = write_urdf(model, args.output)
    print(f"wrote {path} ({model.nq} coordinates, {len(model.skeleton.landmarks)} landmarks, {model.total_mass:.2f} kg)")
    return EXIT_OK
