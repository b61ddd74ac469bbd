"""C3D markers and force plates (issue 14): files written here with ezc3d from known loads, read back.

The expected loads are turned into plate channels in this file with the plate equations written
out independently (ground -> lab -> plate frame, moment about the transducer origin, the inverse
calibration matrix for type 4), so the reader is checked against the loads it must recover; the
real file (ezc3d's MIT-licensed Qualisys.c3d) is checked against ezc3d's own force-plate module.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ezc3d = pytest.importorskip("ezc3d", reason="ezc3d not installed (pip install 'lbmsk[c3d]')")

from conftest import REPO  # noqa: E402

from lbmsk.cli.main import main  # noqa: E402
from lbmsk.errors import InputError, MarkerFileError  # noqa: E402
from lbmsk.io.c3d import read_c3d_force_plates, read_c3d_markers, read_c3d_plates  # noqa: E402
from lbmsk.io.external_loads import external_loads_from_files  # noqa: E402

DATA = REPO / "tests" / "data"
# A Z-up lab walking along +y: ground X = lab y, ground Y (up) = lab z, ground Z = lab x.
LAB_AXES = "y,z,x"
GROUND_R_LAB = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
POINT_RATE, RATIO, N_FRAMES = 100.0, 10, 50
N_ANALOG = N_FRAMES * RATIO
ANALOG_TIME = np.arange(N_ANALOG) / (POINT_RATE * RATIO)
CAL = np.eye(6) + 0.08 * np.random.default_rng(4).standard_normal((6, 6))


def _plate(centre_lab, x_axis_lab, half=(0.3, 0.2), origin=(0.002, -0.001, 0.040)):
    """Lab corners (4, 3) m in the C3D corner order, and the plate's axes as columns."""
    px = np.asarray(x_axis_lab, dtype=float)
    pz = np.array([0.0, 0.0, -1.0])  # the plate's z points down, into the plate
    py = np.cross(pz, px)
    c, (a, b) = np.asarray(centre_lab, dtype=float), half
    corners = np.array([c + a * px + b * py, c - a * px + b * py, c - a * px - b * py, c + a * px - b * py])
    return corners, np.column_stack([px, py, pz]), np.asarray(origin)


PLATES = [_plate((0.3, 0.5, 0.0), (0.0, 1.0, 0.0)), _plate((0.3, 1.2, 0.0), (1.0, 0.0, 0.0), origin=(-0.001, 0.0, 0.035))]


def _known_loads(k: int):
    """Ground-frame force N, COP m and free moment N*m (n, 3) of plate k; zero outside contact."""
    t = ANALOG_TIME
    start, stop = (0.05, 0.30) if k == 0 else (0.20, 0.45)
    on = (t >= start) & (t < stop)
    s = np.where(on, np.sin(np.pi * (t - start) / (stop - start)), 0.0)
    force = np.column_stack([60 * s * (1 - 2 * (t - start) / (stop - start)), 100 + 650 * s, (-1) ** k * 30 * s]) * on[:, None]
    centre_ground = GROUND_R_LAB @ PLATES[k][0].mean(axis=0)
    cop = np.tile(centre_ground, (t.size, 1))
    cop[:, 0] += on * (-0.12 + 0.24 * (t - start) / (stop - start))  # heel to toe along ground X
    cop[:, 2] += on * 0.03 * (-1) ** k
    free = np.zeros_like(force)
    free[:, 1] = on * 4.0 * s  # about the vertical
    return force, cop, free, on


def _channels(k: int, plate_type: int) -> np.ndarray:
    """(6, n) analog channels of plate k: Fx Fy Fz N, Mx My Mz N*mm about the transducer origin."""
    corners, lab_R_plate, origin = PLATES[k]
    force, cop, free, _ = _known_loads(k)
    to_plate = lab_R_plate.T @ GROUND_R_LAB.T  # ground -> lab -> plate
    f_p = force @ to_plate.T
    r_p = (cop - GROUND_R_LAB @ corners.mean(axis=0)) @ to_plate.T  # COP from the surface centre
    m_centre = np.cross(r_p, f_p) + free @ to_plate.T
    m_origin = m_centre - np.cross(origin, f_p)
    out = np.hstack([f_p, 1000.0 * m_origin])
    if plate_type == 4:
        out = out @ np.linalg.inv(CAL).T
    return out.T


def _markers_lab():
    """(m, n, 3) lab positions in m of five markers; the feet stand over the plates in contact."""
    t = np.arange(N_FRAMES) / POINT_RATE
    ground = {}
    for k, (heel, toe) in enumerate((("RHEE", "RTOE"), ("LHEE", "LTOE"))):
        centre = GROUND_R_LAB @ PLATES[k][0].mean(axis=0)
        ground[heel] = centre + np.array([-0.08, 0.05, 0.0]) + 0 * t[:, None]
        ground[toe] = centre + np.array([0.10, 0.03, 0.0]) + 0 * t[:, None]
    ground["LASI"] = np.column_stack([0.3 + t, 0.95 + 0 * t, -0.12 + 0 * t])
    labels = list(ground)
    return labels, np.stack([ground[label] @ GROUND_R_LAB for label in labels]), np.stack([ground[label] for label in labels])


def _int_parameter(c3d, group: str, name: str, values) -> None:
    """An integer parameter (ezc3d's add_parameter stores integers as floats, which its force-plate
    module refuses); column-major like every C3D array."""
    array = np.asarray(values, dtype=int)
    parameter = ezc3d.ezc3d.Parameter(name, "")
    parameter.set(ezc3d.ezc3d.VecInt([int(v) for v in array.reshape(-1, order="F")]), ezc3d.ezc3d.VecUInt(list(array.shape)))
    c3d._storage["parameters"].add_parameter(group, parameter)


def write_c3d(path: Path, *, types=(2, 4), screen=("+Y", "+Z"), plates=True, units="mm", markers=True) -> None:
    c3d = ezc3d.c3d()
    scale = {"mm": 1000.0, "m": 1.0}[units]
    c3d["parameters"]["POINT"]["RATE"]["value"] = [POINT_RATE]
    labels, lab, _ = _markers_lab()
    points = np.ones((4, len(labels), N_FRAMES))
    points[:3] = np.transpose(lab, (2, 0, 1)) * scale
    points[:3, labels.index("LASI"), 7] = np.nan  # a gap
    if markers:
        c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
        c3d["data"]["points"] = points
    c3d.add_parameter("POINT", "UNITS", [units])
    if screen is not None:
        c3d.add_parameter("POINT", "X_SCREEN", [screen[0]])
        c3d.add_parameter("POINT", "Y_SCREEN", [screen[1]])
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [POINT_RATE * RATIO]
    if plates:
        channels = np.vstack([_channels(k, plate_type) for k, plate_type in enumerate(types)])
        units_of = [u for plate_type in types for u in (("N",) * 3 + (("Nmm",) * 3 if plate_type == 2 else ("V",) * 3))]
        c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(f"ch{i + 1}" for i in range(channels.shape[0]))
        c3d["parameters"]["ANALOG"]["UNITS"]["value"] = tuple(units_of)
        c3d["data"]["analogs"] = channels[None]
        _int_parameter(c3d, "FORCE_PLATFORM", "USED", [len(types)])
        _int_parameter(c3d, "FORCE_PLATFORM", "TYPE", list(types))
        corners = np.stack([PLATES[k][0].T * scale for k in range(len(types))], axis=2)  # (3, 4, plates)
        c3d.add_parameter("FORCE_PLATFORM", "CORNERS", corners)
        c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.column_stack([PLATES[k][2] * scale for k in range(len(types))]))
        _int_parameter(c3d, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 6 * len(types) + 1).reshape(len(types), 6).T)
        c3d.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", np.stack([CAL if t == 4 else np.eye(6) for t in types], axis=2))
    else:
        c3d["parameters"]["ANALOG"]["LABELS"]["value"] = ("emg",)
        c3d["data"]["analogs"] = np.zeros((1, 1, N_ANALOG))
    c3d.write(str(path))


@pytest.fixture(scope="module")
def c3d_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("c3d") / "trial.c3d"
    write_c3d(path)
    return path


def test_force_plates_type_2_and_4_read_back_to_the_known_loads(c3d_file):
    forces = read_c3d_force_plates(c3d_file, LAB_AXES, {"foot_r": 1, "foot_l": 2})
    assert [(f.body, f.name) for f in forces] == [("foot_r", "plate1_foot_r"), ("foot_l", "plate2_foot_l")]
    for k, ext in enumerate(forces):
        force, cop, free, on = _known_loads(k)
        contact = on & (force[:, 1] >= 20.0)
        np.testing.assert_allclose(ext.time, ANALOG_TIME, atol=1e-12)
        np.testing.assert_allclose(ext.force[contact], force[contact], atol=2e-3)
        np.testing.assert_allclose(ext.point[contact], cop[contact], atol=1e-5)
        np.testing.assert_allclose(ext.torque[contact], free[contact], atol=2e-3)
        assert not ext.force[~contact].any() and not ext.torque[~contact].any()
        np.testing.assert_allclose(ext.point[~contact], np.tile(GROUND_R_LAB @ PLATES[k][0].mean(axis=0), ((~contact).sum(), 1)))


def test_type_4_calibration_matrix_matters_and_agrees_with_ezc3d(c3d_file, tmp_path):
    plates = read_c3d_plates(c3d_file, np.eye(3), check_axes=False)  # lab frame (not ground: the check would refuse it)
    reference = ezc3d.c3d(str(c3d_file), extract_forceplat_data=True)["data"]["platform"]
    for plate, ref in zip(plates, reference):
        k = plate.contact
        np.testing.assert_allclose(plate.force[k], ref["force"].T[k], atol=1e-9)
        np.testing.assert_allclose(plate.cop[k], ref["center_of_pressure"].T[k] / 1000, atol=1e-9)
        np.testing.assert_allclose(plate.free_moment[k], ref["Tz"].T[k] / 1000, atol=1e-9)
    raw = tmp_path / "raw.c3d"
    c3d = ezc3d.c3d(str(c3d_file))
    c3d["parameters"]["FORCE_PLATFORM"]["TYPE"]["value"] = [2, 2]  # raw type-4 channels read as type 2
    c3d.write(str(raw))
    assert np.abs(read_c3d_plates(raw, np.eye(3), check_axes=False)[1].force - plates[1].force).max() > 10.0


def test_plates_assigned_to_feet_by_their_markers(c3d_file):
    auto = read_c3d_force_plates(c3d_file, LAB_AXES)
    mapped = read_c3d_force_plates(c3d_file, LAB_AXES, "foot_r=1;foot_l=2")
    assert [f.body for f in auto] == ["foot_r", "foot_l"]
    for a, b in zip(auto, mapped):
        np.testing.assert_array_equal(a.force, b.force)
    both = external_loads_from_files(grf=c3d_file, grf_map="foot_l=1,2", lab_axes=LAB_AXES)
    assert [f.body for f in both] == ["foot_l", "foot_l"]


def test_markers_in_ground_with_gaps_and_header_convention(c3d_file, tmp_path):
    labels, _, ground = _markers_lab()
    markers = read_c3d_markers(c3d_file, LAB_AXES)
    assert markers.labels == tuple(labels)
    np.testing.assert_allclose(markers.time, np.arange(N_FRAMES) / POINT_RATE)
    expected = np.transpose(ground, (1, 0, 2)).copy()
    expected[7, labels.index("LASI")] = np.nan
    np.testing.assert_allclose(markers.ground_p_markers, expected, atol=1e-6)
    assert np.isnan(markers.residual[7, labels.index("LASI")]) and markers.residual[0, 0] >= 0
    by_screen = read_c3d_markers(c3d_file)  # X_SCREEN +Y, Y_SCREEN +Z: the same axes as 'y,z,x'
    np.testing.assert_array_equal(by_screen.ground_p_markers, markers.ground_p_markers)
    metres = tmp_path / "m.c3d"
    write_c3d(metres, units="m")
    np.testing.assert_allclose(read_c3d_markers(metres, LAB_AXES).ground_p_markers, expected, atol=1e-6)
    with pytest.raises(InputError, match="RKNE"):
        markers.marker("RKNE")


@pytest.mark.parametrize("screen, words", [(None, "X_SCREEN/Y_SCREEN"), (("+Y", "-Z"), "below the floor"),
                                           (("+Z", "+Z"), "same axis")])
def test_lab_axes_never_guessed(tmp_path, screen, words):
    path = tmp_path / "t.c3d"
    write_c3d(path, screen=screen)
    for read in (read_c3d_markers, read_c3d_plates):
        with pytest.raises(MarkerFileError, match=words) as info:
            read(path)
        assert "--lab-axes" in str(info.value) and "\n" not in str(info.value)


def test_no_force_plates_asked_for_forces(tmp_path, capsys):
    path = tmp_path / "markers_only.c3d"
    write_c3d(path, plates=False)
    with pytest.raises(MarkerFileError, match="no force plates"):
        read_c3d_force_plates(path, LAB_AXES)
    motion = _motion(tmp_path)
    out = tmp_path / "id.sto"
    assert main(["id", str(motion), *FLAGS, "--grf", str(path), "--lab-axes", LAB_AXES, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "markers_only.c3d" in err and "no force plates" in err
    assert not out.exists()


FLAGS = ["--sex", "female", "--age", "22", "--height", "1.65", "--mass", "60", "--missing", "zero", "--lowpass", "0"]


def _motion(tmp_path: Path) -> Path:
    t = np.arange(N_FRAMES) / POINT_RATE
    rows = "\n".join(f"{ti:.2f}\t{10 * np.sin(6 * ti):.6f}\t{20 * ti:.6f}" for ti in t)
    path = tmp_path / "motion.mot"
    path.write_text(f"motion\nversion=1\nnRows={N_FRAMES}\nnColumns=3\ninDegrees=yes\nendheader\n"
                    f"time\thip_flexion_r\tknee_angle_r\n{rows}\n")
    return path


def test_id_takes_the_c3d_plates_like_a_grf_file(c3d_file, tmp_path):
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.io.storage_writer import write_storage

    columns, data = [], []
    for k, prefix in enumerate(("", "1_")):
        force, cop, free, _ = _known_loads(k)
        contact = force[:, 1] >= 20.0
        force, free = force * contact[:, None], free * contact[:, None]
        centre = GROUND_R_LAB @ PLATES[k][0].mean(axis=0)
        cop = np.where(contact[:, None], cop, centre)
        for name, values in ((f"{prefix}ground_force_v", force), (f"{prefix}ground_force_p", cop), (f"{prefix}ground_torque_", free)):
            columns += [f"{name}{axis}" for axis in "xyz"]
            data.append(values)
    grf = tmp_path / "grf.mot"
    write_storage(grf, ANALOG_TIME, columns, np.hstack(data))
    motion = _motion(tmp_path)
    outputs = {}
    for name, extra in (("mot", ["--grf", str(grf)]), ("c3d", ["--grf", str(c3d_file), "--lab-axes", LAB_AXES])):
        outputs[name] = tmp_path / f"id_{name}.sto"
        # the synthetic motion does not stand on the synthetic plates (issue 24's check of that is not this test's)
        assert main(["id", str(motion), *FLAGS, "--no-filter-loads", "--allow-cop-off-foot", "--allow-grf-vs-weight", *extra,
                     "-o", str(outputs[name])]) == 0
    a, b = (read_storage(outputs[name]) for name in ("mot", "c3d"))
    assert a.column_names == b.column_names
    np.testing.assert_allclose(b.data, a.data, atol=1e-3)
    assert np.abs(a.data).max() > 100  # the loads are there


# ------------------------------------------------------------------------------- a real file

QUALISYS = DATA / "c3d" / "Qualisys.c3d"


def test_real_qualisys_file():
    """ezc3d's Qualisys.c3d (MIT licence, tests/data/c3d/README.md): two type 2 plates, Z-up lab
    walking along +x whose header's screen axes (Y_SCREEN -Z) contradict its markers."""
    with pytest.raises(MarkerFileError, match="below the floor"):
        read_c3d_markers(QUALISYS)
    axes = "x,z,-y"
    plates = read_c3d_plates(QUALISYS, np.eye(3), check_axes=False)
    reference = ezc3d.c3d(str(QUALISYS), extract_forceplat_data=True)["data"]["platform"]
    for plate, ref in zip(plates, reference):  # ezc3d's own force-plate module, in the lab frame
        k = plate.contact
        np.testing.assert_allclose(plate.force[k], ref["force"].T[k], atol=1e-6)
        np.testing.assert_allclose(plate.cop[k], ref["center_of_pressure"].T[k] / 1000, atol=1e-9)
        np.testing.assert_allclose(plate.free_moment[k], ref["Tz"].T[k] / 1000, atol=1e-9)
    forces = read_c3d_force_plates(QUALISYS, axes)
    markers = read_c3d_markers(QUALISYS, axes)
    assert {f.name for f in forces} == {"plate1_foot_l", "plate2_foot_r"}
    for ext in forces:
        vertical = ext.force[:, 1]
        assert 700 < vertical.max() < 900 and vertical.min() >= 0
        plate = next(p for p in read_c3d_plates(QUALISYS, axes) if f"plate{p.number}_" in ext.name)
        low, high = plate.corners.min(axis=0), plate.corners.max(axis=0)
        loaded = vertical > 100
        assert ((ext.point[loaded][:, [0, 2]] >= low[[0, 2]] - 1e-9) & (ext.point[loaded][:, [0, 2]] <= high[[0, 2]] + 1e-9)).all()
        # the heel marker of the assigned foot is over the plate at the first loaded marker frame
        heel = markers.marker("L_FCC" if ext.body == "foot_l" else "R_FCC")
        frame = np.searchsorted(markers.time, ext.time[np.argmax(loaded)])
        assert (heel[frame, [0, 2]] >= low[[0, 2]]).all() and (heel[frame, [0, 2]] <= high[[0, 2]]).all()


def test_one_plate_stepped_on_by_both_feet_is_split(tmp_path):
    """Plate 1 loaded twice (0.05-0.30 s and 0.35-0.45 s); the right foot stands on it the first
    time, the left foot the second: the automatic assignment gives each foot its own contact."""
    from lbmsk.io.force_plates import PlateLoads, assign_by_markers

    t = ANALOG_TIME
    force = np.zeros((t.size, 3))
    first, second = (t >= 0.05) & (t < 0.30), (t >= 0.35) & (t < 0.45)
    force[first | second, 1] = 500.0
    centre = np.array([0.5, 0.0, 0.3])
    plate = PlateLoads(1, 2, t, force, np.tile(centre, (t.size, 1)), np.zeros_like(force), force[:, 1] >= 20,
                       np.zeros((4, 3)), centre)
    marker_time = np.arange(N_FRAMES) / POINT_RATE
    on_plate = np.tile(centre, (N_FRAMES, 1))
    away = on_plate + [0.0, 0.0, 0.6]
    right = np.where((marker_time < 0.32)[:, None], on_plate, away)
    left = np.where((marker_time < 0.32)[:, None], away, on_plate)
    assignment = assign_by_markers([plate], marker_time, {"foot_r": right, "foot_l": left}, "test")
    assert sorted(assignment.values()) == ["foot_l", "foot_r"]
    for (number, start, stop), body in assignment.items():
        assert body == ("foot_r" if t[start] < 0.3 else "foot_l")
    nobody = {"foot_r": away, "foot_l": away}
    with pytest.raises(MarkerFileError, match="no foot within"):
        assign_by_markers([plate], marker_time, nobody, "test")


def test_lab_axes_only_for_lab_files(c3d_file, tmp_path, capsys):
    out = tmp_path / "id.sto"
    assert main(["id", str(_motion(tmp_path)), *FLAGS, "--lab-axes", LAB_AXES, "-o", str(out)]) == 2
    assert "--lab-axes" in capsys.readouterr().err and not out.exists()
    assert main(["id", str(_motion(tmp_path)), *FLAGS, "--grf", str(c3d_file), "--lab-axes", "x,y",
                 "-o", str(out)]) == 2
    assert "x,y" in capsys.readouterr().err and not out.exists()
    assert main(["id", str(_motion(tmp_path)), *FLAGS, "--grf", str(c3d_file), "--lab-axes", LAB_AXES,
                 "--grf-map", "foot_r=7", "-o", str(out)]) == 2
    assert "plate 7" in capsys.readouterr().err and not out.exists()
