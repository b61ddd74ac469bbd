"""``lbmsk so``'s report of excitations outside [0, 1], the deprecated --rate-limits, and the
--upper-body subject flag."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import REPO

from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage
from lbmsk.optimisation.static import EXCITATION_TOLERANCE

EXAMPLE = REPO / "data" / "examples"


def _so(tmp_path, *flags):
    return main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), *flags, "-o", str(tmp_path / "so")])


def test_excitations_outside_reported_with_worst_mtg(tmp_path, capsys):
    assert _so(tmp_path) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # one line
    summary = json.loads((tmp_path / "so" / "summary.json").read_text())
    # Independently from the written excitations: the worst value and its MTG.
    table = read_storage(tmp_path / "so" / "excitations.sto")
    beyond = np.maximum(-table.data, table.data - 1.0)
    k, c = np.unravel_index(np.argmax(beyond), beyond.shape)
    assert beyond[k, c] > EXCITATION_TOLERANCE  # the squat's static excitations do leave [0, 1]
    worst = summary["worst_excitation"]
    # (the table holds 15 significant digits: lbmsk.io.number_format)
    assert worst["mtg"] == table.column_names[c] and worst["value"] == pytest.approx(table.data[k, c], rel=1e-14)
    share = 100.0 * np.mean((beyond > EXCITATION_TOLERANCE).any(axis=1))
    assert summary["percent_frames_excitation_outside_0_1"]["any"] == pytest.approx(share, rel=1e-12)
    assert summary["excitation_range"][worst["mtg"]][0 if worst["value"] < 0 else 1] == worst["value"]
    match = re.search(r"excitations outside \[0, 1\] in ([\d.]+) % of frames \(worst (\S+) at (\w+);", out)
    assert match and float(match[1]) == round(share, 1) and match[3] == worst["mtg"]
    assert float(match[2]) == float(f"{worst['value']:.3g}")
    assert "no nervous system sends these; --solver dynamic gives excitations Eq. 9 can realise" in out
    # issue 25: the recommendation states its cost in the same line: time for these frames, and the
    # agreement with OpenSim's SO lost with the paper's time constants, pointing to the option
    frames = summary["frames"]
    assert f"at a cost: about {1e-3 * frames:.2g} s for these {frames} frames" in out
    assert "mean r 0.67 against exact's 0.84; add --activation-time-constants 15,50 for 0.81" in out


def test_dynamic_solver_has_no_such_advice(tmp_path, capsys):
    assert _so(tmp_path, "--solver", "dynamic") == 0
    out = capsys.readouterr().out
    assert "excitations outside [0, 1] in 0.0 % of frames" in out and "no nervous system" not in out
    assert json.loads((tmp_path / "so" / "summary.json").read_text())["worst_excitation"] is None


def test_rate_limits_deprecated_runs_dynamic(tmp_path, capsys):
    assert _so(tmp_path, "--rate-limits") == 0
    captured = capsys.readouterr()
    note = [line for line in captured.err.splitlines() if "--rate-limits" in line]
    assert len(note) == 1 and "deprecated" in note[0] and "--solver dynamic" in note[0]
    summary = json.loads((tmp_path / "so" / "summary.json").read_text())
    assert summary["solver"] == "dynamic" and "solver dynamic" in captured.out


def test_upper_body_flag_makes_the_model_weigh_the_subject(capsys):
    base = ["info", "--sex", "male", "--age", "30", "--height", "1.8", "--mass", "80"]
    assert main([*base, "--upper-body"]) == 0
    assert "total 80.000 kg (100.0 % of body mass" in capsys.readouterr().out
    assert main(base) == 0
    assert "total 40.640 kg (50.8 % of body mass" in capsys.readouterr().out  # Table 3: 50.8 % without it


def test_manifest_upper_body_column(tmp_path):
    from lbmsk.batch import read_manifest
    from lbmsk.batch.trial import subject_of

    manifest = tmp_path / "trials.csv"
    manifest.write_text("trial,motion,sex,age,height,mass,upper_body\n"
                        "a,squat.mot,male,24,1.8,78,yes\nb,squat.mot,male,24,1.8,78,no\n")
    with_hat, without = (subject_of(trial) for trial in read_manifest(manifest))
    assert with_hat.upper_body is True and without.upper_body is False
