"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/cli/test_startup.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

from _cli_probe import modules_after
from conftest import shared_data


def test_id_on_the_real_walk_loads_no_scipy_submodule(tmp_path):
    folder = shared_data("opensim_gait2354_walk1")
    loaded = modules_after(["id", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"),
                             "--profile", "opensim", "--source-model", str(folder / "subject01_simbody.osim"),
                             "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6",
                             "-o", str(tmp_path / "walk.sto")])
    assert loaded == {"numpy", "pinocchio"}
