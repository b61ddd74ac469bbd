"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/control/test_track.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import REPO, shared_data

pytest.importorskip("casadi")

from lbmsk import Subject  # noqa: E402
from lbmsk.control.track import solve_tracking, tracking_problem  # noqa: E402
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.multibody import build_model  # noqa: E402

EXAMPLE = REPO / "data" / "examples"
SQUAT = [str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"), "--subject", str(EXAMPLE / "subject.toml")]
DURATION = 0.4  # s of the synthetic motion
# (joint, 0 "+" / 1 "-" MTG, peak excitation added): 14-29 deg of hip and knee motion
PULSES = (("hip_flexion_r", 0, 0.02), ("knee_angle_r", 1, 0.015), ("hip_flexion_l", 1, 0.015), ("knee_angle_l", 0, 0.01),
          ("ankle_angle_r", 0, 0.0125))


def test_walk_converges_within_bounds():
    folder = shared_data("opensim_gait2354_walk1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.75, 72.6, upper_body=True)
        model = build_model(subject)
        motion = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim",
                             source_model=folder / "subject01_simbody.osim")
        problem = tracking_problem(model, motion, read_external_loads(folder / "subject01_walk1_grf.xml"), nodes=20,
                                   time_range=(0.6, 1.2))
    result = solve_tracking(problem)
    assert result.success, result.status
    b = problem.bounds
    assert np.all(result.q >= b.q_lower - 1e-6) and np.all(result.q <= b.q_upper + 1e-6)
    assert np.all(np.abs(result.qd) <= b.qd_upper + 1e-6)
    assert result.activations.min() >= 0.0 and result.activations.max() <= 1.0
    assert result.excitation_clip < 1e-3
    rms = result.tracking_rms()
    for name in ("hip_flexion_r", "hip_flexion_l", "knee_angle_r", "knee_angle_l", "ankle_angle_r", "ankle_angle_l"):
        assert rms[name] < 5.0, (name, rms[name])
    summary = result.summary()
    assert summary["max_residual_force_percent_body_weight"] < 25.0, summary["residuals"]
    # the coordinates the source model does not move (its constant subtalar) are locked, as lbmsk so
    # locks them: held still, their torque reported; the ground reaction's own moment about the ankle
    # adduction axis is 10-14 N*m in this walk (static optimisation's lock measures 10.8 / 10.9 N*m)
    # the coordinates the source model does not move (its constant subtalar) are locked, as lbmsk so
    # locks them: held still at their reference mean, never rotated into another axis, and the torque
    # that holds them (their MTGs') reported; static optimisation's lock of the same window needs
    # 3-15 N*m (measured)
    assert set(problem.locked) == set(motion.unmeasured) >= {"ankle_adduction_r", "ankle_adduction_l"}
    peaks = summary["max_locked_torque_Nm"]
    assert set(peaks) == set(problem.locked)
    for name in problem.locked:
        i = COORDINATE_NAMES.index(name)
        assert np.ptp(result.q[:, i]) < 1e-9 and np.abs(result.qd[:, i]).max() < 1e-9, name
        assert abs(result.q[0, i] - problem.q_ref[:, i].mean()) < 1e-9, name
        # lower bound: the MTGs do hold a load. ankle_adduction_l's is small in this window (the left
        # foot leaves the ground at 0.78 s with its COP near the adduction axis): peak 0.37 N*m with the
        # prescribed lumbar joint, 1.68 with the trunk welded (at the first node only); the others 4-19
        assert 0.1 < peaks[name] < 40.0, (name, peaks)
        assert np.allclose(peaks[name], np.abs(result.joint_torques[:, i - 6]).max()), name
