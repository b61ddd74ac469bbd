"""Time columns as files print them: a uniform grid rounded to a few decimals (OpenSim writes its
GRF files to 4), and real jitter. Inverse dynamics must not differentiate either as if exact.

Reference: the bundled squat's generator (lbmsk.examples) gives q(t) in closed form and ground
reactions that balance the model exactly, so the true pelvis residual is 0 and the true joint
moments come from the same squat on an exact fine grid without filtering."""

from __future__ import annotations

import numpy as np
import pytest

from lbmsk import build_model, inverse_dynamics
from lbmsk.examples import EXAMPLE_SUBJECT, SQUAT_DURATION_S, balancing_ground_reactions, squat_coordinates
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.loads import ExternalForce
from lbmsk.signal.filtering import printed_decimals, spline_derivatives, uniform_time_base

HIP = "hip_flexion_r"


@pytest.fixture(scope="module")
def squat():
    model = build_model(EXAMPLE_SUBJECT)
    fine = np.linspace(0.0, SQUAT_DURATION_S, 4001)  # 2 kHz, exact
    q = squat_coordinates(model, fine)
    _, qd, qdd = spline_derivatives(fine, q)
    grf = balancing_ground_reactions(model, q, qd, qdd)
    loads = [ExternalForce(f"{side}_foot", f"foot_{side}", fine, grf[f"{side}_force"], grf[f"{side}_point"],
                           grf[f"{side}_torque"], None, None, None) for side in ("r", "l")]
    return model, loads


def _errors(model, loads, tmp_path, time, name):
    """(max |pelvis residual force| N, max |hip moment error| N*m) of ID from a file whose time
    column is ``time`` and whose angles are the squat's at those times (degrees, as OpenSim writes)."""
    true_time = np.asarray(time, dtype=float)
    q = squat_coordinates(model, true_time)
    q_file = q.copy()
    rotations = [not c.translational for c in model.coordinates]
    q_file[:, rotations] = np.degrees(q_file[:, rotations])
    path = tmp_path / f"{name}.mot"
    write_storage(path, time, model.coordinate_names, q_file, name=name, in_degrees=True)
    result = inverse_dynamics(model, read_motion(path, model), loads, lowpass=6.0)
    truth = inverse_dynamics(model, _exact_motion(model, result.time), loads, lowpass=0)
    keep = (result.time > 0.1) & (result.time < SQUAT_DURATION_S - 0.1)  # as the README advises
    residual = np.abs(result.pelvis_residuals[keep, :3]).max()
    hip = np.abs(result.column(HIP) - truth.column(HIP))[keep].max()
    return residual, hip, result


def _exact_motion(model, time):
    from lbmsk.model.motion import Motion

    return Motion(time, squat_coordinates(model, time))


def test_printed_decimals():
    assert printed_decimals(np.array([0.0, 0.0017, 0.0033])) == 4
    assert printed_decimals(np.array([0.0, 0.5, 1.0])) == 1
    assert printed_decimals(np.arange(5) / 3.0) is None


def test_time_base_kinds():
    grid = np.arange(601) / 600.0
    assert uniform_time_base(grid).kind == "exact"
    assert uniform_time_base(grid).time is not None
    rounded = uniform_time_base(np.round(grid, 4))
    assert rounded.kind == "rounded" and rounded.decimals == 4
    np.testing.assert_allclose(rounded.time, grid, rtol=0, atol=1e-12)
    jitter = grid + np.random.default_rng(1).uniform(-0.05, 0.05, grid.size) / 600.0
    assert uniform_time_base(jitter).kind == "irregular"


@pytest.mark.parametrize("rate, decimals", [(600.0, 4), (120.0, 3)])
def test_rounded_time_column_gives_the_exact_file_errors(squat, tmp_path, rate, decimals):
    model, loads = squat
    exact_time = np.arange(int(SQUAT_DURATION_S * rate) + 1) / rate
    exact = _errors(model, loads, tmp_path, exact_time, "exact")
    rounded = _errors(model, loads, tmp_path, np.round(exact_time, decimals), "rounded")
    # lbmsk 0.1: 703 N and +-45 N*m at 600 Hz / 4 decimals (against 1 N and 2-3 N*m exact)
    assert rounded[0] <= 2.0 * exact[0] + 0.5, (rounded, exact)
    assert rounded[1] <= 2.0 * exact[1] + 0.5, (rounded, exact)
    assert any("printed to" in note for note in rounded[2].notes)


def test_jittered_time_column_is_resampled(squat, tmp_path):
    model, loads = squat
    rate = 200.0
    exact_time = np.arange(int(SQUAT_DURATION_S * rate) + 1) / rate
    jitter = np.random.default_rng(7).uniform(-0.05, 0.05, exact_time.size) / rate  # 5 % of a step
    jitter[[0, -1]] = 0.0
    exact = _errors(model, loads, tmp_path, exact_time, "exact")
    jittered = _errors(model, loads, tmp_path, exact_time + jitter, "jittered")
    assert jittered[0] <= 2.0 * exact[0] + 0.5, (jittered, exact)
    assert jittered[1] <= 2.0 * exact[1] + 0.5, (jittered, exact)
    assert any("resampled onto a uniform" in note for note in jittered[2].notes)
