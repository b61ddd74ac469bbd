"""The library's entry points validate what they are given: a result that is finite, or one of
lbmsk's own errors naming the argument -- never NaN out for NaN in, never a raw numpy error."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import lbmsk
from lbmsk.dynamics.inverse import ExternalWrench
from lbmsk.errors import ArgumentError, LbmskError, MotionFileError
from lbmsk.io.motion import read_motion
from lbmsk.model.motion import Motion
from lbmsk.muscle.parameters import mtg_parameters

N = 20


@pytest.fixture(scope="module")
def model():
    return lbmsk.build_model(lbmsk.Subject("male", 30, 1.78, 75.0))


@pytest.fixture(scope="module")
def params(model):
    return mtg_parameters(model.subject)


def _still(n=12):
    time = np.arange(n) / 100.0
    return time, np.zeros((n, N))


def test_build_model_rejects_a_non_subject():
    with pytest.raises(ArgumentError, match="^subject: must be an lbmsk Subject"):
        lbmsk.build_model(None)


@pytest.mark.parametrize("kwargs, match", [
    ({"lowpass": "6"}, "^lowpass: must be a cutoff in Hz"),
    ({"lowpass": -1.0}, "^lowpass: must be >= 0"),
    ({"external_loads": [1, 2]}, r"^external_loads\[0\]: must be an ExternalForce"),
    ({"external_loads": 3}, "^external_loads: must be None"),
])
def test_inverse_dynamics_argument_errors(model, kwargs, match):
    time, q = _still()
    with pytest.raises(ArgumentError, match=match):
        lbmsk.inverse_dynamics(model, Motion(time, q), **kwargs)


def test_inverse_dynamics_rejects_nan_wrench(model):
    time, q = _still()
    force = np.zeros((time.size, 3))
    force[4, 1] = np.nan
    with pytest.raises(ArgumentError, match=r"external wrench 'foot_r': force: nan at frame 4, column 1"):
        lbmsk.inverse_dynamics(model, Motion(time, q), [ExternalWrench("foot_r", force, np.zeros((time.size, 3)))], lowpass=0)


@pytest.mark.parametrize("time, q, match", [
    (np.array([0.0, 0.01, np.nan]), np.zeros((3, N)), "^motion time: nan at frame 2"),
    (np.array([0.0, 0.02, 0.01]), np.zeros((3, N)), "^motion time: 0.01 s at frame 2 is not after"),
    (np.zeros((3, 1)), np.zeros((3, N)), "^motion time: must be a non-empty 1-D array"),
    (np.arange(3.0), np.zeros((3, 19)), r"^motion q: has shape \(3, 19\)"),
    (np.arange(3.0), np.where(np.eye(3, N, 9) > 0, np.inf, 0.0), "^motion q: inf for knee_angle_r at frame 0"),
    (np.arange(3.0), "abc", "^motion q: must be an array of numbers"),
])
def test_motion_validates(time, q, match):
    with pytest.raises(ArgumentError, match=match):
        Motion(time, q)


def test_static_optimization_rejects_nan_and_constant_time(model, params):
    time, q = _still()
    tau = np.zeros_like(q)
    with pytest.raises(ArgumentError, match="^time: 0.0 s at frame 1 is not after"):
        lbmsk.static_optimization(params, np.zeros(time.size), q, q, tau)
    bad = tau.copy()
    bad[3, 10] = np.nan
    with pytest.raises(ArgumentError, match="^generalized_forces: nan for ankle_angle_r at frame 3"):
        lbmsk.static_optimization(params, time, q, q, bad)
    with pytest.raises(ArgumentError, match=r"^q: must have shape \(12, 20\)"):
        lbmsk.static_optimization(params, time, q[:, :14], q, tau)
    with pytest.raises(ArgumentError, match="^params: must be MTGParameters"):
        lbmsk.static_optimization(None, time, q, q, tau)


def test_absurd_weight_is_an_argument_error(params):
    time, q = _still()
    with pytest.raises(ArgumentError, match=r"^weights: 1e\+300 for hip_flexion_r:\+"):
        lbmsk.static_optimization(params, time, q, q, q, solver="qp", weights={"hip_flexion_r:+": 1e300})


def test_angles_beyond_any_reach_are_an_error(model, tmp_path):
    from lbmsk.io.storage_writer import write_storage

    time = np.arange(10) / 100.0
    q = np.zeros((10, N))
    q[5, model.q_index["knee_angle_r"]] = 1e6  # one frame at 1e6 deg
    path = tmp_path / "wild.mot"
    write_storage(path, time, model.coordinate_names, q, name="wild", in_degrees=True)
    with pytest.raises(MotionFileError, match=r"wild.mot, column 'knee_angle_r': knee_angle_r = 1e\+06 deg at frame 5"):
        lbmsk.inverse_dynamics(model, read_motion(path, model), lowpass=0)
    # degrees labelled as radians: a 60 deg knee flexion read as 60 rad
    q[5, model.q_index["knee_angle_r"]] = -60.0
    write_storage(path, time, model.coordinate_names, q, name="wild", in_degrees=False)
    with pytest.raises(MotionFileError, match="degrees labelled as radians"):
        lbmsk.inverse_dynamics(model, read_motion(path, model), lowpass=0)


def test_angles_outside_the_range_of_motion_warn(model, tmp_path):
    from lbmsk.errors import PlausibilityWarning
    from lbmsk.io.storage_writer import write_storage

    time = np.arange(10) / 100.0
    q = np.zeros((10, N))
    q[3:5, model.q_index["knee_angle_l"]] = 60.0  # hyperextension by 60 deg: the ROM ends at 0
    path = tmp_path / "hyper.mot"
    write_storage(path, time, model.coordinate_names, q, name="hyper", in_degrees=True)
    with pytest.warns(PlausibilityWarning, match=r"knee_angle_l = 60.0 deg at frame 3 .*\(2 frames in all\)"):
        lbmsk.inverse_dynamics(model, read_motion(path, model), lowpass=0)
    q[3:5, model.q_index["knee_angle_l"]] = 20.0  # within the 30 deg margin: no word
    write_storage(path, time, model.coordinate_names, q, name="hyper", in_degrees=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlausibilityWarning)
        lbmsk.inverse_dynamics(model, read_motion(path, model), lowpass=0)


_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(n=st.integers(1, 8), data=st.data())
def test_random_arrays_give_finite_results_or_lbmsk_errors(model, params, n, data):
    """Random valid and invalid arrays at the library's entry points: a finite result or an lbmsk error."""
    elements = st.one_of(st.floats(-3.0, 3.0), _floats)
    time = data.draw(hnp.arrays(float, st.sampled_from([(n,), (n, 1), (n + 1,)]), elements=st.one_of(st.floats(0, 10), _floats)))
    q = data.draw(hnp.arrays(float, st.sampled_from([(n, N), (n, 14), (n + 1, N)]), elements=elements))
    tau = data.draw(hnp.arrays(float, (n, N), elements=st.one_of(st.floats(-500, 500), _floats)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # plausibility warnings are allowed; errors are what is checked
        try:
            result = lbmsk.inverse_dynamics(model, Motion(time, q), lowpass=0)
        except LbmskError:
            pass
        else:
            assert np.all(np.isfinite(result.generalized_forces))
        try:
            so = lbmsk.static_optimization(params, time, q, q, tau)
        except LbmskError:
            pass
        else:
            assert np.all(np.isfinite(so.activations)) and np.all(np.isfinite(so.excitations))
