"""The shared Gait2354 walk (tests/conftest.py's shared_data(): skipped with a reason when absent)
mapped through its own model (issue 23).

- lbmsk's ID against OpenSim's ID output of the whole trial: r >= 0.95 for hip, knee and ankle
  flexion on both sides (measured: 0.97-0.999);
- the constant subtalar angle (5.2 deg right, 14.9 deg left) is a fixed offset, not eversion: the
  locked ankle_adduction's constraint torque stays at the GRF's own moment about that axis (the
  issue measured 10-14 N*m; the name mapping gave 25-33 N*m, asserted here as the failing case);
- without a source model the name rules still pass this walk (no range error).
"""

from __future__ import annotations

import warnings

import numpy as np
from conftest import shared_data

from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.coordinates import BY_NAME, JOINT_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.model.subject import Subject
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.optimisation.static import static_optimization

FLEXION = ("hip_flexion_r", "hip_flexion_l", "knee_angle_r", "knee_angle_l", "ankle_angle_r", "ankle_angle_l")


def _walk(source_model: bool):
    folder = shared_data("opensim_gait2354_walk1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.75, 72.6)
    model = build_model(subject)
    motion = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim",
                         source_model=folder / "subject01_simbody.osim" if source_model else None)
    result = inverse_dynamics(model, motion, read_external_loads(folder / "subject01_walk1_grf.xml"), lowpass=6.0)
    return folder, subject, result


def test_real_walk_through_its_model_matches_opensim_id():
    folder, _, result = _walk(True)
    opensim = read_storage(folder / "opensim_id_output.sto")
    for name in FLEXION:
        theirs = np.interp(result.time, opensim.time, opensim.data[:, opensim.column_names.index(f"{name}_moment")])
        ours = result.generalized_forces[:, BY_NAME[name].index]
        assert np.corrcoef(ours, theirs)[0, 1] >= 0.95, name


def _adduction_constraint(source_model: bool) -> float:
    _, subject, result = _walk(source_model)
    so = static_optimization(mtg_parameters(subject), result.time, result.q, result.qd, result.generalized_forces,
                             locked=result.unmeasured)
    return max(float(np.abs(so.constraint_torques[:, JOINT_NAMES.index(f"ankle_adduction_{s}")]).max()) for s in "rl")


def test_real_constant_subtalar_does_not_load_ankle_adduction():
    assert _adduction_constraint(True) < 15.0
    assert _adduction_constraint(False) > 20.0  # the name mapping: subtalar as eversion tilts the axes
