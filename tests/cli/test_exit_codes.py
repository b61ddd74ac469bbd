"""lbmsk.cli.exit_codes: the library's errors carry no exit codes; the command line maps each class
to the code its --help documents."""

from __future__ import annotations

import inspect

import pytest

from lbmsk import errors
from lbmsk.cli import exit_codes as X
from lbmsk.cli.main import EPILOG


@pytest.mark.parametrize("error, code", [
    (errors.InputError("x"), 2),
    (errors.ArgumentError("frames", "must be positive"), 2),
    (errors.OutputPathError("out.sto is an input"), 2),
    (errors.ManifestError("row 3"), 2),
    (errors.SolverError("no convergence"), 3),
    (errors.SimulationError("diverged"), 4),
    (errors.ResourceLimitError("too many frames"), 5),
    (errors.WorkerError("workers died"), 1),
    (errors.LbmskError("other"), 2),
])
def test_each_error_class_maps_to_its_documented_code(error, code):
    assert X.exit_code_for(error) == code
    # the same number is documented in `lbmsk --help`
    assert f"\n  {code} " in EPILOG


def test_library_errors_have_no_exit_codes():
    for _, cls in inspect.getmembers(errors, inspect.isclass):
        assert not hasattr(cls, "exit_code"), cls
    assert not [name for name in vars(errors) if name.startswith("EXIT_")]
