"""One reading of excitation rows (issue 25): ``excitation_rows = held_over_preceding_step`` (row k
applies over (t_(k-1), t_k]) is what the dynamic static optimisation's Eq. 9 transcription means;
simulate reads a file by its header and integrates held rows piecewise.

Checked against an independent construction: excitations chosen per step (full rises, full falls,
plateaus), activations from them by the implicit-midpoint recursion of Eq. 9 solved by bisection
(the dynamic solver's transcription, written here again), then the written excitations replayed
through the forward simulation. The old reading (linear interpolation of the same rows) must miss
by more than the tolerance, so the test fails if the header were ignored."""

from __future__ import annotations

import numpy as np
import pytest

from lbmsk.conventions import EXCITATION_ROWS_HELD, EXCITATION_ROWS_INTERPOLATED, EXCITATION_ROWS_KEY
from lbmsk.dynamics.forward import simulate
from lbmsk.dynamics.integrators import Integrator
from lbmsk.dynamics.signals import Signal
from lbmsk.dynamics.simulation_inputs import excitation_rows, inputs_from_storage
from lbmsk.errors import MotionFileError
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.muscle import equations as E
from lbmsk.muscle.activation import held_excitations
from lbmsk.muscle.labels import interleave, mtg_columns
from lbmsk.muscle.parameters import mtg_parameters

STEP = 1e-3  # s, the dynamic solver's frames on a 1 kHz trial
ALL_BUT_ONE = [name for name in COORDINATE_NAMES if name != "ankle_adduction_l"]  # activations do not need the skeleton


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


@pytest.fixture(scope="module")
def params(male):
    return mtg_parameters(male)


def _midpoint_step(a_prev: np.ndarray, u: np.ndarray, h: float, t_act: float, t_deact: float) -> np.ndarray:
    """a_k solving (a_k - a_prev) / h = f(u, (a_k + a_prev) / 2) by bisection (monotonic in a_k)."""
    lo, hi = np.zeros_like(a_prev), np.ones_like(a_prev)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        g = (mid - a_prev) / h - E.activation_rate(u, 0.5 * (mid + a_prev), t_act, t_deact)
        lo, hi = np.where(g < 0.0, mid, lo), np.where(g < 0.0, hi, mid)
    return 0.5 * (lo + hi)


@pytest.fixture(scope="module")
def history(params):
    """(time (n,), u (2, n, 14) held rows, a (2, n, 14)): 0.3 s at 1 kHz with jumps 0 -> 1 -> 0 -> 0.4."""
    n = 301
    time = 0.5 + STEP * np.arange(n)
    pattern = np.select([np.arange(n) < 40, np.arange(n) < 100, np.arange(n) < 180], [0.05, 1.0, 0.0], 0.4)
    phase = np.linspace(0.0, 1.0, 28).reshape(2, 14)
    u = np.clip(pattern[None, :, None] * (0.6 + 0.4 * phase[:, None, :]), 0.0, 1.0)
    a = np.empty_like(u)
    a[:, 0] = 0.05
    for k in range(1, n):
        a[:, k] = _midpoint_step(a[:, k - 1], u[:, k], STEP, params.t_act, params.t_deact)
    u[:, 0] = u[:, 1]  # the first row repeats the second, as the solver writes it
    return time, u, a


def _write(path, time, u, rows: str | None, name="lbmsk static optimization excitations", solver=None):
    header = {"contents": "excitations"}
    if rows is not None:
        header[EXCITATION_ROWS_KEY] = rows
    if solver is not None:
        header["solver"] = solver
    write_storage(path, time, mtg_columns(), interleave(u), name=name, header=header)
    return read_storage(path)


def _replay(model, params, storage, a0, t_end, method="rk4", rows=None):
    signal, notes = inputs_from_storage(storage, "excitation", rows=rows)
    integrator = Integrator(method=method, dt=STEP) if method == "rk4" else Integrator(method=method, output_dt=STEP)
    result = simulate(model, "excitation", signal, t_end, params=params, a0=a0, locked=ALL_BUT_ONE, integrator=integrator)
    return result, notes


def test_held_excitations_invert_the_midpoint_transcription(history, params):
    """The written excitations are exactly those that carry the activations row to row."""
    time, u, a = history
    back = held_excitations(a, np.diff(time), params.t_act, params.t_deact)
    assert np.abs(back - u).max() < 1e-9


def test_held_signal_reads_row_k_over_the_step_before_it():
    time = np.array([0.0, 0.1, 0.2])
    values = np.array([[1.0], [2.0], [3.0]])
    held = Signal(time, values, hold=True)
    for t, want in ((-1.0, 1.0), (0.0, 1.0), (0.05, 2.0), (0.1, 2.0), (0.1000001, 3.0), (0.2, 3.0), (5.0, 3.0)):
        assert held(t)[0] == want, t
    assert held.sample(np.array([0.0, 0.05, 0.1, 0.15, 0.2]))[:, 0].tolist() == [1.0, 2.0, 2.0, 3.0, 3.0]
    assert Signal(time, values)(0.05)[0] == pytest.approx(1.5)  # the interpolated reading, for contrast
    assert held.breakpoints(0.0, 0.2).tolist() == [0.1]
    held.freeze(0.15)
    assert held(0.1)[0] == 3.0  # inside a step the integrator sees that step's row at both ends
    held.freeze(None)
    assert held(0.1)[0] == 2.0


@pytest.mark.parametrize("method", ["rk4", "RK45"])
def test_replay_of_held_rows_reproduces_the_activations(model, params, history, tmp_path, method):
    time, u, a = history
    storage = _write(tmp_path / "excitations.sto", time, u, EXCITATION_ROWS_HELD)
    result, notes = _replay(model, params, storage, a[:, 0], time[-1], method)
    assert any(f"read as {EXCITATION_ROWS_HELD} (its header's {EXCITATION_ROWS_KEY})" in n for n in notes)
    replayed = np.stack([np.stack([np.interp(time, result.time, result.a[i, :, j]) for j in range(14)], axis=1)
                         for i in range(2)])
    error = np.abs(replayed - a).max()
    assert error < 1e-3, error
    # the old reading of the same rows (linear interpolation) misses by far more: the test can fail
    old, _ = _replay(model, params, storage, a[:, 0], time[-1], method, rows=EXCITATION_ROWS_INTERPOLATED)
    old_a = np.stack([np.stack([np.interp(time, old.time, old.a[i, :, j]) for j in range(14)], axis=1) for i in range(2)])
    assert np.abs(old_a - a).max() > 5 * max(error, 1e-3)


def test_files_without_the_header(history, tmp_path):
    """Without excitation_rows: linear interpolation is assumed and said, except lbmsk so --solver
    dynamic's older files (solver=dynamic), whose rows were always held."""
    time, u, _ = history
    plain = _write(tmp_path / "plain.sto", time, u, None, name="my excitations")
    assert excitation_rows(plain) == (EXCITATION_ROWS_INTERPOLATED, f"no {EXCITATION_ROWS_KEY} in its header: assumed")
    old_dynamic = _write(tmp_path / "old.sto", time, u, None, solver="dynamic")
    assert excitation_rows(old_dynamic)[0] == EXCITATION_ROWS_HELD
    old_exact = _write(tmp_path / "old_exact.sto", time, u, None, solver="exact")
    assert excitation_rows(old_exact)[0] == EXCITATION_ROWS_INTERPOLATED
    signal, notes = inputs_from_storage(plain, "excitation")
    assert not signal.hold and "assumed" in notes[-1]


def test_unknown_reading_is_refused_naming_the_file(history, tmp_path):
    time, u, _ = history
    bad = _write(tmp_path / "bad.sto", time, u, "zero_order_hold")
    with pytest.raises(MotionFileError, match=r"bad\.sto: header excitation_rows=zero_order_hold is not one of"):
        inputs_from_storage(bad, "excitation")
    good = _write(tmp_path / "good.sto", time, u, EXCITATION_ROWS_HELD)
    assert inputs_from_storage(good, "excitation")[0].hold
