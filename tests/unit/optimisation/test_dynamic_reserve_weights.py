"""The dynamic solver over the reserve weights a user may give (``--reserve-weight`` 1 to 1e6) on
real motions: it converges for every weight (before: "the convexified Newton matrix is not
positive definite" from 1e4 on the Gait2354 walk, 1e5 on the bundled squat), its activations and
excitations lie in [0, 1], it meets Eq. 9's rate bounds, and its reserves behave physically: never
below the torque beyond the MTGs' capacity (|a C| <= |C|), and shrinking as the weight grows."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import REPO, shared_data

from lbmsk import Subject
from lbmsk.cli.main import main
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.errors import SolverError
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.multibody import build_model
from lbmsk.muscle import equations as E
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.dynamic import THETA
from lbmsk.optimisation.static import static_optimization

EXAMPLE = REPO / "data" / "examples"
WEIGHTS = (1.0, 10.0, 1e2, 1e3, 1e4, 1e5, 1e6)


def _squat():
    subject = Subject.from_toml(EXAMPLE / "subject.toml")
    model = build_model(subject)
    identified = inverse_dynamics(model, read_motion(EXAMPLE / "squat.mot", model),
                                  read_external_loads(EXAMPLE / "squat_loads.xml"), lowpass=6.0)
    return subject, identified


def _walk():
    folder = shared_data("opensim_gait2354_walk1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.75, 72.6)
    model = build_model(subject)
    motion = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim", source_model=folder / "subject01_simbody.osim")
    return subject, inverse_dynamics(model, motion, read_external_loads(folder / "subject01_walk1_grf.xml"), lowpass=6.0)


TRIALS = {"squat": _squat, "gait2354_walk": _walk}


@pytest.fixture(scope="module", params=list(TRIALS))
def sweep(request):
    pytest.importorskip("casadi")  # the DoFs the banded Newton matrix cannot take go to IPOPT
    subject, identified = TRIALS[request.param]()
    params = mtg_parameters(subject)
    results: dict[float, object] = {}

    def result(weight):  # each weight solved once, when a test first asks for it
        if weight not in results:
            results[weight] = static_optimization(params, identified.time, identified.q, identified.qd, identified.generalized_forces,
                                                  solver="dynamic", reserve_weight=weight, locked=list(identified.unmeasured))
        return results[weight]

    return params, identified, result


@pytest.mark.parametrize("weight", WEIGHTS)
def test_every_reserve_weight_converges_in_bounds(sweep, weight):
    params, identified, solved = sweep
    result = solved(weight)
    assert result.solution.status == "solved"
    a, u = result.activations, result.excitations
    assert a.min() >= 0.0 and a.max() <= 1.0
    assert u.min() >= -1e-6 and u.max() <= 1.0 + 1e-6
    # Eq. 9's rate bounds between frames, as transcribed (implicit midpoint)
    h = np.diff(identified.time)[None, :, None]
    fall, rise = E.activation_rate_limits(THETA * a[:, 1:] + (1.0 - THETA) * a[:, :-1], params.t_act, params.t_deact)
    delta = np.diff(a, axis=1)
    assert (delta - h * fall).min() >= -1e-8 and (h * rise - delta).min() >= -1e-8
    # no reserve below the torque beyond capacity (the MTGs give at most C+ and C-)
    problem = result.solution.problem
    cap, target = problem.capacity, problem.target
    beyond = np.abs(target - np.clip(target, cap[1], cap[0]))
    assert (np.abs(result.reserves) - beyond).min() >= -1e-6


def test_reserves_shrink_as_the_weight_grows(sweep):
    _, _, solved = sweep
    totals = [float(np.abs(solved(w).reserves).sum()) for w in WEIGHTS]  # N*m over frames and DoFs
    for low, high in zip(totals, totals[1:]):
        assert high <= low * (1.0 + 1e-3) + 1e-6, totals  # local minima differ by < 0.1 %
    assert totals[-1] < 0.5 * totals[0], totals  # and a weight of 1 leaves far more to the reserves


def test_without_ipopt_a_breakdown_is_a_solver_failure(monkeypatch, tmp_path, capsys):
    """Without CasADi the DoFs the banded method cannot take are named, with the remedy (exit 3)."""
    import importlib

    monkeypatch.setattr(importlib.import_module("lbmsk.optimisation.dynamic"), "_ipopt_available", lambda: False)
    subject, identified = _squat()
    with pytest.raises(SolverError, match=r"reserve weight 1e\+06 for hip_adduction_r, .*pip install 'lbmsk\[symbolic\]'"):
        static_optimization(mtg_parameters(subject), identified.time, identified.q, identified.qd, identified.generalized_forces,
                            solver="dynamic", reserve_weight=1e6)
    code = main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"), "--subject", str(EXAMPLE / "subject.toml"),
                 "--solver", "dynamic", "--reserve-weight", "1e6", "-o", str(tmp_path / "so")])
    assert code == 3
    assert "lower the reserve weight" in capsys.readouterr().err
