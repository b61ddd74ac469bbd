"""lbmsk's own Butterworth design, zero-phase filter and spline solves (lbmsk.signal.butterworth,
banded, bspline, cubic_spline: numpy and plain Python, no scipy) against independent references:
scipy's public ``butter``/``sosfiltfilt``, ``make_interp_spline``, ``CubicSpline`` and
``scipy.linalg.lapack.dgbsv``/``dgtsv`` (the same arithmetic, so compared bit for bit with
``assert_array_equal``), and closed forms (the Butterworth magnitude response, polynomials the
splines reproduce). Also: no lbmsk module reaches into scipy's private modules or loads a LAPACK
library by hand, and the numbers do not depend on what was imported before."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

signal = pytest.importorskip("scipy.signal")
interpolate = pytest.importorskip("scipy.interpolate")
from scipy.linalg import lapack  # noqa: E402

import lbmsk  # noqa: E402
from lbmsk.signal import banded, bspline, butterworth, cubic_spline, filtering  # noqa: E402

RNG = np.random.default_rng(20261216)


@pytest.fixture(autouse=True)
def _same_draws_in_any_order():
    """Each test draws from a fresh generator: its data do not depend on which tests ran before it
    in this process (pytest-xdist distributes them differently from run to run)."""
    global RNG
    RNG = np.random.default_rng(20261216)
METHODS = ("python", "numpy", "scipy")


@pytest.mark.parametrize("order", range(1, 9))
def test_butter_lowpass_sos_is_scipys(order):
    for wn in [1e-4, 0.012, 0.5, 0.98, *RNG.uniform(0.001, 0.999, 25)]:
        np.testing.assert_array_equal(butterworth.butter_lowpass_sos(order, wn),
                                      signal.butter(order, wn, btype="low", output="sos"))


@pytest.mark.parametrize("order", [1, 2, 4, 5])
def test_butter_response_is_the_closed_form(order):
    """|H(e^jw)|^2 = 1 / (1 + (tan(w/2) / tan(wc/2))^(2N)) (bilinear transform with prewarping),
    evaluated from the sections themselves: a wrong order or cutoff fails."""
    wn = 0.13
    sos = butterworth.butter_lowpass_sos(order, wn)
    w = np.linspace(0.01, 0.9, 40) * np.pi
    z = np.exp(-1j * w)
    h = np.prod([(s[0] + s[1] * z + s[2] * z**2) / (s[3] + s[4] * z + s[5] * z**2) for s in sos], axis=0)
    expected = 1.0 / (1.0 + (np.tan(w / 2) / np.tan(np.pi * wn / 2)) ** (2 * order))
    np.testing.assert_allclose(np.abs(h) ** 2, expected, rtol=1e-9, atol=1e-15)
    wrong_order = 1.0 / (1.0 + (np.tan(w / 2) / np.tan(np.pi * wn / 2)) ** (2 * order + 2))
    wrong_cutoff = 1.0 / (1.0 + (np.tan(w / 2) / np.tan(np.pi * 1.05 * wn / 2)) ** (2 * order))
    assert np.abs(np.abs(h) ** 2 - wrong_order).max() > 1e-3
    assert np.abs(np.abs(h) ** 2 - wrong_cutoff).max() > 1e-3


def test_butter_rejects_bad_cutoff_and_order():
    for wn in (0.0, 1.0, -0.1, 1.5):
        with pytest.raises(ValueError):
            butterworth.butter_lowpass_sos(4, wn)
    with pytest.raises(ValueError):
        butterworth.butter_lowpass_sos(0, 0.5)


def test_sosfiltfilt_is_scipys_on_every_method():
    for trial in range(40):
        order, wn = int(RNG.integers(1, 9)), RNG.uniform(0.003, 0.95)
        n = int(RNG.integers(2, 600))
        shape = (n,) if trial % 3 == 0 else (n, int(RNG.integers(1, 7))) if trial % 3 == 1 else (n, 2, 3)
        x = RNG.normal(size=shape) * 10.0 ** RNG.uniform(-3, 3)
        sos = signal.butter(order, wn, output="sos")
        reference = signal.sosfiltfilt(sos, x, axis=0, padtype=None)
        for method in (None, *METHODS):
            np.testing.assert_array_equal(butterworth.sosfiltfilt_nopad(sos, x, method), reference)


def test_sosfiltfilt_filters():
    """A DC level passes unchanged and a tone far above the cutoff is gone."""
    sos = butterworth.butter_lowpass_sos(4, 0.05)
    t = np.arange(2000)
    for method in METHODS[:2]:
        y = butterworth.sosfiltfilt_nopad(sos, 3.0 + np.sin(0.8 * np.pi * t), method)
        assert np.abs(y[500:1500] - 3.0).max() < 1e-6


def test_filter_method_by_size_alone():
    assert butterworth.filter_method(2701, 6, 2) == "python"  # the walk's force plates
    assert butterworth.filter_method(500, 200, 2) == "numpy"  # many signals
    assert butterworth.filter_method(12_000, 6, 2) == "scipy"  # long records: the compiled loop
    assert butterworth.filter_method(12_000, 20, 2) == "scipy"


@pytest.mark.parametrize("irregular", [False, True])
def test_spline_derivatives_are_scipys(irregular):
    for n in [3, 4, 5, 6, 7, 11, 73, *RNG.integers(8, 700, 12)]:
        n = int(n)
        k = min(5, n - 1)
        x = np.cumsum(RNG.uniform(0.05, 3.0, n)) * 1e-3 + 0.4 if irregular else 0.4 + np.arange(n) / 60.0
        y = RNG.normal(size=(n, int(RNG.integers(1, 5))))
        reference = interpolate.make_interp_spline(x, y, k=k, axis=0)
        t, c = bspline.interpolating_coefficients(x, y, k)
        np.testing.assert_array_equal(bspline.derivative_at(t, c, k, 0, x), reference(x))
        for nu in (1, 2):
            np.testing.assert_array_equal(bspline.derivative_at(t, c, k, nu, x), reference.derivative(nu)(x))


def test_filtering_spline_derivatives_is_scipys_and_exact_on_a_polynomial():
    time = np.linspace(0.0, 1.0, 201)
    values = np.stack([time**5 - 2 * time**3, np.sin(3 * time)], axis=1)
    q, qd, qdd = filtering.spline_derivatives(time, values)
    reference = interpolate.make_interp_spline(time, values, k=5, axis=0)
    np.testing.assert_array_equal(qd, reference.derivative(1)(time))
    np.testing.assert_array_equal(qdd, reference.derivative(2)(time))
    # a quintic is reproduced exactly by the quintic spline: its derivatives in closed form
    np.testing.assert_allclose(qd[:, 0], 5 * time**4 - 6 * time**2, atol=1e-9)
    np.testing.assert_allclose(qdd[:, 0], 20 * time**3 - 12 * time, atol=1e-7)
    one_d = filtering.spline_derivatives(time, values[:, 1])
    np.testing.assert_array_equal(one_d[2], qdd[:, 1])


def test_cubic_spline_values_are_scipys():
    for trial in range(30):
        n = int(RNG.integers(4, 800))
        x = np.cumsum(RNG.uniform(0.05, 3.0, n)) / 600 if trial % 2 else np.arange(n) / 600.0
        y = RNG.normal(size=(n, 6)) * 100
        x_new = np.concatenate([x[:3], x[-2:], RNG.uniform(x[0] - 0.01, x[-1] + 0.01, 50)])
        np.testing.assert_array_equal(cubic_spline.cubic_spline_values(x, y, x_new),
                                      interpolate.CubicSpline(x, y, axis=0)(x_new))


def test_filtering_resample_is_scipys_and_exact_on_a_cubic():
    time = np.sort(RNG.uniform(0, 1, 40))
    values = np.stack([2 * time**3 - time + 1, np.cos(time)], axis=1)
    new_time = np.linspace(time[0], time[-1], 77)
    out = filtering.resample(time, values, new_time)
    np.testing.assert_array_equal(out, interpolate.CubicSpline(time, values, axis=0)(new_time))
    np.testing.assert_allclose(out[:, 0], 2 * new_time**3 - new_time + 1, atol=1e-12)


def test_banded_solves_are_lapacks_with_pivoting():
    """Random (not diagonally dominant) band and tridiagonal matrices, so that rows are
    interchanged: the numpy solves equal scipy.linalg.lapack's dgbsv / dgtsv bit for bit, solve
    the system, and report an exactly singular matrix as LAPACK does."""
    for _ in range(30):
        # n >= 2: scipy's dgtsv wrapper refuses the empty sub-diagonal of a 1 x 1 system
        n, kl, ku = int(RNG.integers(2, 200)), int(RNG.integers(0, 6)), int(RNG.integers(0, 6))
        ab = RNG.normal(size=(2 * kl + ku + 1, n))
        rhs = RNG.normal(size=(n, 3))
        _, _, reference, info = lapack.dgbsv(kl, ku, np.asfortranarray(ab), rhs.copy())
        ours, our_info = banded.gbsv(kl, ku, ab, rhs)
        # with ku = 0 some of these random bands are exactly singular at the last pivot, for LAPACK
        # too (e.g. n = 173, kl = 3): the same info, and then no solution to compare
        assert our_info == info
        dl, d, du = RNG.normal(size=n - 1), RNG.normal(size=n), RNG.normal(size=n - 1)
        if info == 0:
            np.testing.assert_array_equal(ours, reference)
            dense = np.zeros((n, n))
            for i in range(n):
                for j in range(max(0, i - kl), min(n, i + ku + 1)):
                    dense[i, j] = ab[kl + ku + i - j, j]
            np.testing.assert_allclose(dense @ ours, rhs, atol=1e-8 * max(1.0, np.abs(ours).max()))
        _, _, _, reference, info = lapack.dgtsv(dl, d, du, rhs.copy())
        ours, our_info = banded.gtsv(dl, d, du, rhs)
        assert our_info == info == 0
        np.testing.assert_array_equal(ours, reference)
    singular = np.zeros((4, 5))
    singular[2] = [1.0, 1.0, 0.0, 1.0, 1.0]  # (kl, ku) = (1, 1); the third pivot is zero
    assert banded.gbsv(1, 1, singular, np.ones((5, 1)))[1] == lapack.dgbsv(1, 1, singular.copy(order="F"), np.ones((5, 1)))[3]


def test_long_systems_go_to_scipy_with_the_same_numbers(monkeypatch):
    time = np.cumsum(RNG.uniform(0.5, 1.5, 120)) * 1e-2
    values = np.cumsum(RNG.normal(size=(120, 3)), axis=0)
    new_time = np.linspace(time[0], time[-1], 57)
    own = (*filtering.spline_derivatives(time, values), filtering.resample(time, values, new_time))
    monkeypatch.setattr(banded, "SCIPY_MIN_ROWS", {"gbsv": 0, "gtsv": 0})
    via_scipy = (*filtering.spline_derivatives(time, values), filtering.resample(time, values, new_time))
    for a, b in zip(own, via_scipy):
        np.testing.assert_array_equal(a, b)


def test_lowpass_same_numbers_on_every_method(monkeypatch):
    values = np.cumsum(RNG.normal(size=(900, 4)), axis=0)
    own = filtering.lowpass(values, 1000.0, 6.0)
    for method in METHODS:
        monkeypatch.setattr(butterworth, "filter_method", lambda *_, m=method: m)
        np.testing.assert_array_equal(filtering.lowpass(values, 1000.0, 6.0), own)


_PIPELINE = ("import hashlib, sys, numpy as np\n"
             "{first}"
             "from lbmsk.signal import filtering as f\n"
             "rng = np.random.default_rng(7); t = np.arange(2000) / 600.0\n"
             "v = np.cumsum(rng.normal(size=(2000, 6)), 0)\n"
             "low = f.lowpass(v, 600.0, 6.0); q = f.spline_derivatives(t[::10], low[::10])\n"
             "r = f.resample(t + 1e-4 * np.sin(t), v, t[5:-5])\n"
             "print(hashlib.sha256(b''.join(a.tobytes() for a in (low, *q, r))).hexdigest())\n"
             "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))\n")


def test_same_numbers_whether_or_not_scipy_was_imported_first():
    """The code path depends on the input size alone: importing scipy.signal, scipy.interpolate
    and scipy.linalg first changes nothing; without them, no scipy module is loaded at all."""
    digests, loaded = {}, {}
    for first in ("", "import scipy.signal, scipy.interpolate, scipy.linalg\n"):
        done = subprocess.run([sys.executable, "-c", _PIPELINE.format(first=first)], capture_output=True, text=True,
                              check=True)
        digests[first], loaded[first] = done.stdout.splitlines()
    assert loaded[""] == "[]"
    assert "scipy.signal" in loaded["import scipy.signal, scipy.interpolate, scipy.linalg\n"]
    assert len(set(digests.values())) == 1, digests


_PRIVATE_SCIPY = re.compile(r"\bscipy(?:\.[A-Za-z]\w*)*\._\w+")
_HAND_LOADED_LAPACK = re.compile(r"openblas|lapack|scipy\.libs|\.dylibs|_sosfilt", re.IGNORECASE)


def test_no_private_scipy_and_no_hand_loaded_lapack():
    """No lbmsk module names a private scipy module (``scipy.<...>._name``, in an import or a
    string), and none that uses ctypes or importlib's file loaders mentions LAPACK / OpenBLAS /
    scipy's bundled libraries."""
    package = Path(lbmsk.__file__).parent
    offenders = []
    for path in sorted(package.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        tree = ast.parse(text)
        names = [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
        names += [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names]
        names += [node.value for node in ast.walk(tree) if isinstance(node, ast.Constant) and isinstance(node.value, str)]
        for name in names:
            if _PRIVATE_SCIPY.search(name):
                offenders.append(f"{path.relative_to(package)}: {name[:80]!r}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "scipy" and any(a.name.startswith("_") for a in node.names):
                offenders.append(f"{path.relative_to(package)}: from scipy import _...")
        code = "\n".join(line.split("#")[0] for line in text.splitlines())
        if re.search(r"\bctypes\b|spec_from_file_location|ExtensionFileLoader", code) and _HAND_LOADED_LAPACK.search(code):
            offenders.append(f"{path.relative_to(package)}: ctypes / file loader next to LAPACK")
    assert not offenders, offenders
    assert _PRIVATE_SCIPY.search("scipy.signal._sosfilt") and _PRIVATE_SCIPY.search("scipy._lib._util")
    assert not _PRIVATE_SCIPY.search("scipy.linalg.lapack")
