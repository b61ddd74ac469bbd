"""`lbmsk id`/`lbmsk so` with OpenSim motions (issue 23), on the excerpts in tests/data/osim_*:

- without --source-model, a Rajagopal IK (knee_angle + in flexion) mapped by name is refused: exit 2,
  one line naming knee_angle_r, how far beyond its range, the likely convention and the remedy;
  the Gait2354/Gait2392 walks and Hamner's run (beyond Table 4's hip extension, but not reversed)
  still pass;
- with --source-model the same file runs, the header says how each coordinate was mapped, and
  `lbmsk so` locks the counterparts of the constant subtalar angle besides ankle_adduction.
"""

from __future__ import annotations

import json

import pytest
from _cli_probe import refused
from conftest import REPO

from lbmsk.cli.main import main

DATA = REPO / "tests" / "data"
SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "75"]


def _inputs(case: str) -> list[str]:
    return [str(DATA / case / "ik.mot"), "--loads", str(DATA / case / "loads.xml"), "--profile", "opensim", *SUBJECT]


def test_reversed_knee_without_source_model_is_refused(tmp_path, capsys):
    out = tmp_path / "id.sto"
    refused(capsys, ["id", *_inputs("osim_rajagopal"), "-o", out],
            "ik.mot", "knee_angle_r", "beyond its range", "% of frames", "+ in flexion", "--source-model")
    assert not out.exists()


@pytest.mark.parametrize("case", ["osim_gait2354", "osim_gait2392", "osim_hamner"])
def test_same_convention_without_source_model_passes(tmp_path, capsys, case):
    assert main(["id", *_inputs(case), "-o", str(tmp_path / "id.sto")]) == 0
    assert (tmp_path / "id.sto").exists()


def test_source_model_maps_the_reversed_knee(tmp_path, capsys):
    out = tmp_path / "id.sto"
    assert main(["id", *_inputs("osim_rajagopal"), "--source-model", str(DATA / "osim_rajagopal" / "model.osim"), "-o", str(out)]) == 0
    header = out.read_text().split("endheader")[0]
    assert "mapped through the segments of source model Rajagopal2016" in header
    assert "knee_angle_r -> -1.0" in header and "knee_angle_l -> -1.0" in header


def test_so_locks_the_constant_subtalar_counterpart(tmp_path, capsys):
    out = tmp_path / "so"
    assert main(["so", *_inputs("osim_gait2354"), "--source-model", str(DATA / "osim_gait2354" / "model.osim"), "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["locked"]) == {"ankle_eversion_r", "ankle_adduction_r", "ankle_eversion_l", "ankle_adduction_l"}
