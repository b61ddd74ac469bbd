"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/optimisation/test_dynamic_so.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import REPO, shared_data
from scipy.integrate import solve_ivp

from lbmsk import Subject
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.muscle.activation import activation_rate
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import static_optimization

EXAMPLE = REPO / "data" / "examples"
T_ACT, T_DEACT = 0.04625, 0.185  # s, the 25-year-old's (t_deact = 4 t_act)


@pytest.fixture(scope="module")
def gait():
    import lbmsk

    folder = shared_data("opensim_gait2392_so")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.80, 72.6)
        model = lbmsk.build_model(subject)
        motion = read_motion(folder / "subject01_walk1_Kinematics.sto", model, profile="opensim",
                             source_model=folder / "subject01_simbody_adjusted_StaticOp.osim")
        result = lbmsk.inverse_dynamics(model, motion, read_external_loads(folder / "foot_floor_loads.xml"))
    params = mtg_parameters(subject)
    args = (params, result.time, result.q, result.qd, result.generalized_forces)
    return params, static_optimization(*args), static_optimization(*args, solver="dynamic")


def test_gait_excitations_within_0_1(gait):
    _, exact, dynamic = gait
    assert dynamic.n_frames == 1500
    assert exact.excitations.min() < -1.0  # frame by frame, Eq. 9 cannot follow
    assert -1e-6 <= dynamic.excitations.min() and dynamic.excitations.max() <= 1.0 + 1e-6
    print(f"\nexcitations: exact [{exact.excitations.min():.3f}, {exact.excitations.max():.3f}], "
          f"dynamic [{dynamic.excitations.min():.2e}, {dynamic.excitations.max():.9f}]")


def test_gait_eq9_reintegration(gait):
    """LSODA (max_step 0.25 ms, tolerances 1e-8 / 1e-10) on Eq. 9 with each frame's excitation u_k held
    over (t_{k-1}, t_k], from the first frame's activation, reproduces every activation to 1e-3."""
    params, _, dynamic = gait
    time, a, u = dynamic.time, dynamic.activations, dynamic.excitations
    held = u.reshape(2, time.size, -1)

    def rate(t, y):
        k = min(max(int(np.searchsorted(time, t, side="left")), 1), time.size - 1)
        return activation_rate(held[:, k].ravel(), y, params.t_act, params.t_deact)

    result = solve_ivp(rate, (time[0], time[-1]), a[:, 0].ravel(), method="LSODA", t_eval=time, max_step=2.5e-4,
                       rtol=1e-8, atol=1e-10)
    assert result.success
    error = np.abs(result.y.T.reshape(time.size, 2, -1).transpose(1, 0, 2) - a)
    print(f"\nEq. 9 reintegration: max |a_LSODA - a| = {error.max():.2e}")
    assert error.max() < 1e-3


def test_gait_reserves(gait):
    """No solution can do with less than the torque beyond capacity; report both per DoF."""
    _, exact, dynamic = gait
    assert np.all(np.abs(dynamic.reserves) >= np.abs(exact.reserves) - 1e-6)
    assert dynamic.solution.equality_error < 1e-8
    lines = [f"{name:20s} {np.abs(exact.reserves[:, j]).max():8.2f} {np.abs(dynamic.reserves[:, j]).max():8.2f}"
             for j, name in enumerate(JOINT_NAMES)]
    print("\nmax |reserve| N*m      exact  dynamic\n" + "\n".join(lines))
