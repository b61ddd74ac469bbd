"""The functions OpenSim models use for joint transforms and couplings, evaluated as OpenSim does.

A source model's TransformAxis (and a CoordinateCouplerConstraint) maps a coordinate value x
(rad or m) to a rotation angle (rad) or translation (m) with one of: ``Constant``,
``LinearFunction`` (slope, intercept), ``PolynomialFunction`` (highest power first),
``SimmSpline`` (the Forsythe-Malcolm-Moler cubic spline OpenSim uses: end conditions from the
third divided differences of the four end points; linear beyond the knots), ``NaturalCubicSpline``
and ``MultiplierFunction`` (scale times an inner function). All are vectorised over x.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["Constant", "Linear", "Multiplier", "OsimFunction", "Polynomial", "Spline"]


class OsimFunction:
    """f(x) for an array of x."""

    def __call__(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Constant(OsimFunction):
    value: float

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.full(np.shape(x), self.value)


@dataclasses.dataclass(frozen=True)
class Linear(OsimFunction):
    slope: float
    intercept: float

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.slope * np.asarray(x, dtype=float) + self.intercept


@dataclasses.dataclass(frozen=True)
class Polynomial(OsimFunction):
    coefficients: tuple[float, ...]  # highest power first, as OpenSim's PolynomialFunction

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.polyval(np.asarray(self.coefficients), np.asarray(x, dtype=float))


@dataclasses.dataclass(frozen=True)
class Multiplier(OsimFunction):
    inner: OsimFunction
    scale: float

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.scale * self.inner(x)


@dataclasses.dataclass(frozen=True)
class Spline(OsimFunction):
    """A cubic spline through (x, y): piecewise y_i + b_i dx + c_i dx^2 + d_i dx^3."""

    x: np.ndarray
    y: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    linear_ends: bool  # SimmSpline extrapolates linearly; the natural spline continues its end cubic

    @classmethod
    def simm(cls, x, y) -> Spline:
        """OpenSim's SimmSpline (FMM end conditions)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        b, c, d = _fmm_coefficients(x, y)
        return cls(x, y, b, c, d, True)

    @classmethod
    def natural(cls, x, y) -> Spline:
        """OpenSim's NaturalCubicSpline (zero second derivative at both ends)."""
        # deferred for start-up: scipy.interpolate 60 ms
        from scipy.interpolate import CubicSpline

        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        if x.size < 3:
            slope = np.diff(y) / np.diff(x) if x.size == 2 else np.zeros(1)
            b = np.full(x.size, slope[0])
            return cls(x, y, b, np.zeros(x.size), np.zeros(x.size), False)
        spline = CubicSpline(x, y, bc_type="natural")
        coefficients = spline.c  # (4, n-1): d, c, b, y
        last = x[-1] - x[-2]
        d = np.append(coefficients[0], coefficients[0, -1])
        c = np.append(coefficients[1], coefficients[1, -1] + 3.0 * coefficients[0, -1] * last)
        b = np.append(coefficients[2], float(spline(x[-1], 1)))
        return cls(x, y, b, c, d, False)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        u = np.asarray(x, dtype=float)
        if self.x.size == 1:
            return np.full(u.shape, self.y[0])
        i = np.clip(np.searchsorted(self.x, u, side="right") - 1, 0, self.x.size - 2)
        dx = u - self.x[i]
        value = self.y[i] + dx * (self.b[i] + dx * (self.c[i] + dx * self.d[i]))
        if self.linear_ends:
            below, above = u < self.x[0], u > self.x[-1]
            value = np.where(below, self.y[0] + (u - self.x[0]) * self.b[0], value)
            value = np.where(above, self.y[-1] + (u - self.x[-1]) * self.b[-1], value)
        return value


def _fmm_coefficients(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """b, c, d of the Forsythe-Malcolm-Moler spline (the routine OpenSim's SimmSpline uses)."""
    n = x.size
    b, c, d = np.zeros(n), np.zeros(n), np.zeros(n)
    if n < 2:
        return b, c, d
    if n < 3:
        b[:] = (y[1] - y[0]) / (x[1] - x[0])
        return b, c, d
    d[0] = x[1] - x[0]
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, n - 1):
        d[i] = x[i + 1] - x[i]
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0], b[n - 1] = -d[0], -d[n - 2]
    c[0] = c[n - 1] = 0.0
    if n > 3:
        c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
        c[n - 1] = c[n - 2] / (x[n - 1] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4])
        c[0] = c[0] * d[0] ** 2 / (x[3] - x[0])
        c[n - 1] = -c[n - 1] * d[n - 2] ** 2 / (x[n - 1] - x[n - 4])
    for i in range(1, n):
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[n - 1] /= b[n - 1]
    for i in range(n - 2, -1, -1):
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[n - 1] = (y[n - 1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[n - 1])
    for i in range(n - 1):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] = 3.0 * c[i]
    c[n - 1] = 3.0 * c[n - 1]
    d[n - 1] = d[n - 2]
    return b, c, d
