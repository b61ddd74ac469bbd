"""qp-batched's speed setting for separable problems (check termination every iteration: the warm
start is the optimum) changes nothing: the same activations and reserves, bit for bit, as OSQP's
default check interval, on random frames with reserves and saturated DoFs; and the setting is not
applied when the warm start is not the optimum (co-contraction)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("osqp")

from lbmsk.optimisation import Problem, batched, solve  # noqa: E402


def _random_problem(n: int, m: int = 14, seed: int = 3, **kwargs) -> Problem:
    rng = np.random.default_rng(seed)
    c_pos = rng.uniform(5.0, 200.0, (n, m))
    c_neg = -rng.uniform(5.0, 200.0, (n, m))
    level = np.where(rng.random((n, m)) < 0.1, rng.uniform(1.0, 1.5, (n, m)), rng.uniform(0.0, 1.0, (n, m)))
    target = level * np.where(rng.random((n, m)) < 0.5, c_pos, c_neg)
    return Problem(np.stack([c_pos, c_neg]), target, **kwargs)


def test_separable_speed_setting_gives_the_same_bits(monkeypatch):
    problem = _random_problem(400)
    fast = solve(problem, "qp-batched")
    monkeypatch.setattr(batched, "SEPARABLE_CHECK_TERMINATION", 25)  # OSQP's default interval
    default = solve(problem, "qp-batched")
    np.testing.assert_array_equal(fast.activations, default.activations)
    np.testing.assert_array_equal(fast.reserves, default.reserves)
    assert fast.settings == default.settings and "check_termination" not in fast.settings
    # and both are the closed-form optimum
    np.testing.assert_allclose(fast.activations, solve(problem, "exact").activations, atol=1e-9)


def test_speed_setting_only_when_separable(monkeypatch):
    seen = []
    import osqp

    original = osqp.OSQP.setup

    def spy(self, *args, **kwargs):
        seen.append(kwargs.get("check_termination"))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(osqp.OSQP, "setup", spy)
    solve(_random_problem(30), "qp-batched")
    solve(_random_problem(30, cocontraction=0.5), "qp-batched")
    assert seen == [1, None]
