"""Real OpenSim data (skipped with a reason when absent): ``lbmsk so --solver dynamic`` on the Gait2392
SO trial, then ``lbmsk simulate --level excitation`` driven by its excitations.sto, reproduces its
activations to 1e-3 (issue 25: the two read the rows the same way, by the file's excitation_rows
header). The skeleton is locked but for one coordinate: Eq. 9 does not depend on it. With the old
reading (linear interpolation, forced by --excitation-rows) the same replay is off by about 0.02."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import shared_data

from lbmsk.cli.main import main
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.muscle.labels import mtg_columns

SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]
LOCK = ",".join(name for name in COORDINATE_NAMES if name != "ankle_adduction_l")


def _activations(path, times=None):
    table = read_storage(path)
    values = np.stack([table.column(c) for c in mtg_columns()], axis=1)
    if times is None:
        return table.time, values
    return times, np.stack([np.interp(times, table.time, values[:, j]) for j in range(values.shape[1])], axis=1)


@pytest.fixture(scope="module")
def dynamic_so(tmp_path_factory):
    folder = shared_data("opensim_gait2392_so")
    out = tmp_path_factory.mktemp("so")
    code = main(["so", str(folder / "subject01_walk1_Kinematics.sto"), "--loads", str(folder / "foot_floor_loads.xml"),
                 "--profile", "opensim", "--source-model", str(folder / "subject01_simbody_adjusted_StaticOp.osim"),
                 *SUBJECT, "--solver", "dynamic", "-o", str(out / "so")])
    assert code == 0
    time, a = _activations(out / "so" / "activations.sto")
    row = np.concatenate([np.zeros(len(COORDINATE_NAMES)), a[0]])  # start from the solution's first activations
    write_storage(out / "initial.sto", time[:1], list(COORDINATE_NAMES) + mtg_columns(), row[None, :], name="initial state")
    return out, time, a


def _replay(out, time, *flags):
    target = out / f"replay{'_'.join(flags)}.sto"
    code = main(["simulate", "--level", "excitation", "--inputs", str(out / "so" / "excitations.sto"),
                 "--initial", str(out / "initial.sto"), *SUBJECT, "--lock", LOCK, "--method", "rk4", "--dt", "0.001",
                 "--t-end", repr(float(time[-1])), *flags, "-o", str(target)])
    assert code == 0
    return target


def test_simulate_replays_dynamic_so_excitations(dynamic_so, capsys):
    out, time, a = dynamic_so
    header = read_storage(out / "so" / "excitations.sto").header
    assert header["excitation_rows"] == "held_over_preceding_step"
    assert json.loads((out / "so" / "summary.json").read_text())["excitation_rows"] == "held_over_preceding_step"
    replay = _replay(out, time)
    said = capsys.readouterr().out
    assert "excitation rows read as held_over_preceding_step (its header's excitation_rows)" in said
    _, replayed = _activations(replay, time)
    error = np.abs(replayed - a).max()
    print(f"\nreplay of so --solver dynamic's excitations: max |a_simulate - a_so| = {error:.2e}")
    assert error < 1e-3
    old = _replay(out, time, "--excitation-rows", "linear_interpolation")
    _, replayed_old = _activations(old, time)
    old_error = np.abs(replayed_old - a).max()
    print(f"the old reading (linear interpolation): {old_error:.3f}")
    assert old_error > 1e-2
