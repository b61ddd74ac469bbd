"""The ``lbmsk`` command line: one module per command, shared helpers in :mod:`lbmsk.cli._common`."""

from lbmsk.cli.main import main

__all__ = ["main"]
