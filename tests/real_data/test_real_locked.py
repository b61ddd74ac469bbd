"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/dynamics/test_locked.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import numpy as np
from _real_trials import gait2392_inverse_dynamics
from conftest import REPO

from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import static_optimization

EXAMPLE = REPO / "data" / "examples"
AAA = ("ankle_adduction_r", "ankle_adduction_l")


def _rebuilt(result) -> np.ndarray:
    return result.mtg_torques.sum(axis=0) + result.passive_torques + result.reserves + result.constraint_torques


def test_real_gait2392_locked_ankle_adduction():
    subject, model, identified = gait2392_inverse_dynamics()
    assert identified.unmeasured == AAA
    result = static_optimization(mtg_parameters(subject), identified.time, identified.q, identified.qd,
                                 identified.generalized_forces, locked=identified.unmeasured)
    np.testing.assert_allclose(_rebuilt(result), identified.generalized_forces[:, 6:], atol=1e-6)
    for name in AAA:
        j = JOINT_NAMES.index(name)
        assert np.all(result.activations[:, :, j] == 0.0) and np.all(result.reserves[:, j] == 0.0)
        assert np.abs(result.constraint_torques[:, j]).max() > 1.0  # walking loads the unmeasured axis
