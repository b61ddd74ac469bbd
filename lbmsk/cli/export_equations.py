"""``lbmsk export-equations``: a subject's equations of motion as CasADi functions and C code."""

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


def register(subparsers) -> None:
    p = subparsers.add_parser("export-equations",
                              help="write the subject's M(q), F(q, qd), inverse dynamics and MTG torque as CasADi functions and C code")
    add_subject_arguments(p)
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides (see lbmsk.muscle.overrides.load_overrides)")
    p.add_argument("--no-c", action="store_true", help="serialised CasADi functions and the manifest only (no C code)")
    p.add_argument("--compile", action="store_true", help="also build liblbmsk_equations.so with the system C compiler")
    p.add_argument("--cc", metavar="COMPILER", help="C compiler for --compile (default $CC, else cc/gcc/clang)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="output folder (created if needed; files lbmsk exported there earlier are "
                   "replaced, a file lbmsk did not write never)")
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk export-equations --subject data/examples/subject.toml --no-c -o out/equations')


def output_names() -> list[str]:
    # deferred for start-up: lbmsk.codegen.export 199 ms, lbmsk.codegen.symbolic 175 ms
    from lbmsk.codegen.export import C_BASENAME, LIBRARY_NAME
    from lbmsk.codegen.symbolic import FUNCTION_SPECS

    return [f"{spec.name}.casadi" for spec in FUNCTION_SPECS] + [f"{C_BASENAME}.{ext}" for ext in ("c", "h", "json")] + [LIBRARY_NAME]


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.codegen.export 199 ms, lbmsk.codegen.symbolic 175 ms
    from lbmsk.codegen.export import export_equations
    from lbmsk.codegen.symbolic import require_casadi, symbolic_model

    require_casadi()  # the one-line "install lbmsk[symbolic]" error before any other work
    check_outputs(directory_outputs(args.output, output_names()), [*subject_inputs(args), ("mtg-params", args.mtg_params)])
    subject = subject_from_args(args)
    model = symbolic_model(subject, mtg_parameters_from_args(args, subject))
    result = export_equations(model, args.output, c_code=not args.no_c, compile=args.compile, compiler=args.cc)
    names = ", ".join(f.name() for f in model.functions)
    print(f"wrote {len(result.files)} files to {result.directory}: {names}"
          + ("" if args.no_c else " (CasADi functions, C code and header)")
          + (f"; compiled {result.library.name}" if result.library else ""))
    return EXIT_OK
