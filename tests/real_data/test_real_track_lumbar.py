"""``track`` on the shared Gait2354 walk (0.6-1.2 s, 20 intervals, as tests/real_data/test_real_track.py)
with the upper body on the prescribed lumbar joint, its angles the walk's own, against the same
problem with the trunk welded at its neutral posture (~19 deg off the walk's).

Tolerances (measured 2026-12-24 in benchmarks/bench_track_lumbar.py --quick, numbers in
benchmarks/README.md): with the lumbar joint the pelvis_tilt residual RMS is 4.0 N*m, welded 10.6 N*m
(the whole walk: 23 N*m welded); the bound of 7 N*m sits between them, below issue 25's target of
10 N*m, so the test fails on the welded trunk. Hip, knee and ankle tracking RMS <= 2 deg (the target;
measured 1.63). The lumbar moments are the torque the trunk's measured motion needs: the extension
moment holds the 35.7 kg upper body flexed 18-20 deg forward on the pelvis (its COM 0.29 m above the
LJC: 30 N*m of gravity moment with the pelvis level, an extensor's, positive about +Z); over the window
its mean must be that gravity moment within a factor of two (the pelvis's own tilt and accelerations
change it) and its peak below 120 N*m."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import shared_data

pytest.importorskip("casadi")

from lbmsk import Subject  # noqa: E402
from lbmsk.control.track import solve_tracking, tracking_problem  # noqa: E402
from lbmsk.io.external_loads import read_external_loads  # noqa: E402
from lbmsk.io.motion import read_motion  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402

JOINTS = tuple(f"{j}_{s}" for s in "rl" for j in ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle"))
TILT_RMS_NM = 7.0


def _walk(folder, model):
    motion = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim",
                         source_model=folder / "subject01_simbody.osim")
    assert motion.lumbar is not None, motion.notes  # from the source model's torso on its pelvis
    return motion


@pytest.fixture(scope="module")
def runs():
    folder = shared_data("opensim_gait2354_walk1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(Subject("male", 25, 1.75, 72.6, upper_body=True))
        motion = _walk(folder, model)
        loads = read_external_loads(folder / "subject01_walk1_grf.xml")
        out = {}
        for name, m in (("lumbar", motion), ("welded", _without_lumbar(motion))):
            problem = tracking_problem(model, m, loads, nodes=20, time_range=(0.6, 1.2))
            out[name] = solve_tracking(problem)
    return out


def _without_lumbar(motion):
    import dataclasses

    return dataclasses.replace(motion, lumbar=None)


def test_lumbar_joint_brings_the_pelvis_residual_down_and_tracks(runs):
    result = runs["lumbar"]
    assert result.success, result.status
    assert result.problem.lumbar_source == "motion"
    summary = result.summary()
    tilt = summary["residuals"]["pelvis_tilt"]
    assert tilt["rms"] <= TILT_RMS_NM, tilt
    rms = result.tracking_rms()
    assert max(rms[k] for k in JOINTS) <= 2.0, {k: rms[k] for k in JOINTS}
    # the prescribed angles are the walk's (filtered), not the neutral posture
    extension = np.degrees(result.problem.lumbar[:, 0])
    assert -25.0 < extension.min() < extension.max() < -10.0, (extension.min(), extension.max())
    moments = result.lumbar_moments
    assert moments is not None and moments.shape == (result.time.size, 3)
    assert 15.0 < moments[:, 0].mean() < 60.0 and np.abs(moments[:, 0]).max() < 120.0, moments[:, 0]
    assert summary["lumbar"]["moments_Nm"]["lumbar_extension"]["peak"] == pytest.approx(np.abs(moments[:, 0]).max())


def test_the_welded_trunk_fails_the_same_bound(runs):
    """The bound discriminates: the same window with the trunk welded leaves more than it."""
    result = runs["welded"]
    assert result.success, result.status
    assert result.problem.lumbar_source == "neutral" and not result.problem.lumbar[:, :3].any()
    assert result.summary()["residuals"]["pelvis_tilt"]["rms"] > TILT_RMS_NM
