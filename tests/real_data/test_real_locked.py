"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/dynamics/test_locked.py that need it.

Locked coordinates (static_optimization(locked=...), ``lbmsk so --lock``): a coordinate the motion
does not determine gets no MTG target; its inverse-dynamics torque minus its passive torque is a
constraint torque, so that MTG + passive + reserve + constraint torques rebuild the ID torques."""

from __future__ import annotations

import warnings

import numpy as np
from conftest import REPO, shared_data

from lbmsk import Subject
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import static_optimization

EXAMPLE = REPO / "data" / "examples"
AAA = ("ankle_adduction_r", "ankle_adduction_l")


def _rebuilt(result) -> np.ndarray:
    return result.mtg_torques.sum(axis=0) + result.passive_torques + result.reserves + result.constraint_torques


def test_real_gait2392_locked_ankle_adduction():
    folder = shared_data("opensim_gait2392_so")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.75, 72.6)
    model = build_model(subject)
    motion = read_motion(folder / "subject01_walk1_Kinematics.sto", model, profile="opensim",
                         source_model=folder / "subject01_simbody_adjusted_StaticOp.osim")
    identified = inverse_dynamics(model, motion, read_external_loads(folder / "foot_floor_loads.xml"), lowpass=6.0)
    assert identified.unmeasured == AAA
    result = static_optimization(mtg_parameters(subject), identified.time, identified.q, identified.qd,
                                 identified.generalized_forces, locked=identified.unmeasured)
    np.testing.assert_allclose(_rebuilt(result), identified.generalized_forces[:, 6:], atol=1e-6)
    for name in AAA:
        j = JOINT_NAMES.index(name)
        assert np.all(result.activations[:, :, j] == 0.0) and np.all(result.reserves[:, j] == 0.0)
        assert np.abs(result.constraint_torques[:, j]).max() > 1.0  # walking loads the unmeasured axis
