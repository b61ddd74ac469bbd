"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/io/test_external_loads.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA as SHARED  # noqa: E402
from conftest import shared_data

from lbmsk.errors import ExternalLoadsWarning
from lbmsk.io.external_loads import (
    default_grf_mapping,
    external_forces_from_storage,
    read_external_loads,
)
from lbmsk.io.storage_reader import read_storage

GAIT2354 = SHARED / "opensim_gait2354_walk1"
GAIT2392 = SHARED / "opensim_gait2392_so"

PREFIXES = ("ground_force_v", "ground_force_p", "ground_torque_", "1_ground_force_v", "1_ground_force_p", "1_ground_torque_")


def _real(path: Path) -> Path:
    if not path.is_file():
        shared_data(str(path.relative_to(SHARED)))  # skips, saying why
    return path


def _check_real(forces: list, n_rows: int) -> None:
    assert [f.body for f in forces] == ["foot_r", "foot_l"]
    for force in forces:
        assert force.force.shape == force.point.shape == force.torque.shape == (n_rows, 3)
        assert force.time.shape == (n_rows,)
        assert np.isfinite(force.force).all()
    assert 500.0 < forces[0].force[:, 1].max() < 1500.0
    assert 500.0 < forces[1].force[:, 1].max() < 1500.0
    assert forces[0].force[:, 1].min() > -50.0  # vertical GRF pushes up


def test_real_opensim3_external_loads() -> None:
    forces = read_external_loads(_real(GAIT2354 / "subject01_walk1_grf.xml"))
    _check_real(forces, 1501)
    assert [f.name for f in forces] == ["right", "left"]
    assert forces[1].force_identifier == "1_ground_force_v"
    storage = read_storage(GAIT2354 / "subject01_walk1_grf.mot")
    np.testing.assert_array_equal(forces[0].force[:, 1], storage.column("ground_force_vy"))
    mapped = external_forces_from_storage(storage, default_grf_mapping(storage))
    np.testing.assert_array_equal(mapped[1].torque, forces[1].torque)


def test_real_opensim4_external_loads_with_its_torque_fault() -> None:
    with pytest.warns(ExternalLoadsWarning, match="right_foot"):
        forces = read_external_loads(_real(GAIT2392 / "foot_floor_loads.xml"))
    _check_real(forces, 9009)
    right, left = forces
    assert right.torque_identifier == "left_foot_torque_"  # as written in the file, like OpenSim
    np.testing.assert_array_equal(right.torque, left.torque)
