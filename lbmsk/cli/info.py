"""``lbmsk info``: the subject's segments and coordinates (prints only)."""

from __future__ import annotations

import argparse

from lbmsk.cli._common import EXIT_OK, add_examples, add_subject_arguments, subject_from_args


def register(subparsers) -> None:
    p = subparsers.add_parser("info", help="print the subject's segments and coordinates")
    add_subject_arguments(p)
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk info --subject data/examples/subject.toml',
                 'lbmsk info --sex male --age 25 --height 1.80 --mass 80 --upper-body')


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.model.info 177 ms
    from lbmsk.model.info import model_info_text, model_summary

    print(model_info_text(model_summary(subject_from_args(args, uses_strength=False))), end="")
    return EXIT_OK
