"""OpenSim's transform functions against closed forms: the FMM spline (SimmSpline) reproduces any
cubic exactly (its end conditions are the cubic's third derivative) and continues linearly beyond
its knots; the natural spline has zero curvature at its ends; Multiplier, Polynomial and Linear."""

from __future__ import annotations

import numpy as np
import pytest

from lbmsk.model.osim_functions import Constant, Linear, Multiplier, Polynomial, Spline


def test_simm_spline_reproduces_a_cubic_and_extrapolates_linearly():
    x = np.array([0.0, 0.3, 0.5, 1.1, 1.4, 2.0, 2.2])  # uneven knots
    cubic = np.poly1d([0.7, -1.3, 0.4, 0.25])
    spline = Spline.simm(x, cubic(x))
    u = np.linspace(0.0, 2.2, 301)
    np.testing.assert_allclose(spline(u), cubic(u), atol=1e-12)
    slope_end = np.polyder(cubic)(2.2)
    np.testing.assert_allclose(spline(np.array([2.5])), cubic(2.2) + 0.3 * slope_end, atol=1e-12)
    np.testing.assert_allclose(spline(np.array([-0.1])), cubic(0.0) - 0.1 * np.polyder(cubic)(0.0), atol=1e-12)


def test_simm_spline_is_not_the_natural_spline():
    """The two end conditions differ: the natural spline cannot reproduce a cubic with curvature at its ends."""
    x = np.linspace(0.0, 1.0, 6)
    y = x**3
    natural = Spline.natural(x, y)
    u = np.linspace(0.0, 1.0, 51)
    assert np.max(np.abs(natural(u) - u**3)) > 1e-3
    h = 1e-4
    curvature_at_end = (natural(np.array([1.0])) - 2 * natural(np.array([1.0 - h])) + natural(np.array([1.0 - 2 * h]))) / h**2
    assert abs(curvature_at_end[0]) < 0.05  # zero at the end knot (~ 6 for x**3)
    np.testing.assert_allclose(natural(x), y, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_short_splines_interpolate(n):
    x = np.linspace(0.0, 1.0, n)
    y = np.sin(x)
    np.testing.assert_allclose(Spline.simm(x, y)(x), y, atol=1e-12)


def test_simple_functions():
    x = np.array([-1.0, 0.0, 2.0])
    np.testing.assert_array_equal(Constant(0.3)(x), [0.3, 0.3, 0.3])
    np.testing.assert_array_equal(Linear(-1.0, 0.5)(x), [1.5, 0.5, -1.5])
    np.testing.assert_allclose(Polynomial((2.0, 0.0, -1.0))(x), 2 * x**2 - 1)  # highest power first
    np.testing.assert_allclose(Multiplier(Linear(1.0, 1.0), 0.5)(x), 0.5 * (x + 1))
