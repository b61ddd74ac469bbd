"""``lbmsk batch``: many trials in one command (see :mod:`lbmsk.batch`).

Earlier results in OUTDIR are replaced only with ``--resume`` (complete trials kept) or
``--overwrite`` (every trial recomputed), and then only lbmsk's own files: a file or folder that
lbmsk did not write, at a trial's path, at OUTDIR/summary.csv or OUTDIR/.staging, stops the batch
before any work (exit 2), as does an output that is one of the inputs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from lbmsk.cli._common import add_examples, add_load_check_arguments, add_renamed_option, add_subject_arguments
from lbmsk.cli.exit_codes import EXIT_INTERRUPTED, EXIT_OK, EXIT_PARTIAL_FAILURE
from lbmsk.conventions import SO_SOLVERS
from lbmsk.errors import ArgumentError

_MANIFEST_SUFFIXES = (".csv", ".toml")
_SHOWN_FAILURES = 5


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "batch", help="inverse dynamics (and static optimisation) of many trials: a manifest or a glob of motion files",
        description="Run every trial of MANIFEST (a CSV or TOML file, one row per trial) or of a glob of motion "
                    "files, in parallel, into OUTDIR/<trial>/, with OUTDIR/summary.csv listing each trial's status. "
                    "The options below fill what the manifest leaves empty. Exit code 0: every trial ran; 1: some "
                    "failed (see the summary); 2: bad input (or OUTDIR holds files lbmsk did not write where it would write); "
                    "130: interrupted (run again with --resume).")
    p.epilog = ("On a cluster: pip install 'lbmsk[cluster]' on every machine; 'dask scheduler --port 8786' on one, "
                "'dask worker tcp://HOST:8786 --nworkers N --nthreads 1' on each compute machine, then "
                "'lbmsk batch MANIFEST -o OUTDIR --scheduler tcp://HOST:8786'. The manifest's files and OUTDIR must be "
                "on a file system that every machine sees at the same paths.")
    p.add_argument("manifest", nargs="+", metavar="MANIFEST",
                   help="a .csv or .toml manifest, or motion files / a quoted glob ('trials/*_ik.mot') with one subject")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR",
                   help="folder of one sub-folder per trial and summary.csv (created if absent)")
    p.add_argument("--steps", default="id", metavar="STEPS", help="'id' (default) or 'id,so'")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the number of cores; 0: in this process)")
    engine.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="run on a Dask distributed cluster (pip install 'lbmsk[cluster]'; shared file system)")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="skip trials whose outputs are complete and match the inputs; recompute the others")
    again.add_argument("--overwrite", action="store_true",
                       help="recompute every trial, replacing earlier lbmsk results in OUTDIR (lbmsk's own files only)")
    so = p.add_argument_group("static optimisation (--steps id,so; as lbmsk so; manifest columns of the same names win)")
    so.add_argument("--solver", choices=list(SO_SOLVERS), default="exact", help="static optimisation solver (default exact)")
    so.add_argument("--cocontraction", type=float, metavar="C", help="weight of a+ a- (> 0 penalises, < 0 rewards; qp solvers)")
    so.add_argument("--weights", type=Path, metavar="FILE.toml", help="per-MTG activation weights (as lbmsk so --weights)")
    so.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides")
    so.add_argument("--excitation-lowpass", type=float, metavar="HZ", help="low-pass the activations before differentiating for excitations")
    so.add_argument("--reserve-weight", type=float, metavar="W", help="with --solver dynamic: cost of a reserve (as lbmsk so)")
    add_renamed_option(so, "--rate-limits", "--solver", "solver", const="dynamic")
    p.add_argument("--format", choices=["sto", "csv"], default="sto", help="table format (default sto)")
    p.add_argument("--loads-pattern", metavar="PATTERN",
                   help="with a glob: each motion's ExternalLoads XML, e.g. '{stem}_loads.xml' ({stem}: the motion's file "
                        "name less its extension; a bare name is beside the motion, a path with a folder from here)")
    p.add_argument("--grf-pattern", metavar="PATTERN",
                   help="with a glob: each motion's force file, e.g. 'trials/{trial}_grf.mot' for 'trials/*_ik.mot' "
                        "({trial}: what the glob's one '*' matched). Files whose columns are ground reactions are "
                        "never taken as motions: skipped, listed in the summary")
    p.add_argument("--grf-map", metavar="MAP", help="body=FORCE,POINT,TORQUE prefixes for force files (see lbmsk id --help)")
    p.add_argument("--lowpass", type=float, metavar="HZ", help="low-pass cutoff (default 6; 0: off)")
    p.add_argument("--no-filter-loads", action="store_true", help="do not low-pass the external loads")
    p.add_argument("--time-range", type=float, nargs=2, metavar=("T0", "T1"), help="s, frames to keep")
    p.add_argument("--profile", choices=["none", "opensim"], help="'opensim': map OpenSim gait-model coordinates")
    p.add_argument("--missing", choices=["error", "zero"], help="what to do with absent coordinates")
    p.add_argument("--units", choices=["deg", "rad"], help="angle unit when a file does not say")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--source-model", type=Path, metavar="OSIM", help="OpenSim model of the motions (maps their coordinates through its joints)")
    source.add_argument("--source-hip-offset", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="m, right hip centre in the source pelvis frame (pelvis re-referencing)")
    p.add_argument("--allow-small-angles", action="store_true",
                   help="accept degrees motions whose every angle stays within 3.2 deg (see lbmsk id --help)")
    add_load_check_arguments(p, lab_axes=False)
    add_subject_arguments(p, required=False)
    p.set_defaults(func=run)
    add_examples(p, "lbmsk batch data/examples/squat.mot --loads-pattern '{stem}_loads.xml' --subject data/examples/subject.toml --steps id,so --workers 1 -o out/batch",  # noqa: E501
                 "lbmsk batch data/examples/squat.mot --grf-pattern '{stem}_grf.mot' --subject data/examples/subject.toml --steps id,so --solver qp --cocontraction 0.1 -o out/batch_qp")  # noqa: E501


def _defaults_from_args(args: argparse.Namespace) -> dict:
    values = {
        "subject": args.subject, "sex": args.sex, "age": args.age, "height": args.height, "mass": args.mass,
        "dominant": args.dominant, "workouts_per_week": args.workouts_per_week, "skin_temperature": args.skin_temperature,
        "lowpass": args.lowpass, "profile": args.profile, "missing": args.missing, "units": args.units,
        "grf_map": args.grf_map, "source_model": args.source_model,
        "filter_loads": False if args.no_filter_loads else None,
        "cocontraction": args.cocontraction, "weights": args.weights, "mtg_params": args.mtg_params,
        "excitation_lowpass": args.excitation_lowpass, "reserve_weight": args.reserve_weight,
    }
    if args.time_range:
        values["t0"], values["t1"] = args.time_range
    if args.source_hip_offset:
        values["source_hip_offset"] = list(args.source_hip_offset)
    return {key: (str(value) if isinstance(value, Path) else value) for key, value in values.items() if value is not None}


def _overrule(args: argparse.Namespace) -> tuple[str, ...]:
    """The checks of the inputs' physics the options overrule in every trial (lbmsk.batch.trial.TrialTask)."""
    flags = (("small_angles", args.allow_small_angles), ("cop_off_foot", args.allow_cop_off_foot),
             ("grf_vs_weight", args.allow_grf_vs_weight))
    return tuple(name for name, given in flags if given)


def _trials(args: argparse.Namespace):
    from glob import has_magic

    # deferred for start-up: lbmsk.batch.manifest 84 ms
    from lbmsk.batch.manifest import read_manifest, trials_from_glob

    names = args.manifest
    defaults = _defaults_from_args(args)
    single = names[0] if len(names) == 1 else None
    if single is not None and not has_magic(single) and Path(single).suffix.lower() in _MANIFEST_SUFFIXES:
        if args.loads_pattern or args.grf_pattern:
            raise ArgumentError("--loads-pattern", "--loads-pattern and --grf-pattern apply to a glob of motion files; "
                                "a manifest names its loads")
        return read_manifest(single, defaults), [("manifest", Path(single))]
    return trials_from_glob(names, defaults, loads_pattern=args.loads_pattern, grf_pattern=args.grf_pattern), []


class _Progress:
    """A tqdm bar on stderr: trials done, failures and already complete ones, rate and ETA."""

    def __init__(self, stream) -> None:
        self.stream = stream
        self.bar: Any = None  # a tqdm bar once the first trial is done

    def __call__(self, done: int, total: int, failed: int, reused: int) -> None:
        from tqdm import tqdm

        if self.bar is None:
            self.bar = tqdm(total=total, desc="lbmsk: batch", unit="trial", file=self.stream, dynamic_ncols=True)
        self.bar.set_postfix_str(", ".join(part for part in (f"{failed} failed" if failed else "",
                                                              f"{reused} already complete" if reused else "") if part),
                                 refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()




def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.batch.run 82 ms, lbmsk.batch.trial 50 ms
    from lbmsk.batch.run import BatchInterrupted, run_batch
    from lbmsk.batch.trial import STEPS

    steps = tuple(step.strip().lower() for step in args.steps.split(",") if step.strip())
    if steps not in (("id",), ("id", "so")):
        raise ArgumentError("--steps", f"must be 'id' or 'id,so' (steps: {', '.join(STEPS)}), got '{args.steps}'")
    so_options = [name for name in ("cocontraction", "weights", "mtg_params", "excitation_lowpass", "reserve_weight")
                  if getattr(args, name) is not None]
    if so_options and "so" not in steps:
        raise ArgumentError(f"--{so_options[0].replace('_', '-')}", "is a static-optimisation option: add --steps id,so")
    if "so" in steps:
        # deferred for start-up: lbmsk.batch.trial 50 ms
        from lbmsk.batch.trial import check_so_options

        try:
            check_so_options(args.solver, args.cocontraction or 0.0, args.reserve_weight)
        except ArgumentError as exc:
            raise ArgumentError(f"--{exc.argument.replace('_', '-')}", str(exc).split(": ", 1)[1]) from None
    trials, inputs = _trials(args)
    progress = _Progress(sys.stderr) if sys.stderr.isatty() else None
    try:
        # SIGTERM arrives as KeyboardInterrupt (lbmsk.cli.main): stopped as cleanly as Ctrl-C
        summary = run_batch(trials, args.output, steps=steps, solver=args.solver, fmt=args.format,
                            workers=args.workers, resume=args.resume, overwrite=args.overwrite,
                            scheduler=args.scheduler, progress=progress, inputs=inputs,
                            overrule=_overrule(args))
    except BatchInterrupted as exc:
        if progress is not None:
            progress.close()
        done = exc.summary.n_ok + exc.summary.n_failed
        print(f"lbmsk: interrupted: {done} of {len(trials)} trials finished ({exc.summary.n_failed} failed), "
              f"summary in {exc.summary.path}; run the same command with --resume to finish", file=sys.stderr)
        return EXIT_INTERRUPTED
    if progress is not None:
        progress.close()
    rate = (summary.n_ok + summary.n_failed - summary.n_reused) / summary.seconds if summary.seconds > 0 else 0.0
    text = f"wrote {summary.n_ok - summary.n_reused} trials to {args.output}"
    if summary.n_reused:
        text += f" ({summary.n_reused} more were already complete)"
    text += f"; {summary.n_failed} failed; {summary.seconds:.1f} s, {rate:.2f} trials/s; summary in {summary.path}"
    print(text)
    if summary.skipped:  # force files a glob matched: never taken as motions
        print(f"  note: skipped {summary.n_skipped} file(s) whose columns are ground reactions (force files, not motions): "
              f"{', '.join(r.trial for r in summary.skipped[:_SHOWN_FAILURES])}"
              f"{', ...' if summary.n_skipped > _SHOWN_FAILURES else ''} (pair them with --grf-pattern)")
    if summary.kept:
        print(f"  note: replaced lbmsk's own files only; kept {len(summary.kept)} other file(s) in the trial folders, "
              f"e.g. {summary.kept[0]}")
    for result in summary.failed[:_SHOWN_FAILURES]:
        print(f"lbmsk: error: trial {result.trial}: {result.error}", file=sys.stderr)
    if summary.n_failed > _SHOWN_FAILURES:
        print(f"lbmsk: error: ... and {summary.n_failed - _SHOWN_FAILURES} more failed trials (see {summary.path})", file=sys.stderr)
    warned = [r for r in summary.results if r.warnings]
    if warned:
        print(f"lbmsk: warning: {len(warned)} trial(s) gave warnings (column 'warnings' of {summary.path}), "
              f"e.g. {warned[0].trial}: {warned[0].warnings[0]}", file=sys.stderr)
    return EXIT_PARTIAL_FAILURE if summary.n_failed else EXIT_OK
