"""The virtual dynamometer (lbmsk.experiments.dynamometer): forward-simulated isometric and isokinetic tests
against the direct MTG evaluation."""

from __future__ import annotations

import json

import _paper_reference as paper
import numpy as np
import pytest

from lbmsk.cli.main import main
from lbmsk.errors import LbmskError
from lbmsk.experiments import dynamometer as D
from lbmsk.io.output_paths import OUTPUTS_RECORD
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import capacities, optimum_angle, passive_torque


@pytest.fixture(scope="module")
def model(male):
    return build_model(male)


@pytest.fixture(scope="module")
def params(male):
    return mtg_parameters(male)


@pytest.fixture(scope="module")
def report(model, params):
    """Both tests of all 14 right-limb MTGs, 7 angles and 7 velocities each."""
    return D.run_dynamometer(model, params, D.resolve_coordinates(None), n_angles=7, n_velocities=7)


def test_every_sweep_matches_the_direct_mtg_evaluation_within_1_percent(report):
    assert len(report.sweeps) == 2 * 7 * 2
    worst = {f"{s.test}:{s.coordinate}:{s.direction}": s.max_error_pct for s in report.sweeps}
    assert max(worst.values()) < 1.0, worst
    assert report.summary()["worst_error_pct"] == max(worst.values())


def test_every_sweep_matches_the_papers_equations_within_1_percent(report):
    """The dynamometer's measured torque against an independent reference: Eq. 12 at full
    activation of the tested MTG, C + τp, at the measured (θ, ω), from the paper's equations and
    tables (tests/_paper_reference.py; the male fixture, 25 y, 1.80 m, 80 kg, right-dominant).
    The isokinetic sweeps cross both branches of Eq. 8 and the damping term of Eq. 5."""
    reference = paper.SubjectReference(True, 25, 1.80, 80.0, "right")
    worst = {}
    for s in report.sweeps:
        k, d = paper.JOINTS.index(s.coordinate), "+-".index(s.direction)
        dof = paper.DOFS[k % 7]
        expected = np.array([paper.capacity(dof, s.direction, reference.tau0[d, k], th, om) + paper.passive(dof, True, th, om)
                             for th, om in zip(s.angle, s.velocity)])
        worst[f"{s.test}:{s.coordinate}:{s.direction}"] = 100.0 * np.abs(s.measured - expected).max() / np.abs(expected).max()
    assert max(worst.values()) < 1.0, worst


def test_isometric_sweeps_follow_the_strength_curves(report, params):
    for s in (x for x in report.sweeps if x.test == "isometric"):
        k = JOINT_NAMES.index(s.coordinate)
        np.testing.assert_allclose(s.angle_ref, np.linspace(params.theta_min[k], params.theta_max[k], 7))
        np.testing.assert_allclose(s.angle, s.angle_ref, atol=1e-2)  # the stiff arm holds the angle
        np.testing.assert_allclose(s.velocity, 0.0, atol=1e-6)
        # The direct evaluation at the reference angles (lbmsk strength's total_Nm) agrees too.
        theta = np.zeros((7, 14))
        theta[:, k] = s.angle_ref
        d = 0 if s.direction == "+" else 1
        direct = capacities(params, theta, np.zeros_like(theta))[d, :, k] + passive_torque(params, theta, np.zeros_like(theta))[:, k]
        assert np.abs(s.measured - direct).max() < 0.02 * np.abs(direct).max()
        sign = 1.0 if s.direction == "+" else -1.0
        assert (sign * s.direct_active).max() > 0.5 * abs(params.tau0[d, k])  # the MTG's own direction


def test_isokinetic_sweeps_run_at_the_optimum_angle(report, params):
    theta_opt = optimum_angle(params)
    for s in (x for x in report.sweeps if x.test == "isokinetic"):
        k = JOINT_NAMES.index(s.coordinate)
        d = 0 if s.direction == "+" else 1
        np.testing.assert_allclose(s.angle_ref, theta_opt[d, k])
        np.testing.assert_allclose(s.velocity_ref, np.linspace(-1, 1, 7) * params.omega_max[d, k])
        np.testing.assert_allclose(s.velocity, s.velocity_ref, rtol=1e-3, atol=1e-3)
        assert np.abs(s.angle - s.angle_ref).max() < 2e-2
        # Concentric (shortening in the MTG's direction) is weaker than isometric, eccentric stronger.
        sign = 1.0 if s.direction == "+" else -1.0
        active = sign * s.direct_active
        shortening = sign * s.velocity_ref
        assert active[np.argmax(shortening)] < active[3] < active[np.argmin(shortening)]


def test_gravity_is_corrected_for_in_a_flexed_posture(model, params):
    hold = {"hip_flexion_r": 1.2, "pelvis_tilt": 0.3}
    sweep = D.isometric_sweep(model, params, "knee_angle_r", "+", 4, hold=hold)
    assert sweep.max_error_pct < 1.0
    left = D.isokinetic_sweep(model, params, "ankle_angle_l", "-", 3, hold=hold)
    assert left.max_error_pct < 1.0


def test_report_files(report, tmp_path):
    from lbmsk.outputs.dynamometer import write_dynamometer_report
    from lbmsk.report.dynamometer_figure import dynamometer_pngs

    paths = write_dynamometer_report(report, tmp_path / "dyn", dynamometer_pngs(report, "test subject"))
    assert [p.name for p in paths] == list(D.FILES)
    lines = (tmp_path / "dyn" / "isometric.csv").read_text().splitlines()
    assert lines[0].split(",") == list(D.COLUMNS)
    assert len(lines) == 1 + 7 * 2 * 7
    for name in ("isometric.png", "isokinetic.png"):
        assert (tmp_path / "dyn" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "dyn" / "summary.json").read_text())
    assert summary["worst_error_pct"] < 1.0 and len(summary["max_error_pct"]) == 28


def test_bad_arguments(model, params):
    with pytest.raises(LbmskError, match="unknown DoF"):
        D.resolve_coordinates(["KNEE"])
    assert D.resolve_coordinates(["KFE", "hip_flexion_l"], ("r", "l")) == ["knee_angle_r", "hip_flexion_l", "knee_angle_l"]
    with pytest.raises(LbmskError, match="not a joint coordinate"):
        D.isometric_sweep(model, params, "pelvis_tx", "+", 2)


def test_cli_dynamometer(tmp_path, capsys):
    out = tmp_path / "dyn"
    subject = ["--sex", "female", "--age", "40", "--height", "1.62", "--mass", "60"]
    assert main(["dynamometer", *subject, "--dof", "KFE,AEI", "--direction", "pos", "--angles", "3", "--velocities", "3",
                 "-o", str(out)]) == 0
    assert "4 sweeps of knee_angle_r, ankle_eversion_r" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == sorted([*D.FILES, OUTPUTS_RECORD])
    bad = tmp_path / "bad"
    assert main(["dynamometer", *subject, "--dof", "ELBOW", "-o", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lbmsk: error: unknown DoF 'ELBOW'") and err.count("\n") == 1
    assert not bad.exists()
