"""TRC reader: units, gaps, lab axes, malformed rows (file and line named), the real OpenSim trials."""

from __future__ import annotations

import numpy as np
import pytest

from lbmsk.errors import MarkerFileError
from lbmsk.io.markers import read_marker_file
from lbmsk.io.trc import read_trc, write_trc
from lbmsk.model.markers import MarkerTrajectories

HEADER = ("PathFileType\t4\t(X/Y/Z)\tx.trc\n"
          "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
          "100\t100\t3\t2\t{units}\t100\t1\t3\n"
          "Frame#\tTime\tA\t\t\tB\t\t\n"
          "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n")


def _write(tmp_path, rows: list[str], units: str = "mm"):
    path = tmp_path / "x.trc"
    path.write_text(HEADER.format(units=units) + "\n".join(rows) + "\n")
    return path


def test_units_and_empty_cells(tmp_path):
    rows = ["1\t0.00\t10\t20\t30\t1\t2\t3\t", "2\t0.01\t11\t21\t31\t\t\t\t", "3\t0.02\tNaN\t22\t32\t4\t5\t6"]
    cm = read_trc(_write(tmp_path, rows, "cm"))
    assert cm.labels == ("A", "B") and cm.n_frames == 3
    np.testing.assert_allclose(cm.ground_p_markers[0], [[0.1, 0.2, 0.3], [0.01, 0.02, 0.03]])
    assert np.isnan(cm.ground_p_markers[1, 1]).all()  # empty cells
    assert np.isnan(cm.ground_p_markers[2, 0]).all()  # one NaN component: the marker is missing
    mm = read_trc(_write(tmp_path, rows, "mm"))
    np.testing.assert_allclose(mm.ground_p_markers[0, 0], [0.01, 0.02, 0.03])


def test_inconsistent_columns_name_the_line(tmp_path):
    rows = ["1\t0.00\t10\t20\t30\t1\t2\t3", "2\t0.01\t11\t21\t31\t1\t2", "3\t0.02\t1\t2\t3\t4\t5\t6"]
    with pytest.raises(MarkerFileError, match=r"x\.trc, line 8: 7 cells"):
        read_trc(_write(tmp_path, rows))
    rows[1] = "2\t0.01\t11\t21\t31\t1\t2\t3\t4\t5\t6"  # too many
    with pytest.raises(MarkerFileError, match="line 8"):
        read_trc(_write(tmp_path, rows))


def test_bad_units_and_numbers(tmp_path):
    rows = ["1\t0.00\t10\t20\t30\t1\t2\t3"]
    with pytest.raises(MarkerFileError, match="units 'inch'"):
        read_trc(_write(tmp_path, rows, "inch"))
    with pytest.raises(MarkerFileError, match=r"line 7, column 'B Y'"):
        read_trc(_write(tmp_path, ["1\t0.00\t10\t20\t30\t1\tx\t3"]))


def test_round_trip_and_lab_axes(tmp_path):
    rng = np.random.default_rng(1)
    p = rng.normal(size=(5, 3, 3))
    p[2, 1] = np.nan
    markers = MarkerTrajectories(np.arange(5) * 0.01, ("a", "b", "c"), p)
    write_trc(tmp_path / "r.trc", markers, units="mm")
    back = read_trc(tmp_path / "r.trc")
    np.testing.assert_allclose(back.ground_p_markers, p, rtol=1e-12, atol=1e-12)
    # a Z-up lab walking along +y: ground X = lab y, ground Y = lab z, ground Z = lab x
    write_trc(tmp_path / "z.trc", markers, units="m", lab_axes="y,z,x")
    raw = read_trc(tmp_path / "z.trc")  # read as if Y up: the lab components
    np.testing.assert_allclose(raw.ground_p_markers[0, 0], p[0, 0][[2, 0, 1]], rtol=1e-12)
    rotated = read_marker_file(tmp_path / "z.trc", "y,z,x")
    np.testing.assert_allclose(rotated.ground_p_markers, p, rtol=1e-12, atol=1e-12)


def test_not_a_trc(tmp_path):
    path = tmp_path / "bad.trc"
    path.write_text("time\tx\n0\t1\n")
    with pytest.raises(MarkerFileError, match="line 1"):
        read_trc(path)
    with pytest.raises(MarkerFileError, match="extension"):
        read_marker_file(tmp_path / "bad.xyz")
