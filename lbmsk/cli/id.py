"""``lbmsk id``: inverse dynamics of a motion file (with ground reaction forces)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    add_examples,
    add_motion_arguments,
    add_subject_arguments,
    add_trunk_inertia_argument,
    check_output_suffix,
    check_outputs,
    motion_inputs,
    overruled_options,
    run_inverse_dynamics_from_args,
    subject_from_args,
    subject_inputs,
)

OUTPUT_SUFFIXES = (".sto", ".mot", ".csv")


def register(subparsers) -> None:
    p = subparsers.add_parser("id", help="inverse dynamics of a motion file (with ground reaction forces)")
    add_motion_arguments(p)
    add_subject_arguments(p)
    add_trunk_inertia_argument(p)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.sto",
                   help=".sto/.mot (Storage v1) or .csv; an existing file is replaced only if lbmsk wrote it")
    p.set_defaults(func=run)
    add_examples(p, 'lbmsk id data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml -o out/squat_id.sto',
                 'lbmsk id data/examples/squat.mot --grf data/examples/squat_grf.mot --subject data/examples/subject.toml --lowpass 8 -o out/squat_id.csv')


def run(args: argparse.Namespace) -> int:
    import numpy as np

    # deferred for start-up: lbmsk.model.multibody 238 ms, lbmsk.outputs.inverse_dynamics 282 ms
    # deferred for start-up: lbmsk.outputs.provenance 254 ms, lbmsk.dynamics.residual_report 1 ms
    # deferred for start-up: lbmsk.dynamics.trunk 1 ms
    from lbmsk.dynamics.residual_report import residual_figures, residual_line
    from lbmsk.dynamics.trunk import lumbar_line, lumbar_moment_figures
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.inverse_dynamics import write_inverse_dynamics
    from lbmsk.outputs.provenance import provenance_header

    check_output_suffix(args.output, OUTPUT_SUFFIXES)
    check_outputs([args.output], [*motion_inputs(args), *subject_inputs(args)])
    model = build_model(subject_from_args(args, uses_strength=False))
    result, inputs = run_inverse_dynamics_from_args(args, model)
    header = provenance_header(model, inputs, profile=args.profile, overruled=overruled_options(args))
    write_inverse_dynamics(result, args.output, header)
    residual = np.abs(result.pelvis_residuals)
    print(f"wrote {args.output}: {result.time.size} frames, {result.time[0]:g} to {result.time[-1]:g} s; "
          f"max pelvis residual {residual[:, :3].max():.1f} N, {residual[:, 3:].max():.1f} N*m")
    print(f"  {residual_line(residual_figures(result.pelvis_residuals, model))}")
    if result.lumbar_moments is not None:
        print(f"  {lumbar_line(lumbar_moment_figures(result.lumbar_moments))} (lumbar angles: {result.lumbar_origin})")
    for note in result.notes:
        print(f"  note: {note}")
    return EXIT_OK
