"""Forward simulation that says what happened: ``lbmsk so`` -> ``lbmsk simulate --level active``
end to end, a coordinate leaving its range of motion reported (first time, coordinate, value), and
a diverging simulation stopped with its own exit code (4) and message."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import REPO

from lbmsk.cli.exit_codes import EXIT_SIMULATION_FAILED
from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage

EXAMPLES = REPO / "data" / "examples"
SUBJECT = ["--subject", str(EXAMPLES / "subject.toml")]
MOTION = str(EXAMPLES / "squat.mot")
LOADS = ["--loads", str(EXAMPLES / "squat_loads.xml")]


@pytest.fixture(scope="module")
def so_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("so") / "squat_so"
    assert main(["so", MOTION, *LOADS, *SUBJECT, "-o", str(out)]) == 0
    return out


def _simulate(inputs, out, *extra: str) -> int:
    return main(["simulate", "--level", "active", "--inputs", str(inputs), "--initial", MOTION, *LOADS, *SUBJECT,
                 "--t-end", "0.3", "--output-dt", "0.01", "-o", str(out), *extra])


def test_so_output_drives_simulate_active(so_dir, tmp_path, capsys):
    mtg = read_storage(so_dir / "mtg_torques.sto")
    # The same active torques written by hand as <coordinate>_moment columns (the documented format).
    joints = sorted({name.rsplit("_", 1)[0] for name in mtg.column_names}, key=lambda n: mtg.column_names.index(n + "_pos"))
    columns = {name: i for i, name in enumerate(mtg.column_names)}
    moments = np.column_stack([mtg.data[:, columns[j + "_pos"]] + mtg.data[:, columns[j + "_neg"]] for j in joints])
    assert np.abs(moments).max() > 10.0  # the squat's MTGs do work: the comparison below means something
    by_hand = tmp_path / "active.sto"
    write_storage(by_hand, mtg.time, [j + "_moment" for j in joints], moments, name="active")

    assert _simulate(so_dir / "mtg_torques.sto", tmp_path / "from_so.sto") == 0
    report = capsys.readouterr()
    assert _simulate(by_hand, tmp_path / "by_hand.sto") == 0
    from_so, hand = read_storage(tmp_path / "from_so.sto"), read_storage(tmp_path / "by_hand.sto")
    assert from_so.column_names == hand.column_names
    np.testing.assert_allclose(from_so.data, hand.data, rtol=0, atol=1e-9)
    assert "mtg_torques" in report.out and "active torques from MTG torques" in report.out


def test_range_of_motion_exit_is_reported_where_it_happens(so_dir, tmp_path, capsys):
    from lbmsk import build_model
    from lbmsk.model.subject import Subject

    out = tmp_path / "sim.sto"
    assert _simulate(so_dir / "mtg_torques.sto", out) == 0
    report = capsys.readouterr()
    warning = [line for line in report.err.splitlines() if "left its range of motion" in line]
    assert len(warning) == 1 and warning[0].startswith("lbmsk: warning:")
    # Independently: the first output sample outside Table 4's limits, from the file and the model.
    model = build_model(Subject.from_toml(EXAMPLES / "subject.toml"))
    sim = read_storage(out)
    lower, upper = model.pin_model.lowerPositionLimit, model.pin_model.upperPositionLimit
    first = []
    for name in model.q_index:
        if name.startswith("pelvis"):
            continue
        q = sim.data[:, sim.column_names.index(name)]
        i = model.q_index[name]
        k = np.flatnonzero((q < lower[i] - 1e-9) | (q > upper[i] + 1e-9))
        if k.size:
            first.append((sim.time[k[0]], name, q[k[0]]))
    assert first, "the open-loop run should leave the range of motion within 0.3 s"
    t, name, value = min(first, key=lambda entry: entry[0])  # ties: the first in coordinate order
    assert f"{name} left its range of motion" in warning[0]
    assert f"at t = {t:.6g} s ({math.degrees(value):.1f} deg" in warning[0]
    assert f"{len(first)} coordinate(s) left the range of motion" in report.out
    assert sum("left its range of motion" in line for line in out.read_text().splitlines()[:80]) == len(first)


@pytest.mark.parametrize("method", ["RK45", "rk4"])
def test_diverging_simulation_exits_4_with_its_own_message(tmp_path, capsys, method):
    torques = tmp_path / "id.sto"
    assert main(["id", MOTION, *LOADS, *SUBJECT, "-o", str(torques)]) == 0
    capsys.readouterr()
    out = tmp_path / "replay.sto"
    code = main(["simulate", "--level", "torque", "--inputs", str(torques), "--initial", MOTION, *LOADS, *SUBJECT,
                 "--method", method, "--t-end", "2", "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_SIMULATION_FAILED == 4
    assert len(err) == 1 and err[0].startswith("lbmsk: error: the simulation diverged:")
    assert "deg at t = " in err[0]
    assert not out.exists()
