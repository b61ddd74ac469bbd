"""Computations take objects and return results: given a file path they refuse it with an lbmsk
ArgumentError naming the argument and the lbmsk.io function that reads the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lbmsk.errors import ArgumentError
from lbmsk.examples import EXAMPLE_SUBJECT
from lbmsk.model.motion import Motion
from lbmsk.model.multibody import build_model

REPO = Path(__file__).resolve().parents[2]
SQUAT = REPO / "data" / "examples" / "squat.mot"
LOADS = REPO / "data" / "examples" / "squat_loads.xml"


@pytest.fixture(scope="module")
def model():
    return build_model(EXAMPLE_SUBJECT)


@pytest.fixture(scope="module")
def motion(model) -> Motion:
    time = np.arange(20) / 100.0
    return Motion(time, np.zeros((time.size, model.nq)))


@pytest.mark.parametrize("path", [SQUAT, str(SQUAT)])
def test_inverse_dynamics_refuses_a_motion_path(model, path):
    import lbmsk

    with pytest.raises(ArgumentError, match=r"^motion: inverse_dynamics\(\) takes objects, not a path .*"
                                            r"lbmsk\.io\.motion\.read_motion") as caught:
        lbmsk.inverse_dynamics(model, path, lowpass=0)
    assert caught.value.argument == "motion"


@pytest.mark.parametrize("path", [LOADS, str(LOADS)])
def test_inverse_dynamics_refuses_a_loads_path(model, motion, path):
    from lbmsk.dynamics.inverse import inverse_dynamics

    with pytest.raises(ArgumentError, match=r"^external_loads: inverse_dynamics\(\) takes objects, not a path .*"
                                            r"lbmsk\.io\.external_loads\.read_external_loads") as caught:
        inverse_dynamics(model, motion, path, lowpass=0)
    assert caught.value.argument == "external_loads"


def test_inverse_dynamics_refuses_a_storage(model):
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.storage_reader import read_storage

    with pytest.raises(ArgumentError, match=r"^motion: must be a Motion .*got Storage"):
        inverse_dynamics(model, read_storage(SQUAT), lowpass=0)


def test_inverse_dynamics_takes_what_io_reads(model):
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion

    result = inverse_dynamics(model, read_motion(SQUAT, model), read_external_loads(LOADS), lowpass=6.0)
    assert result.generalized_forces.shape == (result.time.size, model.nq)


def test_stored_torques_refuse_a_path(motion):
    from lbmsk.optimisation.static import inputs_from_stored_torques

    with pytest.raises(ArgumentError, match=r"^torques: inputs_from_stored_torques\(\) takes objects.*read_storage"):
        inputs_from_stored_torques(motion, SQUAT, None)
    with pytest.raises(ArgumentError, match=r"^motion: inputs_from_stored_torques\(\) takes objects.*read_motion"):
        inputs_from_stored_torques(SQUAT, SQUAT, None)


def test_simulation_inputs_refuse_a_path(model):
    from lbmsk.dynamics.simulation_inputs import initial_state_from_storage, inputs_from_storage

    with pytest.raises(ArgumentError, match=r"^storage: inputs_from_storage\(\) takes objects.*read_storage"):
        inputs_from_storage(SQUAT, "torque")
    with pytest.raises(ArgumentError, match=r"^storage: initial_state_from_storage\(\) takes objects.*read_storage"):
        initial_state_from_storage(str(SQUAT), model)


def test_prescribed_loads_refuse_a_path():
    from lbmsk.dynamics.prescribed_loads import as_loads

    with pytest.raises(ArgumentError, match=r"^loads: simulate\(\) takes objects.*read_external_loads"):
        as_loads(LOADS)


def test_tracking_problem_refuses_paths(model, motion):
    from lbmsk.control.track import tracking_problem

    with pytest.raises(ArgumentError, match=r"^motion: tracking_problem\(\) takes objects.*read_motion"):
        tracking_problem(model, SQUAT, None)
    with pytest.raises(ArgumentError, match=r"^external_loads: tracking_problem\(\) takes objects.*read_external_loads"):
        tracking_problem(model, motion, str(LOADS))


def test_joint_powers_refuse_a_path():
    from lbmsk.report.trial_data import Series, joint_powers

    moments = Series(np.arange(3) / 100.0, np.zeros((3, 1)), ("knee_angle_r",), "N·m")
    with pytest.raises(ArgumentError, match=r"^motion: joint_powers\(\) takes objects.*read_joint_angles"):
        joint_powers(moments, SQUAT, None)
