"""The shared OpenSim trials as the real-data tests use them (each call skips, with the reason, when
the shared data is absent)."""

from __future__ import annotations

import warnings

from conftest import shared_data

from lbmsk import Subject
from lbmsk.dynamics.inverse import InverseDynamicsResult, inverse_dynamics
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.multibody import Model, build_model


def gait2392_inverse_dynamics() -> tuple[Subject, Model, InverseDynamicsResult]:
    """OpenSim's Gait2392 SO trial (subject01, male, 72.6 kg; 1.75 m assumed) through lbmsk's ID,
    6 Hz, with the opensim profile and the trial's own model for the pelvis re-referencing."""
    folder = shared_data("opensim_gait2392_so")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.75, 72.6)
    model = build_model(subject)
    motion = read_motion(folder / "subject01_walk1_Kinematics.sto", model, profile="opensim",
                         source_model=folder / "subject01_simbody_adjusted_StaticOp.osim")
    identified = inverse_dynamics(model, motion, read_external_loads(folder / "foot_floor_loads.xml"), lowpass=6.0)
    return subject, model, identified
