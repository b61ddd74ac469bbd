"""TRC reader: units, gaps, lab axes, malformed rows (file and line named), the real OpenSim trials."""

from __future__ import annotations

import numpy as np
import pytest

from lbmsk.errors import MarkerFileError, StorageFileWarning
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
    with pytest.raises(MarkerFileError, match="Units 'inch'"):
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


# -- tolerance as OpenSim's TRCFileAdapter (issue 23) -------------------------------------------

ROWS = ["1\t0.00\t10\t20\t30\t1\t2\t3", "2\t0.01\t11\t21\t31\t4\t5\t6", "3\t0.02\t12\t22\t32\t7\t8\t9"]
EXPECTED = np.array([[[10, 20, 30], [1, 2, 3]], [[11, 21, 31], [4, 5, 6]], [[12, 22, 32], [7, 8, 9]]]) * 1e-3


def _read_text(tmp_path, text: str, **kwargs):
    path = tmp_path / "t.trc"
    path.write_bytes(text.encode())
    return read_trc(path, **kwargs)


@pytest.mark.parametrize("case", ["line3_repeated_tabs", "header_spaces", "crlf", "trailing_tabs", "data_spaces",
                                  "data_repeated_tabs", "label_line_without_trailing_tabs"])
def test_tolerated_layouts_read_the_same_numbers(tmp_path, case):
    text = HEADER.format(units="mm") + "\n".join(ROWS) + "\n"
    lines = text.split("\n")
    if case == "line3_repeated_tabs":  # today: units '3' are not mm, cm or m
        lines[2] = lines[2].replace("\t", "\t\t")
    elif case == "header_spaces":
        lines[1], lines[2] = lines[1].replace("\t", "   "), lines[2].replace("\t", " ")
    elif case == "crlf":
        lines = [line + "\r" for line in lines]
    elif case == "trailing_tabs":
        lines = [line + "\t" if line else line for line in lines]
    elif case == "data_spaces":
        lines[6:9] = [" ".join(row.split("\t")) for row in ROWS]
    elif case == "data_repeated_tabs":
        lines[6:9] = ["\t\t".join(row.split("\t")) for row in ROWS]
    elif case == "label_line_without_trailing_tabs":
        lines[3] = "Frame#\tTime\tA\t\t\tB"
    markers = _read_text(tmp_path, "\n".join(lines))
    assert markers.labels == ("A", "B")
    np.testing.assert_allclose(markers.ground_p_markers, EXPECTED, rtol=1e-12)


def test_header_counts_that_disagree_warn_and_read(tmp_path):
    lines = (HEADER.format(units="mm") + "\n".join(ROWS) + "\n").split("\n")
    lines[2] = lines[2].replace("100\t100\t3\t2", "100\t100\t7\t2")
    with pytest.warns(StorageFileWarning, match="NumFrames is 7 but the file holds 3 frames"):
        markers = _read_text(tmp_path, "\n".join(lines))
    assert markers.n_frames == 3
    lines[2] = lines[2].replace("100\t100\t7\t2", "100\t100\t3\t2")
    lines[3] = "Frame#\tTime\tA"  # the last marker's name is missing
    with pytest.warns(StorageFileWarning, match="NumMarkers is 2 but line 4 names 1 markers.*Marker2"):
        markers = _read_text(tmp_path, "\n".join(lines))
    assert markers.labels == ("A", "Marker2")
    np.testing.assert_allclose(markers.ground_p_markers, EXPECTED, rtol=1e-12)


@pytest.mark.filterwarnings("ignore::lbmsk.errors.StorageFileWarning")  # the shifted NumFrames
def test_unit_refusals_name_the_cause_and_real_options(tmp_path):
    with pytest.raises(MarkerFileError, match=r"line 3, column 'Units': Units 'inch' is not mm, cm or m "
                       r"\(give the units with --marker-units"):
        _read_text(tmp_path, HEADER.format(units="inch") + "\n".join(ROWS) + "\n")
    # a value missing from line 3 shifts the others: the message says so
    text = HEADER.format(units="mm").replace("100\t100\t3\t2\tmm", "100\t3\t2\tmm") + "\n".join(ROWS) + "\n"
    with pytest.raises(MarkerFileError, match="line 3 holds 7 values for line 2's 8 keys"):
        _read_text(tmp_path, text)
    assert _read_text(tmp_path, text, units="mm").n_frames == 3  # the override (--marker-units) reads it
    with pytest.raises(MarkerFileError, match="units 'yd' given are not mm, cm or m"):
        _read_text(tmp_path, text, units="yd")
