"""The bundled example files that lbmsk.examples makes beside the squat (data/examples/README.md):
the squat's marker trials, the simulated leg swing and the weights file are current (regenerated
here and compared) and are what their README says: markers on the model's own landmarks, a swing
that flexes the hip and knee from rest. (The squat itself: tests/unit/dynamics/test_inverse_dynamics.py.)"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

from lbmsk.examples import EXAMPLE_SUBJECT, SWING_COORDINATES, TRACK_WEIGHTS_TOML, write_squat_markers, write_swing_example
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.trc import read_trc

EXAMPLES = REPO / "data" / "examples"


@pytest.mark.parametrize("name", ["squat_static.trc", "squat.trc"])
def test_marker_trials_are_current(tmp_path, name):
    write_squat_markers(tmp_path)
    fresh, bundled = read_trc(tmp_path / name), read_trc(EXAMPLES / name)
    assert fresh.labels == bundled.labels
    np.testing.assert_allclose(fresh.time, bundled.time, atol=1e-12)
    # written to 0.01 mm: a build whose last float digit differs may round one cell the other way
    np.testing.assert_allclose(fresh.ground_p_markers, bundled.ground_p_markers, rtol=0, atol=1.1e-5)


def test_static_trial_puts_the_heel_marker_on_the_model_heel():
    from lbmsk.model.multibody import build_model

    model = build_model(EXAMPLE_SUBJECT)
    static = read_trc(EXAMPLES / "squat_static.trc")
    motion = read_storage(EXAMPLES / "squat.mot")
    q0 = np.radians(motion.data[0]) * np.array([0.0 if c.translational else 1.0 for c in model.coordinates])
    q0[:3] = motion.data[0, :3]  # translations are in m
    heel = model.frame_position("r_CAL", q0)
    np.testing.assert_allclose(static.ground_p_markers[0, static.labels.index("R.Heel")], heel, atol=2e-5)
    assert np.ptp(static.ground_p_markers, axis=0).max() == 0.0  # standing still


def test_swing_is_current_and_swings(tmp_path):
    write_swing_example(tmp_path)
    fresh, bundled = read_storage(tmp_path / "swing.mot"), read_storage(EXAMPLES / "swing.mot")
    assert tuple(fresh.column_names) == tuple(bundled.column_names) == SWING_COORDINATES
    np.testing.assert_allclose(fresh.time, bundled.time, atol=1e-12)
    np.testing.assert_allclose(fresh.data, bundled.data, rtol=1e-6, atol=1e-6)
    # a real swing: from rest at zero, the hip flexes and the knee bends by tens of degrees
    assert np.all(bundled.data[0] == 0.0)
    assert bundled.column("hip_flexion_r").max() > 20 and bundled.column("knee_angle_r").min() < -20


def test_weights_file_is_the_one_track_help_shows():
    from lbmsk.cli.track import NOTES
    from lbmsk.control.weights import weights_from_toml

    assert (EXAMPLES / "weights.toml").read_text(encoding="utf-8") == TRACK_WEIGHTS_TOML
    shown = [line.strip() for line in NOTES.split("\n\n")[0].splitlines()[1:]]
    assert shown == [line.strip() for line in TRACK_WEIGHTS_TOML.splitlines()[1:]]
    weights_from_toml(EXAMPLES / "weights.toml")  # reads
