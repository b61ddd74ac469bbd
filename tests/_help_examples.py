"""The examples of every ``lbmsk`` --help, as the tests read them: each parser of the command line
(``lbmsk`` and every sub-command, found by walking the parser, so that a new command is covered
without a list to update), its help text at a given terminal width, and the commands of its
``examples:`` block with the comments that say what they need."""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import shlex
from collections.abc import Iterator

from lbmsk.cli.main import build_parser

NEEDS_SHARED = "needs the shared OpenSim data"  # an example comment: the commands after it need that data
DEFAULT_SHARED_FOLDER = "opensim_gait2354_walk1"


@dataclasses.dataclass(frozen=True)
class Example:
    argv: tuple[str, ...]  # the words after "lbmsk"
    shared_folder: str | None  # after "# needs the shared OpenSim data (FOLDER, ...)": that folder of it

    def __str__(self) -> str:
        return shlex.join(("lbmsk", *self.argv))


def parsers(parser: argparse.ArgumentParser | None = None, name: str = "lbmsk") -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """(``lbmsk``, the top-level parser), then ("lbmsk COMMAND", its parser) for every sub-command, nested too."""
    parser = build_parser() if parser is None else parser
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command, sub in action.choices.items():
                yield from parsers(sub, f"{name} {command}")


def help_text(parser: argparse.ArgumentParser, columns: int) -> str:
    """``parser``'s --help as a terminal ``columns`` wide shows it (argparse reads $COLUMNS)."""
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(columns)
    try:
        return parser.format_help()
    finally:
        if before is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = before


def examples(text: str) -> list[Example]:
    """The commands of a help text's ``examples:`` block, continuation lines joined, in order."""
    if "\nexamples:\n" not in text:
        return []
    block = text.split("\nexamples:\n", 1)[1].replace("\\\n", " ")
    out: list[Example] = []
    shared, comment = None, ""
    for line in block.splitlines():
        line = line.strip()
        if line.startswith("#"):
            comment = " ".join((comment + " " + line.lstrip("# ")).split())
            if NEEDS_SHARED in comment:
                named = re.search(r"\b(opensim_\w+)", comment)
                shared = named.group(1) if named else DEFAULT_SHARED_FOLDER
            continue
        comment = ""
        if line.startswith("lbmsk "):
            out.append(Example(tuple(shlex.split(line)[1:]), shared))
    return out
