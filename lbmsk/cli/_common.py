"""What the ``lbmsk`` commands share: the parser class, the ``examples:`` epilog of every --help,
renamed options kept as hidden aliases, subject, motion and loads arguments, reading the files they
name through the library, progress bars, and the output checks every command runs before any work
(no output is an input; no user's file is replaced)."""

from __future__ import annotations

import argparse
import os
import re
import sys
import textwrap
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from lbmsk._deprecation import warn_renamed
from lbmsk.cli.exit_codes import EXIT_BAD_INPUT, EXIT_OK
from lbmsk.conventions import DEFAULT_LOWPASS_HZ
from lbmsk.errors import ArgumentError, InputError, SubjectError, SubjectRangeWarning

__all__ = ["EXIT_OK", "HelpFormatter", "Parser", "activation_time_constants_note", "add_activation_time_constants_argument",
           "add_examples", "add_loads_arguments", "add_motion_arguments", "add_renamed_option",
           "add_subject_arguments", "check_outputs",
           "check_output_suffix", "external_loads_from_args", "motion_inputs", "mtg_parameters_from_args",
           "plain_text", "progress_printer", "read_motion_from_args", "subject_from_args", "subject_inputs"]

Inputs = list[tuple[str, "str | os.PathLike[str] | None"]]


# reST and Markdown that docstrings carry: ``x``, :func:`x`, `x`, **x** -> x
_MARKUP = re.compile(r"(?::[a-z]+:)?``?([^`]+?)``?|\*\*([^*]+)\*\*")
# a literal line that is a command (an example): wrapped as the shell reads it, with " \\"
_COMMAND_LINE = re.compile(r"^\s*(lbmsk|python\S*|\.venv/bin/\S+)\s")


def plain_text(text: str) -> str:
    """``text`` without reST/Markdown markup: ``x``, :func:`x`, :mod:`x`, `x` and **x** become x."""
    return _MARKUP.sub(lambda m: m.group(1).lstrip("~") if m.group(1) is not None else m.group(2), text)


_WORD = re.compile(r"""(?:[^\s'"]+|'[^']*'|"[^"]*")+""")  # a shell word (quotes kept whole)


def _wrap_command(line: str, width: int) -> list[str]:
    """An example command longer than ``width`` broken with shell continuations (`` \\``), between an
    option with its values and the next option where it can be."""
    indent = line[: len(line) - len(line.lstrip())]
    groups: list[str] = []
    for word in _WORD.findall(line):
        if groups and not (word.startswith("-") and not re.match(r"^-\d", word)):
            groups[-1] += " " + word  # an option's value (or the command's operands) stays with it
        else:
            groups.append(word)
    lines, current = [], indent + groups[0]
    for group in groups[1:]:
        if len(current) + 1 + len(group) + 2 > width:
            lines.append(current + " \\")
            current = indent + "    " + group
        else:
            current += " " + group
    return [*lines, current]


def _wrap_literal(line: str, width: int) -> list[str]:
    """An indented line kept as written when it fits; else a command broken with continuations, a
    comment continued as a comment, or a table row wrapped under its second column
    (``  2    bad input: ...``)."""
    if len(line) <= width:
        return [line]
    indent = line[: len(line) - len(line.lstrip())]
    if _COMMAND_LINE.match(line):
        return _wrap_command(line, width)
    if line.lstrip().startswith("#"):
        hang = indent + "# "
    else:
        column = re.match(r"^(\s*\S+\s{2,})", line)
        hang = " " * len(column.group(1)) if column and len(column.group(1)) < width // 2 else indent + "  "
    return textwrap.wrap(line, width, subsequent_indent=hang, break_long_words=False, break_on_hyphens=False) or [line]


def wrap_help_text(text: str, width: int) -> str:
    """Description or epilog text for a terminal ``width`` columns wide, without markup: runs of
    unindented lines are prose, filled to the width; indented lines (examples, tables, file
    excerpts) keep their line breaks, and are broken only where longer than the width (a command
    continued with `` \\`` is first joined into one)."""
    out: list[str] = []
    prose: list[str] = []

    def flush() -> None:
        if prose:
            out.extend(textwrap.wrap(" ".join(part.strip() for part in prose), width, break_long_words=False,
                                     break_on_hyphens=False))
            prose.clear()

    text = re.sub(r"\s*\\\n\s*", " ", plain_text(text))  # "cmd \\\n    --more" is one command
    literal: list[str] = []  # table rows, with the lines that continue them (indented further) joined

    def indent(line: str) -> int:
        return len(line) - len(line.lstrip())

    def flush_literal() -> None:
        for line in literal:
            out.extend(_wrap_literal(line, width))
        literal.clear()

    lines = [line.rstrip() for line in text.strip("\n").splitlines()]
    for k, line in enumerate(lines):
        heading = line.endswith(":") and k + 1 < len(lines) and lines[k + 1][:1].isspace()
        if not line.strip():
            flush()
            flush_literal()
            out.append("")
        elif line[0].isspace() or heading:
            flush()  # a literal line, or a heading of indented lines ("examples:")
            if (literal and line[0].isspace() and indent(line) > indent(literal[-1]) > 0
                    and not _COMMAND_LINE.match(literal[-1]) and not literal[-1].lstrip().startswith("#")):
                literal[-1] += " " + line.strip()
            else:
                literal.append(line)
        else:
            flush_literal()
            prose.append(line)
    flush()
    flush_literal()
    return "\n".join(out)


class HelpFormatter(argparse.HelpFormatter):
    """lbmsk's --help: every line fits the terminal (argparse takes the width from $COLUMNS, else the
    terminal, else 80), reST markup of docstrings is removed, and indented lines (examples, tables)
    keep their line breaks (commands too long for the terminal get shell continuations)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "\n".join(indent + line if line else "" for line in wrap_help_text(text, width - len(indent)).splitlines())

    def _split_lines(self, text: str, width: int) -> list[str]:
        return super()._split_lines(plain_text(text), width)

    def start_section(self, heading: str | None) -> None:
        if heading:  # a group title longer than the terminal (argparse prints it as one line)
            heading = "\n".join(textwrap.wrap(heading, max(self._width - self._current_indent - 1, 20)))
        super().start_section(heading)


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs["formatter_class"] = HelpFormatter  # every lbmsk parser's help wraps to the terminal
        super().__init__(*args, **kwargs)
        # argparse reads "-7.07e-2" as an option (it knows only -1 and -.5 as numbers)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message: str):  # one line, exit code 2, no usage dump
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


# -- help and renamed options ---------------------------------------------------------------------


def add_examples(parser: argparse.ArgumentParser, *examples: str) -> None:
    """End ``parser``'s --help with runnable ``examples:``, one command each (or a ``# comment``
    line saying what the next one needs), run from the repository's folder as written.

    The help formatter keeps their lines and breaks a command longer than the terminal with shell
    continuations; tests/cli/test_help_examples.py runs every one. Every command calls this once."""
    block = "examples:\n" + "\n".join(f"  {example}" for example in examples)
    parser.epilog = f"{parser.epilog.rstrip()}\n\n{block}" if parser.epilog else block


class _RenamedOption(argparse.Action):
    """An old spelling of an option, hidden from --help: warns once, then acts as ``new`` does."""

    def __init__(self, option_strings, dest, new: str, nargs=None, const=None, **kwargs):
        self.new = new
        super().__init__(option_strings, dest, nargs=nargs, const=const, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):

        shown = self.new if self.nargs != 0 else f"{self.new} {self.const}"
        warn_renamed(option_string or self.option_strings[0], shown)
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def add_renamed_option(parser, old: str, new: str, dest: str, *, const: object = None, **kwargs) -> None:
    """``old`` as a hidden, deprecated alias of option ``new`` (stored in ``dest``); with ``const``
    a flag that stores ``const`` (``--degrees`` -> ``--units deg``)."""
    if const is not None:
        kwargs.update(nargs=0, const=const)
    parser.add_argument(old, dest=dest, action=_RenamedOption, new=new, help=argparse.SUPPRESS, default=None, **kwargs)


# -- subject ------------------------------------------------------------------------------------


def add_subject_arguments(parser: argparse.ArgumentParser, required: bool = True) -> None:
    group = parser.add_argument_group("subject (a TOML file or the fields as flags)")
    group.add_argument("--subject", metavar="FILE.toml", type=Path, help="subject file ([subject] table or top-level keys)")
    group.add_argument("--sex", choices=["male", "female"], help="male or female")
    group.add_argument("--age", type=float, metavar="YEARS", help="age in years (>= 18)")
    group.add_argument("--height", type=float, metavar="M", help="height in m")
    group.add_argument("--mass", type=float, metavar="KG", help="body mass in kg")
    group.add_argument("--dominant", choices=["right", "left", "unknown"], help="dominant side (default unknown)")
    group.add_argument("--workouts-per-week", type=float, metavar="N", help="workout sessions per week (default 0)")
    group.add_argument("--skin-temperature", type=float, metavar="DEGC",
                       help="skin temperature in degC (default: no temperature factor)")
    add_renamed_option(group, "--workouts", "--workouts-per-week", "workouts_per_week", type=float)
    add_renamed_option(group, "--skin-temp", "--skin-temperature", "skin_temperature", type=float)
    group.add_argument("--upper-body", action="store_true", default=None,
                       help="add the lumped head, arms and trunk to the pelvis, so that the model weighs --mass")
    parser.set_defaults(_subject_required=required)


_FLAG_NAMES = {"workouts_per_week": "workouts-per-week", "skin_temperature": "skin-temperature", "upper_body": "upper-body"}


def subject_from_args(args: argparse.Namespace, uses_strength: bool = True):
    """The Subject of --subject FILE and/or the field flags (flags override the file's fields).
    ``uses_strength=False`` (commands that never evaluate the MTGs: id, urdf, info, simulate's
    torque level) silences the SubjectRangeWarning, which is about the strength regression only."""
    import warnings


    with warnings.catch_warnings():
        if not uses_strength:
            warnings.filterwarnings("ignore", category=SubjectRangeWarning)
        return _subject_from_args(args)


def _subject_from_args(args: argparse.Namespace):
    # deferred for start-up: lbmsk.model.subject 37 ms
    from lbmsk.model.subject import Subject

    flags = {"sex": args.sex, "age": args.age, "height": args.height, "mass": args.mass,
             "dominant": args.dominant, "workouts_per_week": args.workouts_per_week, "skin_temperature": args.skin_temperature,
             "upper_body": args.upper_body}
    given = {key: value for key, value in flags.items() if value is not None}
    if args.subject is not None:
        subject = Subject.from_toml(args.subject)
        if given:
            try:
                subject = Subject.from_mapping({**subject.to_dict(), **given}, source=str(args.subject))
            except SubjectError as exc:  # blame the flag, not the file, for a flag's bad value
                flag = next((k for k in given if f"'{k}'" in str(exc)), None)
                if flag is None:
                    raise
                raise SubjectError(str(exc).replace(str(args.subject), f"command line (--{_FLAG_NAMES.get(flag, flag)})", 1)) from None
        return subject
    if not given:
        if args._subject_required:
            raise SubjectError("no subject: give --subject FILE.toml or --sex, --age, --height and --mass")
        return None
    return Subject.from_mapping(given, source="command line")


def subject_inputs(args: argparse.Namespace) -> Inputs:
    return [("subject", args.subject)]


ACTIVATION_TIME_CONSTANTS_HELP = (
    "Eq. 9's activation and deactivation time constants: 'paper' (default: the paper's t_act = 40 + 0.25 age ms, "
    "t_deact = 4 t_act, 46 and 185 ms at 25 y), 'thelen2003' (15,50 ms: Thelen 2003, J Biomech Eng 125:70-77, "
    "the defaults of OpenSim's Thelen2003Muscle), 'opensim' (10,40 ms: OpenSim's FirstOrderMuscleActivationDynamics "
    "defaults, also the muscles of its Gait2392 model), or T_ACT,T_DEACT in ms. It sets t_act and t_deact as "
    "--mtg-params would (and wins over the file's); recorded in the outputs. On OpenSim's Gait2392 SO trial the "
    "paper's slow deactivation keeps calf and tibialis activations up into swing in 'so --solver dynamic': mean r "
    "against OpenSim's SO 0.67 with 'paper', 0.78 with 15,50")


def add_activation_time_constants_argument(parser: argparse.ArgumentParser) -> None:
    """--activation-time-constants: one choice of Eq. 9's pair (so, simulate, track, nmpc). One
    option, not two: the literature gives the two as a pair, and the paper ties t_deact to t_act."""
    parser.add_argument("--activation-time-constants", metavar="CHOICE", help=ACTIVATION_TIME_CONSTANTS_HELP)


def mtg_parameters_from_args(args: argparse.Namespace, subject):
    """The subject's MTG parameters, with --mtg-params overrides when given and
    --activation-time-constants (t_act, t_deact: the same overrides, applied over the file's)."""
    # deferred for start-up: lbmsk.muscle.activation 5 ms, lbmsk.muscle.overrides 146 ms, lbmsk.muscle.parameters 224 ms
    from lbmsk.muscle.activation import time_constant_overrides
    from lbmsk.muscle.overrides import load_overrides
    from lbmsk.muscle.parameters import mtg_parameters

    overrides = dict(load_overrides(args.mtg_params)) if args.mtg_params else {}
    choice = getattr(args, "activation_time_constants", None)
    if choice is not None:
        for key in ("t_act", "t_deact"):  # the pair replaces the file's ('paper' too), whichever of the two it set
            overrides.pop(key, None)
        overrides.update(time_constant_overrides(choice, "--activation-time-constants"))
    return mtg_parameters(subject, overrides or None)


def activation_time_constants_note(args: argparse.Namespace, params) -> str:
    """Eq. 9's time constants used and where they came from, for output headers and summaries."""
    # deferred for start-up: lbmsk.muscle.activation 5 ms
    from lbmsk.muscle.activation import time_constants_note

    return time_constants_note(params, getattr(args, "activation_time_constants", None), getattr(args, "mtg_params", None))


# -- motion and loads ---------------------------------------------------------------------------


def add_motion_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("motion", type=Path, metavar="MOTION",
                        help="coordinates: OpenSim .mot/.sto or .csv; or markers (.trc/.c3d) with --markers")
    parser.add_argument("--markers", type=Path, metavar="SUBJECT_MARKERS.toml",
                        help="subject marker file from 'lbmsk calibrate': MOTION is a .trc/.c3d marker file, "
                        "solved by inverse kinematics first")
    parser.add_argument("--marker-units", choices=("mm", "cm", "m"),
                        help="units of a .trc marker MOTION, overriding its header's Units")
    add_loads_arguments(parser)  # with --lab-axes, the lab frame of a marker MOTION and of .c3d force plates
    add_load_check_arguments(parser)
    parser.add_argument("--lowpass", type=float, default=DEFAULT_LOWPASS_HZ, metavar="HZ",
                        help="low-pass cutoff for coordinates and loads (default 6; 0: off)")
    parser.add_argument("--no-filter-loads", action="store_true", help="do not low-pass the external loads")
    parser.add_argument("--time-range", type=float, nargs=2, metavar=("T0", "T1"), help="s, frames to keep (after filtering; "
                        "a range beyond the data is clipped to it, with a warning)")
    parser.add_argument("--profile", choices=["none", "opensim"], default="none",
                        help="'opensim': map OpenSim gait-model coordinates and re-reference the pelvis")
    parser.add_argument("--missing", choices=["error", "zero"], default="error", help="what to do with absent coordinates")
    parser.add_argument("--units", choices=["deg", "rad"], help="angle unit when the file does not say (overrides the header)")
    parser.add_argument("--allow-small-angles", action="store_true",
                        help="accept a degrees motion whose every angle stays within 3.2 deg while the pelvis moves "
                        "(refused otherwise as radians declared as degrees; recorded in the outputs)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--source-model", type=Path, metavar="OSIM", help="OpenSim model of the motion: its joints map the coordinates (any names "
                        "and sign conventions) onto lbmsk's through the segments both models share")
    source.add_argument("--source-hip-offset", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="m, right hip centre in the source pelvis frame (pelvis re-referencing)")


def add_loads_arguments(parser: argparse.ArgumentParser, what: str = "") -> None:
    """--loads XML | --grf FILE [--grf-map MAP], as ``lbmsk id`` takes them."""
    loads = parser.add_mutually_exclusive_group()
    loads.add_argument("--loads", type=Path, metavar="XML", help=f"{what}OpenSim ExternalLoads file (with its force data file)")
    loads.add_argument("--grf", type=Path, metavar="FILE", help=f"{what}force file applied without XML (see --grf-map)")
    parser.add_argument("--grf-map", metavar="MAP", help="body=FORCE,POINT,TORQUE prefixes, ';'-separated "
                        "(default: detect OpenSim's ground_force_*/1_ground_force_* or right_/left_foot_* columns); "
                        "for a .c3d: plate numbers, foot_r=1;foot_l=2, or 'auto' (default: by foot markers)")
    parser.add_argument("--lab-axes", metavar="AXES", help="lab frame of a .trc/.c3d marker MOTION and of .c3d force "
                        "plates: which lab axis each of ground X, Y (up), Z is, e.g. 'y,z,x', or '-x,y,-z' with a '-' flipping an axis "
                        "(default: x,y,z for a .trc, "
                        "OpenSim's Y-up convention; a .c3d's POINT:X_SCREEN/Y_SCREEN when unambiguous)")


# The options that overrule a check of the inputs' physics, as the outputs record them.
OVERRULE_OPTIONS = ("allow_small_angles", "allow_cop_off_foot", "allow_grf_vs_weight", "allow_lab_axes_conflict",
                    "free_floating")


def add_load_check_arguments(parser: argparse.ArgumentParser, lab_axes: bool = True) -> None:
    """The options that overrule the checks of the ground reactions against the body and motion."""
    parser.add_argument("--allow-cop-off-foot", action="store_true",
                        help="accept a centre of pressure more than 0.3 m from the foot it loads (above 50 N; "
                        "refused otherwise: swapped feet or a point not in m; recorded in the outputs)")
    parser.add_argument("--allow-grf-vs-weight", action="store_true",
                        help="accept a vertical ground reaction that points down or is not the body weight within 25 %% "
                        "(refused otherwise: forces not in N, a flipped sign or a wrong --mass; recorded in the outputs)")
    if not lab_axes:
        return
    parser.add_argument("--allow-lab-axes-conflict", action="store_true",
                        help="accept --lab-axes that put a .c3d's markers below the floor, its plates off horizontal or "
                        "its vertical force off the up axis (refused otherwise; recorded in the outputs)")


def load_checks_accepted(args: argparse.Namespace) -> tuple[str, ...]:
    """The load checks (lbmsk.dynamics.load_plausibility) the command line overrules."""
    return tuple(name for name, flag in (("cop_off_foot", "allow_cop_off_foot"), ("grf_vs_weight", "allow_grf_vs_weight"))
                 if getattr(args, flag, False))


def overruled_options(args: argparse.Namespace) -> str | None:
    """The overrule options given (e.g. '--allow-cop-off-foot --free-floating'), for the output
    header and summary.json; None when none was."""
    given = [f"--{name.replace('_', '-')}" for name in OVERRULE_OPTIONS if getattr(args, name, False)]
    return " ".join(given) or None


def motion_inputs(args: argparse.Namespace) -> Inputs:
    """Every file the motion arguments name (the loads XML with its data file)."""
    # deferred for start-up: lbmsk.io.output_paths 2 ms
    from lbmsk.io.output_paths import loads_inputs

    return [("motion", args.motion), *loads_inputs(args.loads), ("grf", args.grf), ("source model", args.source_model),
            ("subject markers", getattr(args, "markers", None))]


def read_motion_from_args(args: argparse.Namespace, model, window: tuple[float | None, float | None] | None = None,
                          window_option: str = "--time-range", min_frames: int = 1):
    """The motion named on the command line, mapped onto the model's coordinates. ``window`` (s,
    default --time-range), named ``window_option`` in errors, must hold ``min_frames`` frames of a
    marker motion: checked before its inverse kinematics."""
    if is_marker_motion(args):
        return read_marker_motion_from_args(args, model, window, window_option, min_frames)
    # deferred for start-up: lbmsk.io.motion 198 ms, lbmsk.io.storage_reader 203 ms
    from lbmsk.io.motion import motion_from_storage
    from lbmsk.io.storage_reader import read_storage

    in_degrees = None if args.units is None else args.units == "deg"
    motion = motion_from_storage(read_storage(args.motion), model, profile=args.profile, missing=args.missing,
                                 in_degrees=in_degrees, source_hip_offset=args.source_hip_offset,
                                 source_model=args.source_model, allow_small_angles=getattr(args, "allow_small_angles", False))
    return hold_static_trunk(args, model, motion)


def hold_static_trunk(args: argparse.Namespace, model, motion):
    """A motion without lumbar angles held at the static posture of a calibrated subject marker file
    given as --subject (its [lumbar] table), with a note, when the model has the upper body to pose;
    otherwise unchanged."""
    path = getattr(args, "subject", None)
    if motion.lumbar is not None or path is None or model.anthropometry.upper_body is None:
        return motion
    # deferred for start-up: lbmsk.kinematics.marker_map 183 ms, lbmsk.kinematics.trunk 0 ms
    from lbmsk.kinematics.marker_map import read_static_lumbar
    from lbmsk.kinematics.trunk import hold_static_lumbar

    angles = read_static_lumbar(path)
    return motion if angles is None else hold_static_lumbar(motion, angles, path)


def is_marker_motion(args: argparse.Namespace) -> bool:
    """True when MOTION is a marker file (then --markers is required); False for coordinate files."""
    # deferred for start-up: lbmsk.io.markers 186 ms
    from lbmsk.io.markers import is_marker_file

    markers = getattr(args, "markers", None)
    if not is_marker_file(args.motion):
        if markers is not None:
            raise ArgumentError("--markers", f"is for a .trc/.c3d MOTION, not {args.motion.suffix or 'a file without suffix'}")
        return False
    if markers is None:
        raise ArgumentError("--markers", f"{args.motion} is a marker file: give the subject marker file "
                            "(lbmsk calibrate STATIC ... -o subject_markers.toml)")
    return True


def read_marker_motion_from_args(args: argparse.Namespace, model, window: tuple[float | None, float | None] | None = None,
                                 window_option: str = "--time-range", min_frames: int = 1):
    """Inverse kinematics of a .trc/.c3d MOTION with --markers (the whole trial: the filter needs its
    ends). A ``window`` (default --time-range) that holds fewer than ``min_frames`` of its frames is
    refused before the IK, naming ``window_option`` (inverse dynamics would refuse it only after)."""
    # deferred for start-up: lbmsk.dynamics.inverse 286 ms, lbmsk.io.markers 186 ms, lbmsk.kinematics.ik 315 ms
    from lbmsk.dynamics.inverse import window_mask
    from lbmsk.io.markers import read_marker_file
    from lbmsk.kinematics.ik import motion_from_markers

    markers = read_marker_file(args.motion, args.lab_axes, getattr(args, "marker_units", None))
    time_range = window if window is not None else getattr(args, "time_range", None)
    if time_range and any(t is not None for t in time_range) and markers.n_frames:
        try:
            kept = int(window_mask(markers.time, tuple(time_range), warn=False).sum())  # the window inverse dynamics takes after filtering
        except InputError:
            kept = 0
        if kept < min_frames:
            ends = " and ".join(f"{t:g}" for t in time_range if t is not None)
            where = (f"between {ends} s" if None not in time_range else
                     f"{'from' if time_range[0] is not None else 'up to'} {ends} s")
            held = "no frames" if kept == 0 else f"{kept} frame{'s' if kept != 1 else ''} (at least {min_frames} needed)"
            raise ArgumentError(window_option, f"{held} of {args.motion} {where} "
                                f"(it holds {markers.time[0]:g} to {markers.time[-1]:g} s)")
    motion = motion_from_markers(model, markers, args.markers, progress=progress_printer("inverse kinematics"))
    if getattr(args, "marker_units", None) is not None:
        motion.notes.append(f"marker units {args.marker_units} (--marker-units, overriding the TRC header)")
    return motion


def external_loads_from_args(args: argparse.Namespace):
    """The external forces of --loads / --grf (with --grf-map), as the library chooses them."""
    # deferred for start-up: lbmsk.io.external_loads 169 ms
    from lbmsk.io.external_loads import external_loads_from_files

    if args.grf_map is not None and not args.grf_map.strip():
        raise ArgumentError("--grf-map", "is empty: give body=FORCE,POINT,TORQUE prefixes, or leave it out to detect them")
    if args.grf_map and args.grf is None:
        raise ArgumentError("--grf-map", "needs --grf FILE")
    lab_axes = getattr(args, "lab_axes", None)
    lab_files = [path for path in (args.grf, getattr(args, "motion", None))
                 if path is not None and Path(path).suffix.lower() in (".c3d", ".trc")]
    if lab_axes is not None and not lab_files:
        raise ArgumentError("--lab-axes", "applies to a lab file (--grf FILE.c3d, or a .c3d/.trc motion)")
    return external_loads_from_files(args.loads, args.grf, args.grf_map, lab_axes,
                                     check_lab_axes=not getattr(args, "allow_lab_axes_conflict", False))


def check_lock_option(spec: str | None, default: str) -> None:
    """Refuse an empty ``--lock`` ('' or ','), which would otherwise lock nothing without a word;
    ``default`` says what leaving the option out does."""
    if spec is not None and not spec.replace(",", "").strip():
        raise ArgumentError("--lock", f"is empty ({spec!r}): name the coordinates to lock (e.g. pelvis,knee_angle_r){default}")


def loads_provenance(args: argparse.Namespace) -> list[tuple[str, Path]]:
    """(role, path) of the motion and loads files, as the output headers record them."""
    inputs = [("motion", args.motion)]
    if args.loads is not None:
        inputs.append(("loads", args.loads))
    elif args.grf is not None:
        inputs.append(("grf", args.grf))
    return inputs


def run_inverse_dynamics_from_args(args: argparse.Namespace, model):
    """Read the motion and loads named on the command line and run inverse dynamics; returns
    (result, input files for the provenance header)."""
    # deferred for start-up: lbmsk.dynamics.inverse 286 ms
    from lbmsk.dynamics.inverse import inverse_dynamics

    upper_body = trunk_inertia_from_args(args, model)
    motion = read_motion_from_args(args, model)
    loads = external_loads_from_args(args)
    time_range = tuple(args.time_range) if args.time_range else None
    result = inverse_dynamics(model, motion, loads, args.lowpass, filter_loads=not args.no_filter_loads,
                              time_range=time_range, progress=progress_printer("inverse dynamics"),
                              accept_loads=load_checks_accepted(args), upper_body=upper_body)
    return result, loads_provenance(args)


def add_trunk_inertia_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trunk-inertia", choices=("lbmsk", "source"), default="lbmsk",
                        help="the moving trunk's mass, COM, inertia and lumbar joint centre with --upper-body: "
                        "lbmsk's own HAT (default), or 'source': the --source-model's torso and back joint "
                        "(recorded in the output header)")


def trunk_inertia_from_args(args: argparse.Namespace, model):
    """None (the model's own HAT), or the --source-model's torso for ``--trunk-inertia source``."""
    if getattr(args, "trunk_inertia", "lbmsk") != "source":
        return None
    if model.anthropometry.upper_body is None:
        raise ArgumentError("--trunk-inertia", "source needs --upper-body (the paper's model has no trunk)")
    if args.source_model is None:
        raise ArgumentError("--trunk-inertia", "source needs --source-model OSIM (the model whose torso to use)")
    # deferred for start-up: lbmsk.io.osim_model 20 ms, lbmsk.model.source_mapping 5 ms
    from lbmsk.io.osim_model import read_osim_model
    from lbmsk.model.source_mapping import source_upper_body

    anthropometry = model.anthropometry
    return source_upper_body(read_osim_model(args.source_model), {s: anthropometry.hip_joint_centre(s) for s in ("r", "l")})


# -- outputs and progress -----------------------------------------------------------------------


def check_output_suffix(path: Path, suffixes: tuple[str, ...], option: str = "-o") -> None:
    if path.suffix.lower() not in suffixes:
        raise ArgumentError(option, f"{path}: output must end in {', '.join(suffixes)}")


def check_output_folder(path: Path, option: str = "-o", *, writable: bool = False) -> None:
    """Before any work: an output folder must not be an existing file (a user's file is never
    replaced); with ``writable``, files must be writable there (or the folder creatable), so that a
    long computation never ends in a write that cannot be done."""
    if path.exists() and not path.is_dir():
        raise ArgumentError(option, f"{path}: exists and is not a folder")
    if writable:
        # deferred for start-up: lbmsk.io.atomic 3 ms
        from lbmsk.io.atomic import check_writable

        check_writable(path)


def check_outputs(outputs: Iterable[str | os.PathLike[str]], inputs: Inputs, *, replace_own_only: bool = True) -> None:
    """Before any work: no output is an input, and (``replace_own_only``) an existing output file
    is replaced only if lbmsk wrote it. Raises OutputPathError (exit 2)."""
    # deferred for start-up: lbmsk.io.output_paths 2 ms
    from lbmsk.io.output_paths import check_outputs_not_inputs, check_replaceable

    outputs = list(outputs)
    check_outputs_not_inputs(outputs, inputs)
    if replace_own_only:
        check_replaceable(outputs)


def directory_outputs(directory: Path, names: Sequence[str]) -> list[Path]:
    return [directory / name for name in names]


def progress_printer(label: str, unit: str = "frames", percent: bool = True) -> Callable[[int, int], None] | None:
    """A ``progress(done, total)`` callback drawing a tqdm bar on stderr; None when stderr is not a
    terminal (logs and pipes stay clean). ``percent`` is kept for callers; tqdm always shows it."""
    if not sys.stderr.isatty():
        return None
    bar = None

    def report(done: int, total: int) -> None:
        nonlocal bar
        from tqdm import tqdm

        if bar is None:
            bar = tqdm(total=total, desc=f"lbmsk: {label}", unit=unit.rstrip("s") or unit, file=sys.stderr,
                       leave=False, dynamic_ncols=True)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return report
