"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/report/test_plot.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import numpy as np
from conftest import shared_data

from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage
from lbmsk.report.trial_data import load_trial

README_ID = ("id data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml "
             "-o out/squat_id.sto")


# -- cycle normalisation and averaging --------------------------------------------------------


def test_real_walk_id_then_plot_with_opensim_reference(tmp_path, capsys):
    folder = shared_data("opensim_gait2354_walk1")
    walk = tmp_path / "walk_id.sto"
    assert main(["id", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"),
                 "--profile", "opensim", "--source-model", str(folder / "subject01_simbody.osim"),
                 "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6", "-o", str(walk)]) == 0
    reference = folder / "opensim_id_output.sto"
    out = tmp_path / "plots"
    capsys.readouterr()
    assert main(["plot", str(walk), "--reference", str(reference), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["moments.png", "powers.png", "report.html"]
    # events from the recorded loads; the 0.4-1.6 s of the ID hold no complete stride
    assert "right foot" in text and "0 inside the data's 0.4 to 1.6 s" in text
    trial = load_trial("walk", walk, reference=reference)
    assert trial.mass_kg == 72.6 and set(trial.events) == {"r", "l"}
    opensim = read_storage(reference)
    np.testing.assert_allclose(trial.reference.column("ankle_eversion_r"), -opensim.column("subtalar_angle_r_moment"))
    np.testing.assert_allclose(trial.reference.column("knee_angle_l"), opensim.column("knee_angle_l_moment"))
    assert "ankle_adduction_r" not in trial.reference.labels  # no counterpart in OpenSim's model
    ours, theirs = trial.moments.column("ankle_angle_r"), trial.reference.column("ankle_angle_r")
    assert np.corrcoef(ours, np.interp(trial.moments.time, trial.reference.time, theirs))[0, 1] > 0.95
