"""Issue 24: explicit ``--lab-axes`` that contradict a C3D file's data are refused, as the file's own
wrong POINT:X_SCREEN/Y_SCREEN already are (tests/unit/io/test_c3d.py): markers below the floor, plates
not horizontal, the vertical force not along the declared up axis. The files are written with ezc3d
by test_c3d.write_c3d (a Z-up lab walking along +y, whose true axes are 'y,z,x')."""

from __future__ import annotations

import numpy as np
import pytest

ezc3d = pytest.importorskip("ezc3d", reason="ezc3d not installed (pip install 'lbmsk[c3d]')")

from test_c3d import FLAGS, LAB_AXES, _motion, write_c3d  # noqa: E402

from lbmsk.cli.main import main  # noqa: E402
from lbmsk.errors import MarkerFileError  # noqa: E402
from lbmsk.io.c3d import read_c3d_force_plates, read_c3d_plates  # noqa: E402
from lbmsk.io.storage_reader import read_storage  # noqa: E402

PLATE_MAP = "foot_r=1;foot_l=2"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("c3d_axes")
    write_c3d(folder / "trial.c3d")
    c3d = ezc3d.c3d(str(folder / "trial.c3d"))
    points = c3d["data"]["points"]
    points[:3] = 0.0  # (0, 0, 0): every marker a gap, as older software writes one
    c3d["data"]["points"] = points
    c3d.write(str(folder / "no_markers.c3d"))
    return folder


@pytest.mark.parametrize("axes, name, words", [
    ("y,-z,-x", "trial.c3d", "puts the markers below the floor"),  # up flipped: lab -z
    ("x,y,z", "trial.c3d", "tilts force plate 1 by 90 deg"),  # a Y-up reading of a Z-up lab
    ("y,-z,-x", "no_markers.c3d", "force plate 1's force is not along the up axis"),  # up flipped, no markers to tell
])
def test_contradicting_lab_axes_refused(files, axes, name, words):
    with pytest.raises(MarkerFileError, match=words) as info:
        read_c3d_plates(files / name, axes)
    message = str(info.value)
    assert name in message and f"--lab-axes '{axes}'" in message and "--allow-lab-axes-conflict" in message
    assert "\n" not in message
    read_c3d_plates(files / name, axes, check_axes=False)  # the overrule reads it as told
    read_c3d_plates(files / name, LAB_AXES)  # the true axes pass


def test_true_axes_force_points_up(files):
    for ext in read_c3d_force_plates(files / "trial.c3d", LAB_AXES, PLATE_MAP):
        loaded = np.linalg.norm(ext.force, axis=1) > 50.0
        assert np.all(ext.force[loaded, 1] > 0)


def test_cli_refuses_and_the_overrule_is_recorded(files, tmp_path, capsys):
    motion = _motion(tmp_path)
    base = ["id", str(motion), *FLAGS, "--no-filter-loads", "--grf", str(files / "trial.c3d"), "--grf-map", PLATE_MAP,
            # the synthetic motion does not stand on the synthetic plates: those checks are not this test's
            "--allow-cop-off-foot", "--allow-grf-vs-weight"]
    capsys.readouterr()
    assert main([*base, "--lab-axes", "y,-z,-x", "-o", str(tmp_path / "bad.sto")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "trial.c3d" in err and "below the floor" in err and "--allow-lab-axes-conflict" in err
    assert not (tmp_path / "bad.sto").exists()
    good, forced = tmp_path / "good.sto", tmp_path / "forced.sto"
    assert main([*base, "--lab-axes", LAB_AXES, "-o", str(good)]) == 0
    assert main([*base, "--lab-axes", "y,-z,-x", "--allow-lab-axes-conflict", "-o", str(forced)]) == 0
    header = read_storage(forced).header
    assert header["overruled"] == "--allow-cop-off-foot --allow-grf-vs-weight --allow-lab-axes-conflict"
    # What the check prevents: the moments of the contradicting axes are not the true ones.
    assert np.abs(read_storage(forced).data - read_storage(good).data).max() > 100.0
