"""Storage/CSV reading and writing: header forms, round trips, every parser error, atomic output."""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import stat
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA as SHARED  # noqa: E402
from hypothesis import given, settings
from hypothesis import strategies as st

from lbmsk.errors import ColumnNotFoundError, LbmskError, MotionFileError
from lbmsk.io import storage_writer as motion_io
from lbmsk.io.atomic import atomic_output, atomic_write_text
from lbmsk.io.storage import Storage, file_sha256, normalise_label
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage

GAIT2354 = SHARED / "opensim_gait2354_walk1"
GAIT2392 = SHARED / "opensim_gait2392_so"


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


V1 = """Coordinates
version=1
nRows=3
nColumns=3
inDegrees=yes

Units are S.I. units (second, meters, Newtons, ...)
Angles are in degrees.

endheader
time\thip_flexion_r\tknee_angle_r
0.0\t10.5\t-3
0.01\t11.0\t-4.25
0.02\t11.5\t-5.5
"""


# ------------------------------------------------------------------------------------ header forms


def test_storage_v1(tmp_path: Path) -> None:
    storage = read_storage(_write(tmp_path / "ik.mot", V1))
    assert storage.name == "Coordinates"
    assert storage.column_names == ("hip_flexion_r", "knee_angle_r")
    assert storage.source_labels == storage.column_names
    assert storage.in_degrees is True
    np.testing.assert_array_equal(storage.time, [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(storage.data, [[10.5, -3.0], [11.0, -4.25], [11.5, -5.5]])
    assert storage.data.dtype == np.float64 and storage.data.shape == (3, 2)
    assert storage.header["version"] == "1" and storage.header["nRows"] == "3"
    assert "Angles are in degrees." in storage.comments
    assert storage.path == tmp_path / "ik.mot"


def test_legacy_simm_header(tmp_path: Path) -> None:
    text = (
        "name walk_grf.mot\ndatacolumns 3\ndatarows 2\nrange 0.000000 0.100000\nendheader\n"
        "          time\t   r_force_vy\t   l_force_vy\n"
        "    0.00000000\t  700.5\t   0.0\n    0.10000000\t  710.25\t  12.5\n"
    )
    storage = read_storage(_write(tmp_path / "walk_grf.mot", text))
    assert storage.name == "walk_grf.mot"
    assert storage.column_names == ("r_force_vy", "l_force_vy")
    assert storage.header == {"name": "walk_grf.mot", "datacolumns": "3", "datarows": "2", "range": "0.000000 0.100000"}
    assert storage.in_degrees is None
    np.testing.assert_array_equal(storage.data[:, 0], [700.5, 710.25])


def test_sto_v3_path_labels_are_normalised(tmp_path: Path) -> None:
    text = (
        "DataRate=100.000000\nDataType=double\nversion=3\nOpenSimVersion=4.4\ninDegrees=no\nendheader\n"
        "time\t/jointset/hip_r/hip_flexion_r/value\t/jointset/hip_r/hip_flexion_r/speed"
        "\t/forceset/soleus_r\t/forceset/soleus_r/activation\tplain\n"
        "0\t0.1\t1.0\t0.2\t0.3\t5\n0.01\t0.11\t1.1\t0.25\t0.35\t6\n"
    )
    storage = read_storage(_write(tmp_path / "solution.sto", text))
    assert storage.column_names == ("hip_flexion_r", "hip_flexion_r_speed", "soleus_r", "soleus_r_activation", "plain")
    assert storage.source_labels[0] == "/jointset/hip_r/hip_flexion_r/value"
    assert storage.in_degrees is False
    assert storage.header["OpenSimVersion"] == "4.4"
    assert storage.name == "solution"  # no name line in this v3 file: the file stem
    # Both the short name and the label as written find the column.
    np.testing.assert_array_equal(storage.column("/jointset/hip_r/hip_flexion_r/speed"), [1.0, 1.1])
    np.testing.assert_array_equal(storage.column("hip_flexion_r_speed"), [1.0, 1.1])


@pytest.mark.parametrize(
    ("label", "expected"),
    [
        ("/jointset/knee_r/knee_angle_r/value", "knee_angle_r"),
        ("/jointset/knee_r/knee_angle_r/speed", "knee_angle_r_speed"),
        ("/forceset/soleus_r", "soleus_r"),
        ("/forceset/soleus_r/activation", "soleus_r_activation"),
        ("knee_angle_r", "knee_angle_r"),
        ("/", "/"),
    ],
)
def test_normalise_label(label: str, expected: str) -> None:
    assert normalise_label(label) == expected


def test_csv_with_comments_and_t_column(tmp_path: Path) -> None:
    text = "# inDegrees=yes\n# recorded by hand\nT,a,b\n0,1,2\n0.5, 3 ,4\n"
    storage = read_storage(_write(tmp_path / "trial.csv", text))
    assert storage.column_names == ("a", "b")
    assert storage.in_degrees is True
    assert storage.comments == ("recorded by hand",)
    assert storage.name == "trial"
    np.testing.assert_array_equal(storage.data, [[1, 2], [3, 4]])


def test_units_from_free_text_and_override(tmp_path: Path) -> None:
    radians = V1.replace("inDegrees=yes\n", "").replace("Angles are in degrees.", "Angles are in radians.")
    path = _write(tmp_path / "rad.sto", radians)
    assert read_storage(path).in_degrees is False
    assert read_storage(path, in_degrees=False).in_degrees is False  # agrees with the text
    with pytest.raises(MotionFileError, match=r"rad.sto.*in_degrees=True contradicts.*radians"):
        read_storage(path, in_degrees=True)  # an override that contradicts the file is an error, not a 57x torque
    no_units = V1.replace("inDegrees=yes\n", "").replace("Angles are in degrees.\n", "")
    assert read_storage(_write(tmp_path / "none.sto", no_units)).in_degrees is None
    assert read_storage(_write(tmp_path / "none.sto", no_units), in_degrees=True).in_degrees is True
    # The override also lets a file with an unknown unit through.
    bad_unit = _write(tmp_path / "bad.sto", V1.replace("inDegrees=yes", "inDegrees=maybe"))
    assert read_storage(bad_unit, in_degrees=False).in_degrees is False


def test_crlf_blank_lines_and_trailing_tabs(tmp_path: Path) -> None:
    text = V1.replace("\n", "\t\r\n").replace("0.01\t11.0\t-4.25\t\r\n", "0.01\t11.0\t-4.25\t\r\n\r\n")
    storage = read_storage(_write(tmp_path / "crlf.sto", text))
    assert storage.data.shape == (3, 2)
    np.testing.assert_array_equal(storage.time, [0.0, 0.01, 0.02])


def test_column_and_index(tmp_path: Path) -> None:
    storage = read_storage(_write(tmp_path / "ik.mot", V1))
    assert storage.index("knee_angle_r") == 1
    np.testing.assert_array_equal(storage.column("knee_angle_r"), [-3.0, -4.25, -5.5])
    np.testing.assert_array_equal(storage.column("time"), storage.time)
    with pytest.raises(KeyError) as info:
        storage.column("ankle_angle_r")
    exc = info.value
    assert isinstance(exc, ColumnNotFoundError) and isinstance(exc, LbmskError)
    message = str(exc)
    assert "\n" not in message and "ik.mot" in message and "ankle_angle_r" in message
    assert not message.startswith("'")  # not KeyError's quoted form
    with pytest.raises(ColumnNotFoundError):
        storage.index("nope")


def test_large_file_matches_slow_path(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    time = np.arange(2000) / 100.0
    data = rng.normal(scale=50.0, size=(2000, 12))
    lines = ["big", "version=1", "nRows=2000", "nColumns=13", "inDegrees=no", "endheader"]
    lines.append("\t".join(["time"] + [f"c{j}" for j in range(12)]))
    lines += ["\t".join(f"{v:16.8f}" for v in (t, *row)) for t, row in zip(time, data)]
    path = _write(tmp_path / "big.sto", "\n".join(lines) + "\n")
    storage = read_storage(path)
    body = np.array([[float(cell) for cell in line.split()] for line in lines[7:]])
    np.testing.assert_array_equal(storage.data, body[:, 1:])
    np.testing.assert_array_equal(storage.time, body[:, 0])


# ------------------------------------------------------------------------------------ parser errors


def _error(path: Path) -> MotionFileError:
    with pytest.raises(MotionFileError) as info:
        read_storage(path)
    message = str(info.value)
    assert "\n" not in message
    assert path.name in message
    return info.value


def _check(exc: MotionFileError, line: int | None, column: str | None = None, fragment: str = "") -> None:
    message = str(exc)
    assert exc.line == line
    if line is not None:
        assert f"line {line}" in message
    if column is not None:
        assert exc.column == column and f"'{column}'" in message
    assert fragment.lower() in message.lower()


def test_missing_file(tmp_path: Path) -> None:
    _check(_error(tmp_path / "absent.sto"), None, fragment="not found")


def test_folder_is_not_a_file(tmp_path: Path) -> None:
    folder = tmp_path / "folder.sto"
    folder.mkdir()
    _error(folder)


def test_empty_file(tmp_path: Path) -> None:
    _check(_error(_write(tmp_path / "empty.sto", "\n\n")), None, fragment="empty")


# (file text, expected line, expected column, message fragment)
STORAGE_ERRORS = {
    "truncated_header": ("Coordinates\nversion=1\nnRows=3\n", 3, None, "truncated header"),
    "missing_endheader": ("Coordinates\nversion=1\ntime\ta\n0\t1\n0.1\t2\n", 3, None, "endheader"),
    "no_label_line": ("Coordinates\nversion=1\nendheader\n\n", 3, None, "column-label"),
    "numbers_for_labels": ("Coordinates\nendheader\n0\t1\n0.1\t2\n", 3, None, "column-label"),
    "first_column_not_time": ("x\nendheader\nframe\ta\n0\t1\n", 3, "frame", "time"),
    "wrong_cell_count": ("x\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\t1\n0.2\t1\t2\n", 5, None, "2 cells"),
    "too_many_cells": ("x\nendheader\ntime\ta\n0\t1\n0.1\t1\t7\n", 5, None, "3 cells"),
    "every_row_too_long": ("x\nendheader\ntime\ta\n0\t1\t2\n0.1\t1\t7\n", 4, None, "3 cells"),
    "non_numeric": ("x\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\t1\tabc\n", 5, "b", "non-numeric"),
    "nan": ("x\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\tnan\t2\n", 5, "a", "nan"),
    "inf": ("x\nendheader\ntime\ta\tb\n0\t1\t2\n\n0.1\t1\t-inf\n", 6, "b", "infinite"),
    "time_decreases": ("x\nendheader\ntime\ta\n0\t1\n\n0.2\t2\n0.1\t3\n", 7, "time", "increase"),
    "duplicate_column": ("x\nendheader\ntime\ta\tb\ta\n0\t1\t2\t3\n", 3, "a", "duplicate"),
    "cut_off_last_row": ("x\nversion=1\nnRows=3\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\t2", 7, None, "cut off"),
    "nrows_not_integer": ("x\nnRows=many\nendheader\ntime\ta\n0\t1\n", 2, None, "nRows=many: not an integer"),
    "empty_data": ("x\nversion=1\nendheader\ntime\ta\n\n", 4, None, "no data rows"),
    "unknown_unit": ("x\ninDegrees=maybe\nendheader\ntime\ta\n0\t1\n", 2, None, "unknown unit"),
    "unsupported_datatype": ("DataType=Vec3\nversion=3\nendheader\ntime\tm\n0\t1,2,3\n", 1, None, "DataType"),
    "v3_labels_collide": (
        "version=3\nendheader\ntime\t/jointset/a/q/value\t/other/q\n0\t1\t2\n", 3, "q", "duplicate"),
    "empty_label": ("x\nendheader\ntime\t\ta\n0\t1\t2\n", 3, None, "empty column label"),
}


@pytest.mark.parametrize("case", sorted(STORAGE_ERRORS))
def test_storage_errors(tmp_path: Path, case: str) -> None:
    text, line, column, fragment = STORAGE_ERRORS[case]
    _check(_error(_write(tmp_path / f"{case}.sto", text)), line, column, fragment)


CSV_ERRORS = {
    "no_header_row": ("# inDegrees=no\n0,1\n0.1,2\n", 2, None, "column-label"),
    "only_comments": ("# inDegrees=no\n# nothing else\n", 2, None, "column-label"),
    "first_column_not_time": ("frame,a\n0,1\n", 1, "frame", "time"),
    "wrong_cell_count": ("time,a,b\n0,1,2\n0.1,3,2\n0.2,1\n", 4, None, "2 cells"),
    "non_numeric": ("time,a,b\n0,1,2\n0.1,1,x2\n", 3, "b", "non-numeric"),
    "empty_cell": ("time,a,b\n0,1,2\n0.1,,2\n", 3, "a", "empty cell"),
    "nan": ("time,a\n0,1\n0.1,NaN\n", 3, "a", "nan"),
    "duplicate_column": ("time,a,a\n0,1,2\n", 1, "a", "duplicate"),
    "unknown_unit": ("# inDegrees=grad\ntime,a\n0,1\n", 1, None, "unknown unit"),
    "empty_data": ("time,a\n", 1, None, "no data rows"),
}


@pytest.mark.parametrize("case", sorted(CSV_ERRORS))
def test_csv_errors(tmp_path: Path, case: str) -> None:
    text, line, column, fragment = CSV_ERRORS[case]
    _check(_error(_write(tmp_path / f"{case}.csv", text)), line, column, fragment)


@pytest.mark.parametrize("text, stated", [
    ("x\nversion=1\nnRows=3\nendheader\ntime\ta\n0\t1\n0.1\t2\n", "nRows=3"),  # fewer rows than stated
    ("x\nnRows=1\nendheader\ntime\ta\n0\t1\n0.1\t2\n", "nRows=1"),  # more rows than stated
    ("name g\ndatacolumns 2\ndatarows 4\nendheader\ntime\ta\n0\t1\n0.1\t2\n", "datarows=4"),  # legacy SIMM
])
def test_row_count_disagreeing_with_header_is_read_with_a_warning(tmp_path: Path, text: str, stated: str) -> None:
    # OpenSim reads such files (several of its own examples are like that): read the rows there are.
    from lbmsk.errors import StorageFileWarning

    with pytest.warns(StorageFileWarning, match=f"{stated} but the file has 2 data rows"):
        storage = read_storage(_write(tmp_path / "count.sto", text))
    np.testing.assert_array_equal(storage.time, [0.0, 0.1])
    np.testing.assert_array_equal(storage.data[:, 0], [1.0, 2.0])


def test_repeated_time_rows_are_dropped_with_a_warning(tmp_path: Path) -> None:
    # As OpenSim's CMC/RRA results hold them: the same instant twice, values equal to ~1e-10.
    from lbmsk.errors import StorageFileWarning

    text = "x\nendheader\ntime\ta\n0\t1\n0.1\t2\n0.1\t2.5\n0.2\t3\n0.2\t3\n"
    with pytest.warns(StorageFileWarning, match=r"line 6: 2 row\(s\) repeat .*largest difference in their values 0.5"):
        storage = read_storage(_write(tmp_path / "twice.sto", text))
    np.testing.assert_array_equal(storage.time, [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(storage.data[:, 0], [1.0, 2.0, 3.0])  # the first row of each time
    with pytest.raises(MotionFileError, match="time 0.1 s is not after the previous row's 0.2 s"):  # decreasing: an error
        read_storage(_write(tmp_path / "back.sto", "x\nendheader\ntime\ta\n0\t1\n0.2\t2\n0.2\t2\n0.1\t3\n"))


# -------------------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("suffix", [".sto", ".mot", ".csv"])
@pytest.mark.parametrize("in_degrees", [True, False])
def test_round_trip(tmp_path: Path, suffix: str, in_degrees: bool) -> None:
    time = np.array([0.0, 1 / 3, 0.7, 1e3])
    data = np.array([[1.0, -0.0, 1e-300], [math.pi, 2.5e17, -7.0], [0.1, 0.2, 0.30000000000000004], [5e-324, -1e308, 3.0]])
    names = ("hip_flexion_r", "knee_angle_r", "pelvis_tx")
    header = {"lbmsk_version": "0.1.0", "source_sha256": "ab" * 32, "subject": "male 1.75 m 72.6 kg"}
    comments = ("Made by a test.", "Second note.")
    path = tmp_path / "out" / f"result{suffix}"
    write_storage(path, time, names, data, name="Results", in_degrees=in_degrees, header=header, comments=comments)
    storage = read_storage(path)
    assert storage.name == "Results"
    assert storage.column_names == names
    assert storage.in_degrees is in_degrees
    assert header.items() <= storage.header.items()
    assert storage.comments == comments
    # 15 significant digits: within 1e-14 relative (lbmsk.io.number_format), -0.0 written as 0.
    np.testing.assert_allclose(storage.time, time, rtol=1e-14, atol=0)
    np.testing.assert_allclose(storage.data, data, rtol=1e-14, atol=0)
    assert storage.data[0, 1] == 0.0 and not np.signbit(storage.data[0, 1])
    expected = [path.name, "result.json"] if suffix == ".csv" else [path.name]
    assert sorted(_leftovers(path.parent)) == sorted(expected)


def test_storage_v1_layout(tmp_path: Path) -> None:
    path = tmp_path / "id.sto"
    write_storage(path, [0.0, 0.5], ["a", "b"], [[1.0, 2.0], [3.0, 4.0]], name="ID", header={"k": "v"}, comments=["note"])
    lines = path.read_text().splitlines()
    assert lines[:8] == ["ID", "version=1", "nRows=2", "nColumns=3", "inDegrees=no", "k=v", "note", "endheader"]
    assert lines[8] == "time\ta\tb"
    assert lines[9] == "0\t1\t2"


finite = st.floats(allow_nan=False, allow_infinity=False)
identifier = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,12}", fullmatch=True).filter(lambda s: s.lower() != "time")


@st.composite
def tables(draw: st.DrawFn) -> tuple[np.ndarray, list[str], np.ndarray]:
    n_rows = draw(st.integers(1, 8))
    names = draw(st.lists(identifier, min_size=0, max_size=5, unique=True))
    times = sorted(draw(st.sets(finite, min_size=n_rows, max_size=n_rows)))
    values = draw(st.lists(finite, min_size=n_rows * len(names), max_size=n_rows * len(names)))
    return np.array(times), names, np.array(values, dtype=float).reshape(n_rows, len(names))


@settings(max_examples=150, deadline=None)
@given(table=tables(), suffix=st.sampled_from([".sto", ".mot", ".csv"]), in_degrees=st.booleans())
def test_round_trip_property(table: tuple[np.ndarray, list[str], np.ndarray], suffix: str, in_degrees: bool) -> None:
    time, names, data = table
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"table{suffix}"
        write_storage(path, time, names, data, in_degrees=in_degrees)
        storage = read_storage(path)
    assert storage.column_names == tuple(names)
    assert storage.in_degrees is in_degrees
    np.testing.assert_allclose(storage.time, time, rtol=1e-14, atol=0)
    assert (np.diff(storage.time) > 0).all()  # times that 15 digits would merge are written exactly
    assert storage.data.shape == data.shape
    np.testing.assert_allclose(storage.data, data, rtol=1e-14, atol=0)


# --------------------------------------------------------------------------------- writing failures


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"data": np.zeros((3, 3))}, "shape"),
        ({"data": np.zeros(2)}, "shape"),
        ({"time": [0.0, 0.0]}, "increase"),
        ({"time": []}, "non-empty"),
        ({"data": [[1.0, float("nan")], [0.0, 0.0]]}, "nan"),
        ({"column_names": ["a", "a"]}, "duplicate"),
        ({"column_names": ["a", "time"]}, "duplicate"),
        ({"column_names": ["a", "b c\t"]}, "column names"),
        ({"header": {"nRows": "5"}}, "set by write_storage"),
        ({"header": {"bad key": "v"}}, "header key"),
        ({"header": {"k": "two\nlines"}}, "one line"),
        ({"comments": ["x=1"]}, "header data"),
        ({"name": "two\nlines"}, "name"),
    ],
)
def test_write_rejects_bad_input_and_leaves_nothing(tmp_path: Path, kwargs: dict, fragment: str) -> None:
    arguments = {"time": [0.0, 0.1], "column_names": ["a", "b"], "data": [[1.0, 2.0], [3.0, 4.0]]}
    arguments.update(kwargs)
    path = tmp_path / "out.sto"
    with pytest.raises(MotionFileError) as info:
        write_storage(path, arguments.pop("time"), arguments.pop("column_names"), arguments.pop("data"), **arguments)
    assert "\n" not in str(info.value) and "out.sto" in str(info.value)
    assert fragment.lower() in str(info.value).lower()
    assert _leftovers(tmp_path) == []


def test_write_unknown_extension(tmp_path: Path) -> None:
    with pytest.raises(LbmskError, match="out.txt"):
        write_storage(tmp_path / "out.txt", [0.0], ["a"], [[1.0]])
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("suffix", [".sto", ".csv"])
def test_exception_mid_write_leaves_no_partial_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, suffix: str) -> None:
    path = tmp_path / f"out{suffix}"
    time, data = np.arange(5.0), np.ones((5, 2))

    real_output = motion_io.atomic_output

    class Failing:  # the header goes out, the rows do not
        def __init__(self, stream):
            self.stream, self.writes = stream, 0

        def write(self, data):
            self.writes += 1
            if self.writes > 1:
                raise RuntimeError("disk on fire")
            return self.stream.write(data)

    @contextlib.contextmanager
    def failing_output(*args, **kwargs):
        with real_output(*args, **kwargs) as stream:
            yield Failing(stream)

    monkeypatch.setattr(motion_io, "atomic_output", failing_output)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_storage(path, time, ["a", "b"], data)
    assert _leftovers(tmp_path) == []
    # An existing file is kept as it was.
    path.write_text("old")
    with pytest.raises(RuntimeError):
        write_storage(path, time, ["a", "b"], data)
    assert path.read_text() == "old"
    assert _leftovers(tmp_path) == [path.name]


def test_atomic_output(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "report.txt"
    with atomic_output(target) as stream:
        stream.write("hello\n")
        assert not target.exists()  # only visible once complete
    assert target.read_text() == "hello\n"
    with pytest.raises(ValueError, match="boom"), atomic_output(target) as stream:
        stream.write("partial")
        raise ValueError("boom")
    assert target.read_text() == "hello\n"
    assert _leftovers(target.parent) == ["report.txt"]
    atomic_write_text(target, "new\r\n")
    assert target.read_bytes() == b"new\r\n"
    with atomic_output(tmp_path / "blob.bin", "wb") as stream:
        stream.write(b"\x00\x01")
    assert (tmp_path / "blob.bin").read_bytes() == b"\x00\x01"
    with pytest.raises(ValueError), atomic_output(tmp_path / "x", "a"):
        pass


@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_atomic_output_mode_follows_umask(tmp_path: Path) -> None:
    atomic_write_text(tmp_path / "f.txt", "x")
    mode = stat.S_IMODE((tmp_path / "f.txt").stat().st_mode)
    assert mode == 0o666 & ~motion_io_umask()


def motion_io_umask() -> int:
    from lbmsk.io import atomic as atomic

    return atomic._UMASK


def test_file_sha256(tmp_path: Path) -> None:
    path = _write(tmp_path / "x.sto", V1)
    assert file_sha256(path) == hashlib.sha256(V1.encode()).hexdigest()
    with pytest.raises(MotionFileError, match="absent"):
        file_sha256(tmp_path / "absent")


def test_storage_rejects_inconsistent_shapes() -> None:
    with pytest.raises(MotionFileError):
        Storage(None, "x", ("a",), np.zeros(3), np.zeros((3, 2)))


# ------------------------------------------------------------------------------------- real files


@pytest.mark.parametrize("case", ["crlf", "trailing_tabs", "repeated_tabs", "repeated_tabs_in_labels", "spaces"])
def test_storage_separators_as_opensim_reads_them(tmp_path: Path, case: str) -> None:
    """OpenSim's Storage splits on runs of whitespace: CRLF, trailing and repeated tabs read the same numbers."""
    lines = ["x", "version=1", "nRows=2", "nColumns=3", "inDegrees=no", "endheader", "time\ta\tb", "0\t1\t2", "0.1\t3\t4"]
    if case == "crlf":
        lines = [line + "\r" for line in lines]
    elif case == "trailing_tabs":
        lines = lines[:6] + [line + "\t\t" for line in lines[6:]]
    elif case == "repeated_tabs":
        lines = lines[:7] + [line.replace("\t", "\t\t") for line in lines[7:]]
    elif case == "repeated_tabs_in_labels":  # today: empty column label in position 2
        lines = [line.replace("\t", "\t\t") for line in lines]
    elif case == "spaces":
        lines = lines[:6] + [line.replace("\t", "  ") for line in lines[6:]]
    path = tmp_path / "s.sto"
    path.write_bytes(("\n".join(lines) + "\n").encode())
    table = read_storage(path)
    assert table.column_names == ("a", "b")
    np.testing.assert_array_equal(table.time, [0.0, 0.1])
    np.testing.assert_array_equal(table.data, [[1.0, 2.0], [3.0, 4.0]])


def test_ik_motion_file_carries_the_lumbar_angles_back_to_id(tmp_path, male):
    """write_inverse_kinematics writes lumbar_* (deg) when the result has them; read_motion with the
    upper body gives them back as Motion.lumbar (rad); without them the file has the 20 columns only."""
    import dataclasses

    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.inverse_kinematics import write_inverse_kinematics

    class Result:  # what write_inverse_kinematics reads of an InverseKinematicsResult
        time = np.linspace(0.0, 0.2, 5)
        q = np.zeros((5, 20))
        marker_rms = np.full(5, 0.01)
        marker_max = np.full(5, 0.02)
        marker_error = np.full((5, 1), 0.01)
        marker_names = ("RASI",)
        bound_contacts = ()
        lumbar = np.column_stack([np.linspace(-0.3, -0.2, 5), np.full(5, 0.05), np.full(5, -0.04)])

    Result.q[:, 1] = 0.95
    write_inverse_kinematics(Result(), tmp_path / "ik.mot", None)
    stored = read_storage(tmp_path / "ik.mot")
    assert stored.column_names[-3:] == ("lumbar_extension", "lumbar_bending", "lumbar_rotation")
    np.testing.assert_allclose(stored.column("lumbar_extension"), np.degrees(Result.lumbar[:, 0]), rtol=1e-14)
    motion = read_motion(tmp_path / "ik.mot", build_model(dataclasses.replace(male, upper_body=True)))
    np.testing.assert_allclose(motion.lumbar, Result.lumbar, rtol=0, atol=1e-14)
    Result.lumbar = None
    write_inverse_kinematics(Result(), tmp_path / "ik_plain.mot", None)
    assert len(read_storage(tmp_path / "ik_plain.mot").column_names) == 20
