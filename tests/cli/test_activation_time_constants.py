"""--activation-time-constants (issue 25): Eq. 9's pair as a choice on so, simulate, track and nmpc,
applied through the MTG overrides (one path with --mtg-params), recorded in headers and summary.json.

Checked against Eq. 9's closed-form inverse: the exact solver's excitation is u = a + ȧ t_act
(0.5 + 1.5 a) where ȧ >= 0 and a + ȧ t_deact / (0.5 + 1.5 a) where ȧ < 0, so with the same
activations u - a scales by exactly the ratio of the time constants."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _cli_probe import refused
from conftest import REPO

from lbmsk.cli.main import main
from lbmsk.errors import ArgumentError
from lbmsk.io.storage_reader import read_storage
from lbmsk.muscle.activation import LITERATURE_TIME_CONSTANTS_S, time_constant_overrides
from lbmsk.muscle.labels import mtg_columns

EXAMPLE = REPO / "data" / "examples"
PAPER_T_ACT = 0.040 + 0.00025 * 24  # s, the example subject (24 y): t_act = 40 + 0.25 age ms
PAPER_T_DEACT = 4 * PAPER_T_ACT


def _so(tmp_path, name, *flags):
    return main(["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"),
                 "--subject", str(EXAMPLE / "subject.toml"), *flags, "-o", str(tmp_path / name)])


def _table(folder, stem="excitations"):
    table = read_storage(folder / f"{stem}.sto")
    return table, np.stack([table.column(c) for c in mtg_columns()], axis=1)


def test_choices_parse_to_overrides():
    assert time_constant_overrides("paper") == {}
    assert time_constant_overrides("15,50") == {"t_act": 0.015, "t_deact": 0.05}
    assert time_constant_overrides("thelen2003") == {"t_act": 0.015, "t_deact": 0.05}
    assert time_constant_overrides(" OpenSim ") == {"t_act": 0.010, "t_deact": 0.040}
    assert LITERATURE_TIME_CONSTANTS_S == {"thelen2003": (0.015, 0.050), "opensim": (0.010, 0.040)}
    for bad, needle in (("15", "expected T_ACT,T_DEACT in ms"), ("0,50", "T_ACT 0 ms must be from 1"),
                        ("0.015,0.05", r"T_ACT 0.015 ms must be from 1 to 1000 ms \(the values are in ms"),
                        ("40,10", "T_DEACT 10 ms is shorter than T_ACT 40 ms: swapped"),
                        ("15,5000", "T_DEACT 5000 ms"), ("fast", "one of paper, thelen2003, opensim"),
                        ("15,nan", "T_DEACT nan ms")):
        with pytest.raises(ArgumentError, match=needle):
            time_constant_overrides(bad, "--activation-time-constants")


def test_so_uses_records_and_scales_the_excitations(tmp_path, capsys):
    assert _so(tmp_path, "paper") == 0
    assert _so(tmp_path, "lit", "--activation-time-constants", "15,50") == 0
    paper, u_paper = _table(tmp_path / "paper")
    lit, u_lit = _table(tmp_path / "lit")
    _, a_paper = _table(tmp_path / "paper", "activations")
    _, a_lit = _table(tmp_path / "lit", "activations")
    np.testing.assert_allclose(a_lit, a_paper, atol=1e-12)  # frame by frame: Eq. 9 plays no part
    # u - a scales by t_act'/t_act on rises and t_deact'/t_deact on falls (the same ȧ and a)
    rise, fall = u_paper - a_paper > 1e-6, u_paper - a_paper < -1e-6
    assert rise.sum() > 100 and fall.sum() > 100
    np.testing.assert_allclose((u_lit - a_lit)[rise], (u_paper - a_paper)[rise] * 0.015 / PAPER_T_ACT, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose((u_lit - a_lit)[fall], (u_paper - a_paper)[fall] * 0.050 / PAPER_T_DEACT, rtol=1e-6, atol=1e-12)
    assert lit.header["activation_time_constants"] == "t_act 15 ms, t_deact 50 ms (--activation-time-constants 15,50)"
    assert paper.header["activation_time_constants"].startswith("t_act 46 ms, t_deact 184 ms (the paper's Eq. 9")
    summary = json.loads((tmp_path / "lit" / "summary.json").read_text())
    assert summary["activation_time_constants_s"] == {"t_act": 0.015, "t_deact": 0.05}
    assert summary["inputs"]["activation_time_constants"] == lit.header["activation_time_constants"]
    assert summary["excitation_rows"] == "linear_interpolation"  # frame-by-frame values, not held rows


def test_option_wins_over_the_mtg_params_file(tmp_path, capsys):
    overrides = tmp_path / "mtg.toml"
    overrides.write_text("[mtg]\nt_act = 0.03\ngamma = 3.5\n")
    assert _so(tmp_path, "file", "--mtg-params", str(overrides)) == 0
    file_only, _ = _table(tmp_path / "file")
    assert file_only.header["activation_time_constants"] == f"t_act 30 ms, t_deact 120 ms (--mtg-params {overrides})"
    assert _so(tmp_path, "both", "--mtg-params", str(overrides), "--activation-time-constants", "opensim") == 0
    both, _ = _table(tmp_path / "both")
    assert both.header["activation_time_constants"] == "t_act 10 ms, t_deact 40 ms (--activation-time-constants opensim)"
    assert _so(tmp_path, "back", "--mtg-params", str(overrides), "--activation-time-constants", "paper") == 0
    back, _ = _table(tmp_path / "back")
    assert back.header["activation_time_constants"].startswith("t_act 46 ms, t_deact 184 ms (the paper's")


@pytest.mark.parametrize("command", ["so", "simulate", "track", "nmpc"])
def test_bad_choice_is_refused_on_every_command(tmp_path, capsys, command):
    common = ["--subject", str(EXAMPLE / "subject.toml"), "--activation-time-constants", "15;50"]
    argv = {"so": ["so", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"), *common,
                   "-o", str(tmp_path / "so")],
            "simulate": ["simulate", "--level", "excitation", "--inputs", str(EXAMPLE / "squat.mot"), *common,
                         "--t-end", "0.1", "-o", str(tmp_path / "sim.sto")],
            "track": ["track", str(EXAMPLE / "squat.mot"), "--loads", str(EXAMPLE / "squat_loads.xml"), *common,
                      "-o", str(tmp_path / "track")],
            "nmpc": ["nmpc", str(EXAMPLE / "squat.mot"), "--horizon", "0.1", "--period", "0.02", *common, "-o", str(tmp_path / "nmpc")]}[command]
    if command in ("track", "nmpc"):
        pytest.importorskip("casadi")
    refused(capsys, argv, "--activation-time-constants", "'15;50'")
    assert not (tmp_path / "so").exists() and not (tmp_path / "sim.sto").exists()


def test_help_cites_the_values(capsys):
    with pytest.raises(SystemExit):
        main(["so", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for needle in ("--activation-time-constants", "Thelen 2003", "15,50 ms", "10,40 ms", "FirstOrderMuscleActivationDynamics",
                   "t_act = 40 + 0.25 age ms"):
        assert needle in text, needle
