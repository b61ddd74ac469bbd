"""What every benchmark's ``--quick`` shares: the smallest run that goes through every part of the
script (seconds, not minutes; the numbers are not for reading), for tests/package/test_benchmarks.py,
which runs each script so. A quick run that cannot do a part for want of something outside lbmsk
(OpenSim, the shared OpenSim data) still runs the rest, says what it left out and why, and exits
with SKIPPED (77, the automake convention for "skipped") instead of 0."""

from __future__ import annotations

import argparse
import sys

SKIPPED = 77
QUICK_HELP = "smallest run through every part of the script (seconds; for tests/package/test_benchmarks.py), numbers not for reading"
_state: dict = {"quick": False, "skipped": []}


def add_quick(parser: argparse.ArgumentParser, **settings: object) -> None:
    """``--quick``: sets the options named in ``settings`` (dest=value) after parsing (apply_quick)."""
    shown = ", ".join(f"{k}={v}" for k, v in settings.items()) or "the defaults"
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_HELP} ({shown})")
    parser.set_defaults(_quick_settings=settings)


def apply_quick(args: argparse.Namespace) -> argparse.Namespace:
    if getattr(args, "quick", False):
        _state["quick"] = True
        for key, value in args._quick_settings.items():
            setattr(args, key, value)
    return args


def skipped(part: str, why: str) -> None:
    """A part the run left out (always said; in a quick run it makes the exit code SKIPPED)."""
    _state["skipped"].append(f"{part}: {why}")


def exit_code(code: int | None = 0) -> int:
    """The script's exit code: ``code`` when not 0, else SKIPPED for a quick run that left a part out."""
    if code:
        return int(code)
    if _state["quick"] and _state["skipped"]:
        print(f"quick run left out {'; '.join(_state['skipped'])}", file=sys.stderr)
        return SKIPPED
    return 0


def skip_all(why: str) -> int:
    """A quick run that cannot start (what it measures against is absent): exit SKIPPED saying why."""
    print(f"quick run skipped: {why}", file=sys.stderr)
    return SKIPPED
