"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/optimisation/test_static_optimization.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import _paper_reference as paper
import numpy as np
import pytest
from _real_trials import gait2392_inverse_dynamics
from conftest import REPO, shared_data

from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.coordinates import JOINT_NAMES, PELVIS_NAMES
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import static_optimization

EXAMPLE = REPO / "data" / "examples"


@pytest.fixture(scope="module")
def params(male):
    return mtg_parameters(male)


def test_real_gait2392_static_optimization(tmp_path):
    subject, model, identified = gait2392_inverse_dynamics()
    params = mtg_parameters(subject)
    args = (params, identified.time, identified.q, identified.qd, identified.generalized_forces)
    exact = static_optimization(*args)
    for solver in ("qp", "qp-batched"):
        other = static_optimization(*args, solver=solver)
        np.testing.assert_allclose(other.activations, exact.activations, atol=1e-6)
        np.testing.assert_allclose(other.reserves, exact.reserves, atol=1e-6)
    rebuilt = exact.mtg_torques.sum(axis=0) + exact.passive_torques + exact.reserves
    np.testing.assert_allclose(rebuilt, identified.generalized_forces[:, 6:], atol=1e-6)
    assert exact.n_frames == 1500
    summary = exact.summary()
    # Walking asks at most 0.67 of the hip and 0.41 of the knee MTG capacities (measured, max over
    # frames of |tau_ID - tau_p| / |C|): no reserve there. A capacity halved, or a passive torque
    # grossly off, makes reserves appear.
    for name in JOINT_NAMES:
        if name.startswith(("hip_", "knee_")):
            assert summary["max_reserve_Nm"][name] == 0.0, name
            assert summary["frames_with_reserve"][name] == 0, name
    # At the ankle the demand exceeds the model's capacities (up to 1.5x in plantar flexion, 2.9x in
    # eversion): reserves there are expected, but only ever the torque beyond capacity, on the
    # demand's side and never larger than the demand itself.
    demand = identified.generalized_forces[:, 6:] - exact.passive_torques
    assert max(summary["max_reserve_Nm"][n] for n in JOINT_NAMES if n.startswith("ankle_")) > 1.0
    assert np.all(exact.reserves * demand >= 0.0)
    assert np.all(np.abs(exact.reserves) <= np.abs(demand) + 1e-12)
    # Pelvis residuals are the inverse-dynamics pelvis generalized forces, unchanged.
    np.testing.assert_array_equal(exact.residuals, identified.generalized_forces[:, :6])
    for i, name in enumerate(PELVIS_NAMES):
        assert summary["max_abs_residual"][name] == np.abs(identified.generalized_forces[:, i]).max()
    # ... and physically sized: the model carries 50.8 % of the body mass (Table 3, male: pelvis
    # 14.2 + 2 x (thigh 12.3 + leg 4.8 + foot 1.2)), the force plates the whole body's weight, so
    # over 1.5 s of walking (mean vertical acceleration ~ 0) the mean vertical pelvis force is
    # minus the weight of the missing 49.2 % (trunk, arms, head): -350.3 N (measured -358.8 N).
    missing_weight = (1.0 - 0.508) * subject.mass * 9.80665
    assert np.mean(exact.residuals[:, 1]) == pytest.approx(-missing_weight, rel=0.05)


def test_cli_so_from_opensim_id_result(tmp_path):
    folder = shared_data("opensim_gait2354_walk1")
    out = tmp_path / "so"
    code = main(["so", str(folder / "subject01_walk1_ik.mot"), "--torques", str(folder / "opensim_id_output.sto"),
                 "--profile", "opensim", "--source-model", str(folder / "subject01_simbody.osim"),
                 "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6", "--format", "csv", "-o", str(out)])
    assert code == 0
    reserves = read_storage(out / "reserves.csv")
    assert reserves.time.size == 73 and np.all(np.isfinite(reserves.data))
    assert np.all(reserves.column("ankle_adduction_r_reserve") == 0.0)  # no counterpart in OpenSim: torque 0
    # Against independent references: OpenSim's own ID moments (the input) must be what the
    # activations produce through the paper's Eq. 12 (tests/_paper_reference.py: the tables and
    # Eqs. 5-8 written out, Eq. 6 for this subject, unknown dominance) at the IK angles, plus the
    # reserves. The angular velocities here are central differences of the unfiltered IK angles
    # (lbmsk filters at 6 Hz), hence the few-percent tolerance. The joints named alike in both models.
    activations = read_storage(out / "activations.csv")
    ik, opensim_id = read_storage(folder / "subject01_walk1_ik.mot"), read_storage(folder / "opensim_id_output.sto")
    assert ik.in_degrees
    reference = paper.SubjectReference(True, 25, 1.75, 72.6)
    t = activations.time
    for j, name in enumerate(paper.JOINTS):
        if name.startswith(("ankle_eversion", "ankle_adduction")):
            continue
        angle = np.radians(ik.column(name))
        theta, omega = np.interp(t, ik.time, angle), np.interp(t, ik.time, np.gradient(angle, ik.time))
        c = np.stack([np.array([paper.capacity(paper.DOFS[j % 7], d, reference.tau0[i, j], a, b) for a, b in zip(theta, omega)])
                      for i, d in enumerate("+-")])
        passive = np.array([paper.passive(paper.DOFS[j % 7], True, a, b) for a, b in zip(theta, omega)])
        produced = (activations.column(f"{name}_pos") * c[0] + activations.column(f"{name}_neg") * c[1] + passive
                    + reserves.column(f"{name}_reserve"))
        expected = np.interp(t, opensim_id.time, opensim_id.column(f"{name}_moment"))
        rms = np.sqrt(np.mean((produced - expected) ** 2)) / np.abs(expected).max()
        assert rms < 0.06, (name, rms)
