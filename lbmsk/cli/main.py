"""The ``lbmsk`` command: builds the parser from the command modules and runs one, mapping what
goes wrong to one line ``lbmsk: error: ...`` on stderr and an exit code (never a traceback).

Each command lives in its own module with ``register(subparsers)`` (adding the sub-command and
its handler) and ``run(args) -> exit code``; the helpers they share are in :mod:`lbmsk.cli._common`.
Warnings (e.g. a subject outside the paper's reference range) print one line
``lbmsk: warning: ...`` each, once per command.
"""

from __future__ import annotations

import contextlib
import importlib
import re
import signal
import sys
import warnings
from collections.abc import Iterator, Sequence

from lbmsk._version import __version__
from lbmsk.cli._common import Parser, add_examples
from lbmsk.cli.allocator import tune_allocator
from lbmsk.cli.exit_codes import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_PARTIAL_FAILURE,
    EXIT_RESOURCES,
    exit_code_for,
    out_of_memory,
)
from lbmsk.errors import LbmskError

# Command modules, in the order of ``lbmsk --help``.
COMMAND_MODULES = ("lbmsk.cli.urdf", "lbmsk.cli.info", "lbmsk.cli.calibrate", "lbmsk.cli.ik", "lbmsk.cli.id",
                   "lbmsk.cli.so", "lbmsk.cli.strength", "lbmsk.cli.simulate", "lbmsk.cli.track", "lbmsk.cli.nmpc",
                   "lbmsk.cli.dynamometer", "lbmsk.cli.batch", "lbmsk.cli.plot", "lbmsk.cli.view",
                   "lbmsk.cli.export_equations")

# Commands with no array work, for which the allocator is not worth tuning (importing ctypes costs ~5 ms).
LIGHT_COMMANDS = frozenset({"info", "urdf"})

EPILOG = """exit codes:
  0    success
  1    the work ran but part of it failed (a batch with failed trials), or an internal error
  2    bad input: an unusable file, field, option or argument, or an output that would replace a user's data
       (an input, or a file lbmsk did not write)
  3    an optimisation solver failed or did not converge
  4    a simulation diverged or left the model's range
  5    out of memory (or threads), a full disk, or a request beyond the documented limits
  130  interrupted (Ctrl-C, SIGTERM)

Errors print one line 'lbmsk: error: ...' on stderr. 'lbmsk COMMAND --help' ends with examples that run as
written from the repository's folder, on the example files in data/examples (made by lbmsk itself)."""

EXAMPLES = ("lbmsk id data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml -o out/squat_id.sto",
            "lbmsk so data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml -o out/squat_so")


def build_parser() -> Parser:
    parser = Parser(prog="lbmsk", description="Subject-scaled lower-body musculoskeletal dynamics (Nasr & McPhee model).",
                    epilog=EPILOG)
    add_examples(parser, *EXAMPLES)
    parser.add_argument("--version", action="version", version=f"lbmsk {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


_SHOWN_WARNINGS: set[str] = set()  # the lines printed by this command: each once, however often the library warns it


def _print_warning(message, category, filename, lineno, file=None, line=None) -> None:
    text = f"lbmsk: warning: {' '.join(str(message).split())}"
    if text in _SHOWN_WARNINGS:
        return
    _SHOWN_WARNINGS.add(text)
    print(text, file=sys.stderr)


def _error(message: str, code: int) -> int:
    print(f"lbmsk: error: {' '.join(message.split())}", file=sys.stderr)
    return code


def error_message(exc: BaseException) -> str:
    # deferred for start-up: lbmsk.batch.trial 52 ms
    from lbmsk.batch.trial import error_message as message  # here: lbmsk.batch only when something failed

    return message(exc)


# Option values that begin with '-' by design: argparse takes '--lab-axes -x,y,-z' for an option
# followed by another option (-x) and stops with "expected one argument".
_DASHED_VALUE_OPTIONS = {"--lab-axes": re.compile(r"^[+-]?[xyz](,[+-]?[xyz])*$", re.IGNORECASE)}


def joined_dashed_values(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--lab-axes -x,y,-z`` written ``--lab-axes=-x,y,-z``, the form argparse reads."""
    out: list[str] = []
    items = list(argv)
    k = 0
    while k < len(items):
        pattern = _DASHED_VALUE_OPTIONS.get(items[k])
        if pattern is not None and k + 1 < len(items) and items[k + 1].startswith("-") and pattern.match(items[k + 1]):
            out.append(f"{items[k]}={items[k + 1]}")
            k += 2
            continue
        out.append(items[k])
        k += 1
    return out


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (``kill``, a job scheduler's stop) is handled as Ctrl-C: the staged outputs are
    dropped and the command exits 130. The earlier handler comes back afterwards."""
    try:
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    except (ValueError, OSError, AttributeError):  # not the main thread, or no SIGTERM here
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _out_of_memory_message(exc: BaseException) -> str:
    detail = "" if type(exc) is MemoryError and not str(exc) else f" ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"
    return f"out of memory{detail}: free memory, or ask for less (fewer frames, nodes, workers or threads)"


def main(argv: Sequence[str] | None = None) -> int:
    warnings.showwarning = _print_warning  # before parsing: a renamed option warns while parsed
    _SHOWN_WARNINGS.clear()  # once per command (tests run several in one process)
    parser = build_parser()
    args = parser.parse_args(joined_dashed_values(sys.argv[1:] if argv is None else argv))
    if args.command not in LIGHT_COMMANDS:  # this process is lbmsk's: keep numpy's freed temporaries for reuse
        tune_allocator()
    try:
        with _sigterm_as_interrupt():
            return int(args.func(args))
    except KeyboardInterrupt:
        print("lbmsk: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except LbmskError as exc:  # the class decides the exit code (ResourceLimitError: 5, SolverError: 3, ...)
        return _error(error_message(exc), exit_code_for(exc))
    except MemoryError as exc:
        return _error(_out_of_memory_message(exc), EXIT_RESOURCES)
    except OSError as exc:  # a file that cannot be read or written (or ENOMEM: out of memory)
        if out_of_memory(exc):
            return _error(_out_of_memory_message(exc), EXIT_RESOURCES)
        return _error(error_message(exc), EXIT_BAD_INPUT)
    except Exception as exc:  # noqa: BLE001 - a bug: one line, not a traceback
        if out_of_memory(exc):  # std::bad_alloc or a failed thread creation in a C++ library
            return _error(_out_of_memory_message(exc), EXIT_RESOURCES)
        return _error(error_message(exc), EXIT_PARTIAL_FAILURE)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
