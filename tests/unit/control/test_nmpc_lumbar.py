"""NMPC with a reference that carries lumbar angles: the pelvis is fixed, so the trunk's motion does
not change the legs' dynamics. Checked twice, each able to fail:

* the equations: the implicit dynamics with the upper body on the prescribed lumbar joint
  (lbmsk.control.transcription, the branch of lbmsk.codegen.symbolic), at a fixed pelvis, give the 14
  leg rows bit-for-bit the same for a large lumbar motion as for none -- while the pelvis rows (where
  the trunk's wrench goes) change by tens of N*m, so the comparison is not vacuous;
* the closed loop: solve_nmpc on the same reference with and without a lumbar motion gives identical
  excitations and plant trajectories, and its summary says the lumbar angles are not used.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

from lbmsk import Subject  # noqa: E402
from lbmsk.control.nmpc import LUMBAR_NOTE, NMPCProblem, Reference, solve_nmpc  # noqa: E402
from lbmsk.control.transcription import implicit_dynamics_function  # noqa: E402
from lbmsk.errors import ArgumentError  # noqa: E402
from lbmsk.model.coordinates import COORDINATE_NAMES  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402

FREE = ("hip_flexion_r", "knee_angle_r")


@pytest.fixture(scope="module")
def subject():
    return Subject("male", 30, 1.78, 75.0, upper_body=True)


def _lumbar_motion(t: np.ndarray) -> np.ndarray:
    """(n, 3) rad: a trunk swinging 20 deg in extension, 10 in bending, 15 in rotation at 2 Hz."""
    w = 2 * np.pi * 2.0
    return np.stack([np.radians(20) * np.sin(w * t), np.radians(10) * np.sin(w * t + 1), np.radians(15) * np.cos(w * t)], 1)


def test_fixed_pelvis_leg_rows_do_not_see_the_lumbar_motion(subject):
    model, params = build_model(subject), mtg_parameters(subject)
    f = implicit_dynamics_function(model.skeleton, params, (), 1.0, lumbar=True)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = np.concatenate([rng.normal(size=6) * 0.2, rng.normal(size=14) * 0.5])
        qd = np.concatenate([np.zeros(6), rng.normal(size=14)])  # pelvis fixed: at rest
        qdd = np.concatenate([np.zeros(6), rng.normal(size=14) * 10])
        a, r = rng.uniform(size=28), np.zeros(6)
        still = np.asarray(f(q, qd, qdd, a, r, np.zeros(0), np.zeros(9))).ravel()
        moving = np.asarray(f(q, qd, qdd, a, r, np.zeros(0), rng.normal(size=9) * 2.0)).ravel()
        assert np.array_equal(moving[6:], still[6:])
        assert np.abs(moving[3:6] - still[3:6]).max() > 1.0  # N*m: the trunk's wrench reaches the pelvis


def test_closed_loop_unchanged_by_a_lumbar_motion(subject):
    model, params = build_model(subject), mtg_parameters(subject)
    t = np.linspace(0.0, 0.1, 11)
    q = np.zeros((t.size, 20))
    q[:, COORDINATE_NAMES.index("hip_flexion_r")] = np.radians(15) * np.sin(2 * np.pi * 2.5 * t)
    q[:, COORDINATE_NAMES.index("knee_angle_r")] = -np.radians(20) * np.sin(2 * np.pi * 2.5 * t) ** 2
    runs = []
    for lumbar in (None, _lumbar_motion(t)):
        problem = NMPCProblem(model, params, Reference(t, q, lumbar=lumbar), horizon=0.05, period=0.01, nodes=5,
                              coordinates=FREE, max_iter=2, first_iter=5)
        runs.append(solve_nmpc(problem))
    plain, with_lumbar = runs
    assert np.array_equal(plain.u, with_lumbar.u) and np.array_equal(plain.q, with_lumbar.q)
    assert np.ptp(np.degrees(plain.q[:, COORDINATE_NAMES.index("hip_flexion_r")])) > 1.0  # the legs did move
    assert plain.summary()["lumbar"] is None and with_lumbar.summary()["lumbar"] == LUMBAR_NOTE


def test_refuses_lumbar_angles_of_the_wrong_shape():
    t = np.linspace(0.0, 0.1, 11)
    with pytest.raises(ArgumentError, match=r"lumbar angles must be finite with shape \(11, 3\)"):
        Reference(t, np.zeros((11, 20)), lumbar=np.zeros((11, 2)))
    bad = np.zeros((11, 3))
    bad[4, 1] = np.nan
    with pytest.raises(ArgumentError, match="lumbar angles"):
        Reference(t, np.zeros((11, 20)), lumbar=bad)
