"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/dynamics/test_inverse_dynamics.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_data

from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage

OPENSIM_MOMENTS = ["hip_flexion", "hip_adduction", "knee_angle", "ankle_angle"]

SUBJECT_FLAGS = ["--sex", "male", "--age", "25", "--height", "1.80", "--mass", "80"]


def test_real_gait2354_against_opensim(tmp_path):
    folder = shared_data("opensim_gait2354_walk1")
    out = tmp_path / "walk_id.sto"
    code = main(["id", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"),
                 "--profile", "opensim", "--source-model", str(folder / "subject01_simbody.osim"),
                 "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6", "-o", str(out)])
    assert code == 0
    ours = read_storage(out)
    reference = read_storage(folder / "opensim_id_output.sto")
    np.testing.assert_allclose(ours.time, reference.time, atol=1e-6)
    report = {}
    for side in ("r", "l"):
        for stem in OPENSIM_MOMENTS:
            label = f"{stem}_{side}_moment"
            a, b = ours.column(label), reference.column(label)
            r = np.corrcoef(a, b)[0, 1]
            rms = float(np.sqrt(np.mean((a - b) ** 2)))
            report[label] = (round(r, 3), round(rms, 2))
            assert r >= 0.95 and rms <= 10.0, (label, r, rms)
    print("r, RMS (N*m) against OpenSim 4.6:", report)


def test_real_gait2392_legacy_grf_header_runs(tmp_path):
    folder = shared_data("opensim_gait2392_so")
    out = tmp_path / "so_id.csv"
    code = main(["id", str(folder / "subject01_walk1_Kinematics.sto"), "--loads", str(folder / "foot_floor_loads.xml"),
                 "--profile", "opensim", "--source-model", str(folder / "subject01_simbody_adjusted_StaticOp.osim"),
                 "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6", "-o", str(out)])
    assert code == 0
    result = read_storage(out)
    assert result.time.size == 1500 and np.all(np.isfinite(result.data))
    # Newton on the lower body, against the force plates' own numbers: the residual force along
    # ground Y plus the measured vertical GRF is m_lb (a_com,y + g); over 1.5 s of walking the mean
    # a_com,y is near 0, so its mean is m_lb g, m_lb = 50.8 % of the body mass (Table 3, male:
    # pelvis 14.2 + 2 x (thigh 12.3 + leg 4.8 + foot 1.2)).
    grf = read_storage(folder / "subject01_walk1_grf.mot")
    vertical = sum(np.interp(result.time, grf.time, grf.column(f"{side}_foot_force_vy")) for side in ("right", "left"))
    assert vertical.mean() > 0.9 * 72.6 * 9.80665  # the plates push up, about the body weight on average
    lower_body_weight = 0.508 * 72.6 * 9.80665
    assert np.mean(result.column("pelvis_ty_force") + vertical) == pytest.approx(lower_body_weight, rel=0.05)
