"""Locked coordinates (static_optimization(locked=...), ``lbmsk so --lock``): a coordinate the motion
does not determine gets no MTG target; its inverse-dynamics torque minus its passive torque is a
constraint torque, so that MTG + passive + reserve + constraint torques rebuild the ID torques."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO

from lbmsk import Subject
from lbmsk.cli.main import main
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.errors import LbmskError
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import static_optimization

EXAMPLE = REPO / "data" / "examples"
AAA = ("ankle_adduction_r", "ankle_adduction_l")


@pytest.fixture(scope="module")
def squat():
    subject = Subject.from_toml(EXAMPLE / "subject.toml")
    model = build_model(subject)
    identified = inverse_dynamics(model, read_motion(EXAMPLE / "squat.mot", model),
                                  read_external_loads(EXAMPLE / "squat_loads.xml"), lowpass=6.0)
    return mtg_parameters(subject), identified


def _rebuilt(result) -> np.ndarray:
    return result.mtg_torques.sum(axis=0) + result.passive_torques + result.reserves + result.constraint_torques


@pytest.mark.parametrize("solver", ["exact", "qp", "dynamic"])
def test_locked_torque_goes_to_the_constraint_only(squat, solver):
    params, identified = squat
    args = (params, identified.time, identified.q, identified.qd, identified.generalized_forces)
    free = static_optimization(*args, solver=solver)
    locked = static_optimization(*args, solver=solver, locked="knee_angle_r,ankle_adduction_l")
    lock = [JOINT_NAMES.index("knee_angle_r"), JOINT_NAMES.index("ankle_adduction_l")]
    other = [j for j in range(len(JOINT_NAMES)) if j not in lock]
    assert locked.locked == ("knee_angle_r", "ankle_adduction_l")
    demand = identified.generalized_forces[:, 6:] - locked.passive_torques
    # At the locked coordinates: all of tau_ID - tau_p is constraint, nothing is MTG or reserve.
    np.testing.assert_array_equal(locked.constraint_torques[:, lock], demand[:, lock])
    for array in (locked.activations, locked.mtg_torques, locked.excitations):
        assert np.all(array[:, :, lock] == 0.0)
    assert np.all(locked.reserves[:, lock] == 0.0)
    assert np.abs(demand[:, lock[0]]).max() > 10.0  # the squat's right knee torque is real, so it really moved
    # Elsewhere: no constraint, and the same answer as without the lock (the joints are separable).
    assert np.all(locked.constraint_torques[:, other] == 0.0)
    np.testing.assert_allclose(locked.activations[:, :, other], free.activations[:, :, other], atol=1e-6)
    np.testing.assert_allclose(_rebuilt(locked), identified.generalized_forces[:, 6:], atol=1e-6)
    assert np.all(free.constraint_torques == 0.0) and free.locked == ()
    summary = locked.summary()
    assert summary["locked"] == ["knee_angle_r", "ankle_adduction_l"]
    assert summary["max_constraint_torque_Nm"]["knee_angle_r"] == pytest.approx(np.abs(demand[:, lock[0]]).max())


def test_lock_rejects_pelvis_and_unknown_names(squat):
    params, identified = squat
    args = (params, identified.time, identified.q, identified.qd, identified.generalized_forces)
    for bad, needle in (("pelvis_tx", "pelvis"), ("knee_angle_x", "knee_angle_x")):
        with pytest.raises(LbmskError, match=needle):
            static_optimization(*args, locked=bad)


def _opensim_like_squat(tmp_path):
    """The squat's motion without its ankle_adduction columns: what an OpenSim gait model writes."""
    storage = read_storage(EXAMPLE / "squat.mot")
    keep = [i for i, name in enumerate(storage.column_names) if not name.startswith("ankle_adduction")]
    path = tmp_path / "squat_opensim.mot"
    write_storage(path, storage.time, [storage.column_names[i] for i in keep], storage.data[:, keep],
                  name="squat", in_degrees=storage.in_degrees)
    return path


def _so(tmp_path, motion, *flags, out="so"):
    return main(["so", str(motion), "--loads", str(EXAMPLE / "squat_loads.xml"), "--subject", str(EXAMPLE / "subject.toml"),
                 "--profile", "opensim", *flags, "-o", str(tmp_path / out)])


def test_cli_opensim_profile_locks_ankle_adduction_by_default(tmp_path, capsys):
    motion = _opensim_like_squat(tmp_path)
    assert _so(tmp_path, motion) == 0
    assert "locked ankle_adduction_r, ankle_adduction_l" in capsys.readouterr().out
    summary = json.loads((tmp_path / "so" / "summary.json").read_text())
    assert summary["locked"] == list(AAA) and set(summary["max_constraint_torque_Nm"]) == set(AAA)
    constraint = read_storage(tmp_path / "so" / "constraint_torques.sto")
    assert list(constraint.column_names) == [f"{name}_moment" for name in JOINT_NAMES]
    lines = (tmp_path / "so" / "constraint_torques.sto").read_text().splitlines()
    assert any(line.startswith("locked=ankle_adduction_r, ankle_adduction_l (not determined by the motion") for line in lines)
    moved = [name for name in JOINT_NAMES if np.abs(constraint.data[:, JOINT_NAMES.index(name)]).max() > 0.0]
    assert set(moved) <= set(AAA)
    activations = read_storage(tmp_path / "so" / "activations.sto")
    for name in AAA:
        for suffix in ("_pos", "_neg"):
            assert np.all(activations.data[:, activations.column_names.index(name + suffix)] == 0.0)
    # --lock none: the MTGs take ankle adduction again, nothing is constraint.
    assert _so(tmp_path, motion, "--lock", "none", out="so_free") == 0
    free = json.loads((tmp_path / "so_free" / "summary.json").read_text())
    assert free["locked"] == [] and free["max_constraint_torque_Nm"] == {}
    assert np.all(read_storage(tmp_path / "so_free" / "constraint_torques.sto").data == 0.0)
    # An explicit list replaces the default.
    assert _so(tmp_path, motion, "--lock", "hip_rotation_l", out="so_hip") == 0
    assert json.loads((tmp_path / "so_hip" / "summary.json").read_text())["locked"] == ["hip_rotation_l"]


def test_batch_so_locks_what_the_motion_does_not_determine(tmp_path):
    from lbmsk.batch import read_manifest, run_batch

    motion = _opensim_like_squat(tmp_path)
    manifest = tmp_path / "trials.csv"
    manifest.write_text("trial,motion,loads,subject,profile\n"
                        f"t,{motion.name},{EXAMPLE / 'squat_loads.xml'},{EXAMPLE / 'subject.toml'},opensim\n")
    run_batch(read_manifest(manifest), tmp_path / "out", steps=("id", "so"), workers=0)
    summary = json.loads(next((tmp_path / "out").rglob("summary.json")).read_text())
    assert summary["locked"] == list(AAA)
    text = next((tmp_path / "out").rglob("constraint_torques.sto")).read_text()
    assert "locked=ankle_adduction_r, ankle_adduction_l (not determined by the motion" in text
