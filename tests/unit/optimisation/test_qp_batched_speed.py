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


def test_constraint_matrix_is_the_stacked_balance_and_identity():
    import scipy.sparse as sp

    for n, m in [(1, 14), (5, 14), (4, 3)]:
        k, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
        row, base = (k * m + j).ravel(), (2 * m * k + j).ravel()
        balance = sp.csc_matrix((np.ones(2 * n * m), (np.tile(row, 2), np.concatenate([base, base + m]))),
                                shape=(n * m, 2 * m * n))
        stacked = sp.vstack([balance, sp.identity(2 * m * n)], format="csc")
        built = batched.constraint_matrix(n, m)
        assert built.shape == stacked.shape
        for name in ("indptr", "indices", "data"):  # the very arrays OSQP is given
            np.testing.assert_array_equal(getattr(built, name), getattr(stacked, name))


@pytest.mark.parametrize("cocontraction", [0.0, -0.5])
def test_problems_of_few_frames_give_the_one_problem_answer(monkeypatch, cocontraction):
    """30 frames in problems of 7 (7, 7, 7, 7, 2) against one problem of 30: the frames are independent."""
    problem = _random_problem(30, seed=5, cocontraction=cocontraction)
    monkeypatch.setattr(batched, "FRAMES_PER_PROBLEM", 10**9)
    whole = solve(problem, "qp-batched")
    monkeypatch.setattr(batched, "FRAMES_PER_PROBLEM", 7)
    split = solve(problem, "qp-batched")
    if cocontraction == 0.0:  # from the optimum: the same bits
        np.testing.assert_array_equal(split.activations, whole.activations)
        np.testing.assert_array_equal(split.reserves, whole.reserves)
    else:  # ADMM stops on each problem's residuals
        np.testing.assert_allclose(split.activations, whole.activations, atol=1e-8)
        np.testing.assert_allclose(split.activations, solve(problem, "qp").activations, atol=1e-8)


def test_separable_problems_skip_osqp_scaling():
    problem = _random_problem(200, seed=6)
    unscaled, scaled = solve(problem, "qp-batched"), solve(problem, "qp-batched", scaling=10)  # 10: OSQP's default
    assert unscaled.settings["scaling"] == 0 and scaled.settings["scaling"] == 10
    np.testing.assert_allclose(unscaled.activations, scaled.activations, rtol=0, atol=1e-15)
    np.testing.assert_allclose(unscaled.activations, solve(problem, "exact").activations, rtol=0, atol=1e-15)
    coupled = solve(_random_problem(20, cocontraction=0.5), "qp-batched")
    assert "scaling" not in coupled.settings  # OSQP's default where ADMM has to converge
