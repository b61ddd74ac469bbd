"""The numeric arguments of the public library functions (each package's ``__all__``) are checked
as the command line checks its options (issue 24): a bad value raises an lbmsk ArgumentError (or
the precise InputError subclass) whose one-line message names the argument and the value, never a
plain ValueError, a LinAlgError, a numpy warning or a silently wrong result; the good value still
works. Each case below was accepted, or failed with something other than an lbmsk error, before
:mod:`lbmsk._validate`."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lbmsk import _validate
from lbmsk.control import NMPCProblem, Reference, TrackingWeights, tracking_problem
from lbmsk.control.plant import Push
from lbmsk.dynamics import PrescribedLoads, inverse_dynamics
from lbmsk.errors import ArgumentError, FilterError, InputError, LbmskError
from lbmsk.experiments import run_dynamometer, strength_curves
from lbmsk.experiments.dynamometer import Protocol, Servo
from lbmsk.model import Motion, build_model
from lbmsk.muscle import activation_rate, excitation_from_activation, mtg_parameters
from lbmsk.optimisation import Problem, RateLimits, solve
from lbmsk.report import average_cycles
from lbmsk.signal import butter_lowpass_sos, is_uniform, lowpass, resample, sample_rate, spline_derivatives, uniform_time_base


@pytest.fixture(scope="module")
def setup(male):
    model = build_model(male)
    params = mtg_parameters(male)
    time = np.linspace(0.0, 1.0, 101)
    q = np.zeros((101, 20))
    q[:, 9] = -0.5 + 0.5 * np.sin(2 * np.pi * time)  # knee_angle_r, rad
    return model, params, time, q


def _capacity(n: int = 10) -> np.ndarray:
    capacity = np.ones((2, n, 14))
    capacity[1] *= -1.0
    return capacity


def test_inverse_dynamics_filter_order_400_is_refused_not_5748_rad_off(setup):
    model, _, time, q = setup
    motion = Motion(time, q)
    with pytest.raises(ArgumentError, match=r"filter_order: must be an integer from 1 to 8, got 400"):
        inverse_dynamics(model, motion, filter_order=400)
    for bad in (0, 2.5, -1, True):
        with pytest.raises(ArgumentError, match="filter_order"):
            inverse_dynamics(model, motion, filter_order=bad)
    good = inverse_dynamics(model, motion, filter_order=4)
    # a 1 Hz knee swing through a 6 Hz low-pass comes back within a few 1e-4 rad
    assert np.abs(good.q - q).max() < 1e-3
    assert np.abs(inverse_dynamics(model, motion, filter_order=_validate.MAX_FILTER_ORDER).q - q).max() < 1e-3


CASES = [
    # (label, call, the words the message must hold)
    ("lowpass order 400", lambda s: lowpass(s[3], 100.0, 6.0, 400), ["order", "400"]),
    ("lowpass order 0", lambda s: lowpass(s[3], 100.0, 6.0, 0), ["order", "got 0"]),
    ("lowpass rate inf", lambda s: lowpass(s[3], np.inf, 6.0), ["rate_hz", "inf"]),
    ("butter order 400", lambda s: butter_lowpass_sos(400, 0.1), ["order", "400"]),
    ("butter wn 1", lambda s: butter_lowpass_sos(4, 1.0), ["wn", "got 1"]),
    ("spline degree 50", lambda s: spline_derivatives(s[2], s[3], 50), ["degree", "50"]),
    ("resample nan time", lambda s: resample(s[2], s[3], np.array([np.nan])), ["new_time", "nan"]),
    ("sample_rate flat", lambda s: sample_rate(np.zeros(5)), ["time runs from 0 to 0 s"]),
    ("is_uniform empty", lambda s: is_uniform(np.zeros(0)), ["time", "at least 2"]),
    ("uniform_time_base nan", lambda s: uniform_time_base(np.array([0.0, np.nan, 2.0, 3.0])), ["time", "nan at row 1"]),
    ("id time_range reversed", lambda s: inverse_dynamics(s[0], Motion(s[2], s[3]), time_range=(0.8, 0.2)),
     ["time_range", "ends at 0.2 s, before its start 0.8 s"]),
    ("id time_range nan", lambda s: inverse_dynamics(s[0], Motion(s[2], s[3]), time_range=(np.nan, 1.0)),
     ["time_range t0", "nan"]),
    ("id time_range scalar", lambda s: inverse_dynamics(s[0], Motion(s[2], s[3]), time_range=3), ["time_range", "(t0, t1)"]),
    ("Problem weights 1e300", lambda s: Problem(_capacity(), np.zeros((10, 14)), weights=1e300), ["weights", "1e+300"]),
    ("Problem weights 0", lambda s: Problem(_capacity(), np.zeros((10, 14)), weights=0.0), ["weights", "got 0"]),
    ("Problem reserve 1e300", lambda s: Problem(_capacity(), np.zeros((10, 14)), reserve_weight=1e300),
     ["reserve_weight", "1e+300"]),
    ("Problem cocontraction nan", lambda s: Problem(_capacity(), np.zeros((10, 14)), cocontraction=np.nan),
     ["cocontraction", "nan"]),
    ("RateLimits t_act 0", lambda s: RateLimits(np.full(9, 0.01), 0.0, 0.04), ["rate_limits.t_act", "got 0"]),
    ("RateLimits dt -0.01", lambda s: RateLimits(np.full(9, -0.01), 0.01, 0.04), ["rate_limits.dt", "-0.01"]),
    ("TrackingWeights 1e300", lambda s: TrackingWeights(tracking=1e300), ["weights.tracking", "1e+300", "pelvis_tx"]),
    ("TrackingWeights residual 1e7", lambda s: TrackingWeights(residual=1e7), ["weights.residual", "1e+07"]),
    ("tracking tolerance -1", lambda s: tracking_problem(s[0], Motion(s[2], s[3]), tolerance=-1.0), ["tolerance", "-1"]),
    ("tracking max_iter 0", lambda s: tracking_problem(s[0], Motion(s[2], s[3]), max_iter=0), ["max_iter", "got 0"]),
    ("NMPC plant_strength 0", lambda s: NMPCProblem(s[0], s[1], Reference(s[2], s[3]), plant_strength=0.0).check(),
     ["plant_strength", "got 0"]),
    ("NMPC plant_strength 1e300", lambda s: NMPCProblem(s[0], s[1], Reference(s[2], s[3]), plant_strength=1e300).check(),
     ["plant_strength", "1e+300"]),
    ("NMPC noise 1e300", lambda s: NMPCProblem(s[0], s[1], Reference(s[2], s[3]), noise_sd=(1e300, 0.0)).check(),
     ["noise_sd angle", "1e+300"]),
    ("NMPC noise -1", lambda s: NMPCProblem(s[0], s[1], Reference(s[2], s[3]), noise_sd=(0.0, -1.0)).check(),
     ["noise_sd velocity", "-1"]),
    ("strength n_points 1", lambda s: strength_curves(s[0].subject, 1), ["n_points", "got 1"]),
    ("dynamometer n_angles 0", lambda s: run_dynamometer(s[0], s[1], ["knee_angle_r"], n_angles=0), ["n_angles", "got 0"]),
    ("Servo stiffness 1e300", lambda s: Servo(min_stiffness=1e300), ["servo.min_stiffness", "1e+300"]),
    ("Protocol hold 0", lambda s: Protocol(hold_s=0.0), ["protocol.hold_s", "got 0"]),
    ("average_cycles n_points 0", lambda s: average_cycles(s[2], s[3], [(0.1, 0.9)], 0), ["n_points", "got 0"]),
    ("activation_rate t_act 0", lambda s: activation_rate(np.ones(3), np.zeros(3), 0.0, 0.04), ["t_act", "0.0"]),
    ("excitation t_deact nan", lambda s: excitation_from_activation(np.ones(3), -np.ones(3), 0.01, np.nan), ["t_deact", "nan"]),
    ("PrescribedLoads nan time", lambda s: PrescribedLoads(np.array([0.0, np.nan]), []), ["time", "nan at row 1"]),
]


@pytest.mark.parametrize("label, call, words", CASES, ids=[c[0] for c in CASES])
def test_bad_argument_is_refused_naming_it(setup, label, call, words):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a numpy warning is not a refusal
        with pytest.raises(LbmskError) as info:
            call(setup)
    assert isinstance(info.value, InputError)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message


GOOD = [
    ("lowpass order 8", lambda s: lowpass(s[3], 100.0, 6.0, 8)),
    ("butter order 8", lambda s: butter_lowpass_sos(8, 0.1)),
    ("spline degree 3", lambda s: spline_derivatives(s[2], s[3], 3)),
    ("Problem weights at the limit", lambda s: solve(Problem(_capacity(), np.zeros((10, 14)), weights=_validate.MAX_WEIGHT,
                                                             reserve_weight=_validate.MAX_WEIGHT))),
    ("RateLimits", lambda s: RateLimits(np.full(9, 0.01), 0.01, 0.04)),
    ("TrackingWeights at the limit", lambda s: TrackingWeights(tracking=_validate.MAX_WEIGHT, residual=0.0)),
    ("NMPC strength and noise", lambda s: NMPCProblem(s[0], s[1], Reference(s[2], s[3]), plant_strength=0.8,
                                                      noise_sd=(0.01, 0.1)).check()),
    ("Servo", lambda s: Servo(min_stiffness=1e9)),
    ("activation_rate", lambda s: activation_rate(np.ones(3), np.zeros(3), 0.01, 0.04)),
]


@pytest.mark.parametrize("label, call", GOOD, ids=[c[0] for c in GOOD])
def test_good_argument_still_works(setup, label, call):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        call(setup)


def test_a_cutoff_too_low_to_design_is_refused_not_a_linalg_error(setup):
    _, _, time, q = setup
    with pytest.raises(FilterError, match=r"cutoff 1e-300 Hz is below 1e-05 of the Nyquist frequency 50 Hz"):
        lowpass(q, 100.0, 1e-300)
    lowpass(q, 100.0, 1e-3)  # 2e-5 of Nyquist: designed


def test_the_validators_name_argument_and_value():
    with pytest.raises(ArgumentError, match=r"^x: must be a finite number > 0 s, got -1 s$"):
        _validate.positive(-1.0, "x", "s")
    with pytest.raises(ArgumentError, match=r"^w: must be a weight, finite, >= 0 and at most 1e\+06, got 1e\+300$"):
        _validate.weights(1e300, "w")  # a 0-d array, which argwhere would pass over
    with pytest.raises(ArgumentError, match=r"^v: nan at row 1, column 2 \(values must be finite\)$"):
        _validate.finite_array(np.array([[0.0, 0, 0], [0, 0, np.nan]]), "v")
    with pytest.raises(ArgumentError, match=r"^n: must be an integer, got 2.5$"):
        _validate.integer(2.5, "n")
    assert _validate.time_range((None, 2)) == (None, 2.0)
    assert _validate.filter_order(np.int64(4)) == 4


def test_push_outside_the_run_or_on_held_joints_only_is_refused(setup):
    model, params, time, q = setup
    reference = Reference(time, q)

    def check(push: Push) -> None:
        NMPCProblem(model, params, reference, duration=0.5, push=push).check()

    with pytest.raises(ArgumentError, match=r"push: acts from 2 to 2.1 s, outside the run \(0 to 0.5 s\)"):
        check(Push("leg_r", (40.0, 0.0, 0.0), 2.0, 2.1))
    with pytest.raises(ArgumentError, match=r"push: .* on leg_r does no work on the tracked coordinates"):
        check(Push("leg_r", (0.0, 0.0, 40.0), 0.2, 0.3))  # along the sagittal joints' axes: the held joints take it
    check(Push("leg_r", (40.0, 0.0, 0.0), 0.2, 0.3))  # forward: felt by the hip and the knee
    check(Push("leg_r", (40.0, 0.0, 0.0), 0.45, 3.0))  # starts inside the run
