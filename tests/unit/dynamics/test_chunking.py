"""Long trials are processed in blocks of frames to bound memory: the blocks give the numbers of
one pass over all frames, bit for bit (every operation is per frame)."""

from __future__ import annotations

import numpy as np

from lbmsk.dynamics import inverse
from lbmsk.dynamics.inverse import ExternalWrench, external_generalized_forces
from lbmsk.model.multibody import build_model
from lbmsk.model.subject import Subject


def test_external_generalized_forces_in_blocks_equal_one_pass(monkeypatch):
    rng = np.random.default_rng(0)
    n = 2003
    model = build_model(Subject("male", 25, 1.8, 75.0))
    q = rng.normal(size=(n, 20)) * 0.5
    wrenches = [ExternalWrench("foot_r", rng.normal(size=(n, 3)) * 300, rng.normal(size=(n, 3)) * 50),
                ExternalWrench("foot_l", rng.normal(size=(n, 3)) * 300, rng.normal(size=(n, 3)) * 50),
                ExternalWrench("pelvis", rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))]
    monkeypatch.setattr(inverse, "EXTERNAL_CHUNK_FRAMES", n)
    whole = external_generalized_forces(model, q, wrenches)
    monkeypatch.setattr(inverse, "EXTERNAL_CHUNK_FRAMES", 333)
    np.testing.assert_array_equal(external_generalized_forces(model, q, wrenches), whole)
    # and the loads do act: the right foot's force moves the right knee, not the left one's
    assert np.abs(whole[:, model.q_index["knee_angle_r"]]).max() > 1.0
