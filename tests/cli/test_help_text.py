"""Help text people can read (issue 27): every parser's --help (``lbmsk`` and every sub-command,
found by walking the parser) fits the terminal's width ($COLUMNS), carries no reST or Markdown
markup from the docstrings it is made of, and gives every option and operand a help text."""

from __future__ import annotations

import argparse
import re

import pytest
from _help_examples import help_text, parsers

from lbmsk.cli._common import plain_text, wrap_help_text

NAMES = [name for name, _ in parsers()]
MARKUP = re.compile(r"``|`[^`\s]|:(func|class|mod|meth|attr|data|ref):|\*\*\w|^\s*(=|-|~){5,}\s*$", re.M)


# 80 and wider (argparse does not split a usage item such as "[--a X | --b Y]", which 60 columns can need)
@pytest.mark.parametrize("columns", [80, 100, 132])
@pytest.mark.parametrize("name", NAMES)
def test_help_fits_the_terminal(name, columns):
    text = help_text(dict(parsers())[name], columns)
    long = [line for line in text.splitlines() if len(line) > columns]
    assert not long, f"'{name} --help' at COLUMNS={columns}: {len(long)} lines longer, e.g.\n" + "\n".join(long[:3])


@pytest.mark.parametrize("name", NAMES)
def test_help_has_no_markup(name):
    text = help_text(dict(parsers())[name], 100)
    found = [m.group(0) for m in MARKUP.finditer(text)]
    assert not found, f"'{name} --help' shows markup {found[:5]}"


@pytest.mark.parametrize("name", NAMES)
def test_every_option_has_help(name):
    parser = dict(parsers())[name]
    missing = []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS:
            continue  # a hidden, renamed spelling
        if isinstance(action, argparse._SubParsersAction):
            missing += [f"command {choice.dest}" for choice in action._choices_actions if not (choice.help or "").strip()]
            continue
        if not (action.help or "").strip():
            missing.append("/".join(action.option_strings) or action.dest)
    assert not missing, f"'{name}': no help text for {missing}"


def test_markup_and_wrapping_helpers():
    """The helpers against what they must do (so that the checks above are not vacuous)."""
    assert plain_text("see :func:`lbmsk.x`, ``--a``, `b` and **c**; :class:`~lbmsk.Y`") == "see lbmsk.x, --a, b and c; lbmsk.Y"
    assert MARKUP.search("see ``x``") and MARKUP.search(":mod:`x`") and not MARKUP.search("'quoted' text (a, b)")
    text = wrap_help_text("A long paragraph " * 10 + "\n\nexamples:\n  lbmsk id " + "--opt value " * 12 + "-o out/x.sto", 50)
    lines = text.splitlines()
    assert all(len(line) <= 50 for line in lines)
    assert lines[-1].startswith("      ") and lines[-2].endswith(" \\")  # a command continued as the shell reads it
    joined = text.split("examples:\n")[1].replace("\\\n", " ").split()
    assert joined == ["lbmsk", "id", *["--opt", "value"] * 12, "-o", "out/x.sto"]
