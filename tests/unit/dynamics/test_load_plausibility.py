"""lbmsk.dynamics.load_plausibility without the shared data: the foot's heel and toe placed by its
Pinocchio forward kinematics equal lbmsk's vectorised tree walk (inverse.joint_placements), and a
synthetic standing trial's figures are the closed-form ones (COP under the foot: distance 0; mean
vertical force = the weight the loads were made for). The real-data cases are in
tests/real_data/test_real_load_plausibility.py."""

from __future__ import annotations

import numpy as np
import pytest

from lbmsk.dynamics.inverse import joint_placements
from lbmsk.dynamics.load_plausibility import check_load_plausibility, foot_segments
from lbmsk.errors import ArgumentError, ImplausibleLoadsError
from lbmsk.model.loads import ExternalForce
from lbmsk.model.multibody import build_model


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


def test_foot_landmarks_match_the_tree_walk(model):
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.6, 0.6, (7, model.nq))
    t = np.arange(7) * 0.01
    ends = foot_segments(model, t, q, ["foot_r", "foot_l"], t)
    joint = {j.child: j.coordinate.name for j in model.skeleton.joints}
    for body in ("foot_r", "foot_l"):
        rotation, origin = joint_placements(model, q, [joint[body]])[joint[body]]
        for k, name in enumerate(("CAL", "TTII")):
            expected = origin + rotation @ model.anthropometry.segments[body].landmarks[name]
            np.testing.assert_allclose(ends[body][k], expected, atol=1e-12)


def _standing(model, mass_share=1.0):
    """A neutral pose 1 s long; each foot carries half the body's weight at its heel-toe midpoint."""
    t = np.linspace(0.0, 1.0, 51)
    q = np.zeros((t.size, model.nq))
    q[:, model.q_index["pelvis_ty"]] = 0.95
    ends = foot_segments(model, t, q, ["foot_r", "foot_l"], t)
    weight = model.subject.mass * 9.80665 * mass_share
    loads = []
    for body, (heel, toe) in ends.items():
        point = 0.5 * (heel + toe)
        point[:, 1] = 0.0
        force = np.tile([0.0, weight / 2, 0.0], (t.size, 1))
        loads.append(ExternalForce(body, body, t, force, point, None, "f", "p", None))
    return t, q, loads


def test_closed_form_figures_and_refusals(model):
    t, q, loads = _standing(model)
    figures = check_load_plausibility(model, t, q, loads)
    assert figures.max_cop_foot_distance_m == pytest.approx(0.0, abs=1e-12)
    assert figures.mean_vertical_over_weight == pytest.approx(1.0, rel=1e-12)
    moved = [ExternalForce(**{**vars(loads[0]), "point": loads[0].point + [0.0, 0.0, 0.31]}), loads[1]]
    with pytest.raises(ImplausibleLoadsError, match=r"foot_r.*0\.31 m.*--allow-cop-off-foot"):
        check_load_plausibility(model, t, q, moved)
    assert check_load_plausibility(model, t, q, moved, accept=["cop_off_foot"]).overruled == ("cop_off_foot",)
    with pytest.raises(ArgumentError, match="unknown check"):
        check_load_plausibility(model, t, q, loads, accept=["everything"])


def test_single_plate_trial_not_judged_by_its_mean(model):
    t, q, loads = _standing(model)
    one = [loads[0]]  # half the weight on one foot, nothing on the other: not both feet on plates
    assert check_load_plausibility(model, t, q, one).mean_vertical_over_weight is None


def test_loads_for_the_lower_body_model_alone_are_refused(model):
    # a mass in lb instead of kg (x2.2) makes real loads look like the lower-body model's 50.8 % share
    share = model.total_mass / model.subject.mass
    t, q, loads = _standing(model, share)
    with pytest.raises(ImplausibleLoadsError, match="times the body weight"):
        check_load_plausibility(model, t, q, loads)
    assert check_load_plausibility(model, t, q, loads, accept=["grf_vs_weight"]).overruled == ("grf_vs_weight",)
