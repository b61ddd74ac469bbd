"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/io/test_motion_io.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA as SHARED  # noqa: E402
from conftest import shared_data

from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage

GAIT2354 = SHARED / "opensim_gait2354_walk1"
GAIT2392 = SHARED / "opensim_gait2392_so"


def _real(path: Path) -> Path:
    if not path.is_file():
        shared_data(str(path.relative_to(SHARED)))  # skips, saying why
    return path


def test_real_ik_file() -> None:
    storage = read_storage(_real(GAIT2354 / "subject01_walk1_ik.mot"))
    assert storage.data.shape == (73, 23)
    assert storage.in_degrees is True
    assert storage.time[0] == pytest.approx(0.4) and storage.time[-1] == pytest.approx(1.6)
    assert storage.column_names[:3] == ("pelvis_tilt", "pelvis_list", "pelvis_rotation")
    assert "knee_angle_r" in storage.column_names


def test_real_v1_grf_file() -> None:
    storage = read_storage(_real(GAIT2354 / "subject01_walk1_grf.mot"))  # header lines end in tabs
    assert storage.data.shape == (1501, 18)
    assert storage.time[-1] == pytest.approx(2.5)
    assert storage.column_names[0] == "ground_force_vx"


def test_real_legacy_grf_file() -> None:
    storage = read_storage(_real(GAIT2392 / "subject01_walk1_grf.mot"))
    assert storage.header["datacolumns"] == "19"  # time included
    assert storage.data.shape == (9009, 18)
    assert storage.in_degrees is None
    assert storage.name == "subject01_walk1_grf.mot"
    assert storage.time[0] == 0.0 and storage.time[-1] == pytest.approx(15.0133)
    assert "right_foot_force_vy" in storage.column_names and "left_foot_torque_z" in storage.column_names
    assert 500.0 < storage.column("right_foot_force_vy").max() < 1500.0


@pytest.mark.parametrize(
    "relative",
    [
        "opensim_gait2354_walk1/opensim_id_output.sto",
        "opensim_gait2392_so/subject01_walk1_Kinematics.sto",
        "opensim_gait2392_so/opensim_so_activation.sto",
        "opensim_gait2392_so/opensim_so_force.sto",
    ],
)
def test_real_storage_files_read(relative: str) -> None:
    path = _real(SHARED / relative)
    storage = read_storage(path)
    assert storage.data.shape[0] == int(storage.header["nRows"])
    assert storage.data.shape[1] + 1 == int(storage.header["nColumns"])
    assert np.isfinite(storage.data).all()


def test_real_file_round_trips(tmp_path: Path) -> None:
    storage = read_storage(_real(GAIT2354 / "subject01_walk1_ik.mot"))
    out = tmp_path / "copy.sto"
    write_storage(out, storage.time, storage.column_names, storage.data, name=storage.name, in_degrees=True)
    again = read_storage(out)
    # OpenSim wrote at most 15 significant digits: 15-digit writing gives back the same floats.
    np.testing.assert_array_equal(again.data, storage.data)
    np.testing.assert_array_equal(again.time, storage.time)
