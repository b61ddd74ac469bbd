"""Start-up: each command loads what it needs when it needs it. `lbmsk --help` loads neither numpy
nor Pinocchio, `lbmsk info` neither (its summary is pure-Python arithmetic on the tables), `lbmsk id` on the real walk no scipy.signal,
scipy.interpolate or scipy.linalg (their imports cost more than the whole computation); and the
numpy-free summary behind `info` gives the Pinocchio model's numbers, float for float."""

from __future__ import annotations

import pytest
from _cli_probe import modules_after

from lbmsk.model.info import model_info_text, model_summary, summary_of_model
from lbmsk.model.multibody import build_model
from lbmsk.model.subject import Subject


def test_help_loads_nothing_heavy():
    assert modules_after(["--help"]) == set()


@pytest.mark.parametrize("extra", [[], ["--upper-body"]])
def test_info_loads_nothing_heavy(extra):
    """Not even numpy (0.15 s of the 0.28 s `lbmsk info` took with it)."""
    assert modules_after(["info", "--sex", "female", "--age", "25", "--height", "1.8", "--mass", "75", *extra]) == set()


@pytest.mark.parametrize("subject", [Subject("male", 25, 1.75, 72.6), Subject("female", 20, 1.65, 58.0, upper_body=True)])
def test_summary_is_the_models(subject):
    """Every number of the pure-Python summary equals the numpy/Pinocchio model's exactly (not only as printed)."""
    model, summary = build_model(subject), model_summary(subject)
    of_model = summary_of_model(model)
    assert summary.total_mass == model.total_mass
    assert [(s.name, s.mass, s.length, tuple(s.com)) for s in summary.segments] == \
        [(s.name, s.mass, s.length, tuple(s.com)) for s in of_model.segments]
    assert (summary.upper_body is None) == (not subject.upper_body)
    if subject.upper_body:
        assert (summary.upper_body.mass, tuple(summary.upper_body.com)) == \
            (of_model.upper_body.mass, tuple(of_model.upper_body.com))
    assert [(r.coordinate, r.lower, r.upper) for r in summary.coordinates] == \
        [(r.coordinate, r.lower, r.upper) for r in of_model.coordinates]
    assert model_info_text(summary) == model_info_text(model)
