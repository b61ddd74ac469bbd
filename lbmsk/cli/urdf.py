"""``lbmsk urdf``: the subject's scaled skeleton as a URDF file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    add_examples,
    add_subject_arguments,
    check_output_suffix,
    check_outputs,
    subject_from_args,
    subject_inputs,
)
from lbmsk.cli.exit_codes import EXIT_PARTIAL_FAILURE


def register(subparsers) -> None:
    p = subparsers.add_parser("urdf", help="write the subject's scaled skeleton as a URDF file")
    add_subject_arguments(p)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.urdf",
                   help="an existing file is replaced only if lbmsk wrote it")
    p.add_argument("--check", action="store_true",
                   help="load the written file in yourdfpy and MuJoCo and compare its mass, mass matrix and gravity "
                        "torques with lbmsk's model (needs pip install 'lbmsk[urdf]'; exit 1 on a mismatch)")
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk urdf --subject data/examples/subject.toml -o out/subject.urdf',
                 'lbmsk urdf --sex female --age 30 --height 1.65 --mass 60 -o out/female.urdf')


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.model.multibody 207 ms, lbmsk.outputs.urdf 214 ms
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.urdf import write_urdf

    check_outputs([args.output], subject_inputs(args))
    check_output_suffix(args.output, (".urdf",))
    if args.check:
        # deferred for start-up: lbmsk.codegen.urdf_check 205 ms
        from lbmsk.codegen.urdf_check import require_checkers

        require_checkers()  # before any work: a missing extra writes nothing
    model = build_model(subject_from_args(args, uses_strength=False))
    path = write_urdf(model, args.output)
    print(f"wrote {path} ({model.nq} coordinates, {len(model.skeleton.landmarks)} landmarks, {model.total_mass:.2f} kg)")
    if args.check:
        # deferred for start-up: lbmsk.codegen.urdf_check 205 ms
        from lbmsk.codegen.urdf_check import check_urdf

        ok, lines = check_urdf(path, model)
        print("\n".join(lines))
        if not ok:
            print(f"lbmsk: {path} failed the check (see above)", file=sys.stderr)
            return EXIT_PARTIAL_FAILURE
    return EXIT_OK
