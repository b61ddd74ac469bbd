"""ExternalLoads XML, GRF mappings and body-name translation."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA as SHARED  # noqa: E402

from lbmsk.errors import ExternalLoadsError, ExternalLoadsWarning, MotionFileError
from lbmsk.io.external_loads import (
    default_grf_mapping,
    external_forces_from_storage,
    model_body,
    parse_grf_map,
    read_external_loads,
)
from lbmsk.io.storage import Storage
from lbmsk.io.storage_writer import write_storage

GAIT2354 = SHARED / "opensim_gait2354_walk1"
GAIT2392 = SHARED / "opensim_gait2392_so"

PREFIXES = ("ground_force_v", "ground_force_p", "ground_torque_", "1_ground_force_v", "1_ground_force_p", "1_ground_torque_")


def _grf_file(path: Path, prefixes: tuple[str, ...] = PREFIXES, n_rows: int = 4) -> tuple[Path, list[str], np.ndarray]:
    names = [f"{prefix}{axis}" for prefix in prefixes for axis in "xyz"]
    data = np.arange(n_rows * len(names), dtype=float).reshape(n_rows, len(names))
    write_storage(path, np.arange(n_rows) * 0.01, names, data, name=path.name, in_degrees=True)
    return path, names, data


def _force_xml(name: str, body: str, force: str, point: str, torque: str, extra: str = "", v4: bool = True) -> str:
    enabled = "<appliesForce>true</appliesForce>" if v4 else "<isDisabled> false </isDisabled>"
    return f"""
      <ExternalForce name="{name}">
        {enabled}
        <applied_to_body> {body} </applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>{force}</force_identifier>
        <point_identifier>{point}</point_identifier>
        <torque_identifier>{torque}</torque_identifier>
        {extra}
      </ExternalForce>"""


def _loads_xml(path: Path, forces: str, datafile: str = "grf.mot", version: str = "40000") -> Path:
    text = f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="{version}">
  <ExternalLoads name="loads">
    <defaults>
      <ExternalForce name="default"><applied_to_body>nowhere</applied_to_body></ExternalForce>
    </defaults>
    <objects>{forces}
    </objects>
    <groups />
    <datafile> {datafile} </datafile>
  </ExternalLoads>
</OpenSimDocument>
"""
    path.write_text(text, encoding="utf-8")
    return path


def _both_feet(v4: bool = True) -> str:
    return _force_xml("right", "calcn_r", "ground_force_v", "ground_force_p", "ground_torque_", v4=v4) + _force_xml(
        "left", "calcn_l", "1_ground_force_v", "1_ground_force_p", "1_ground_torque_", v4=v4
    )


def _one_line(exc: Exception, *fragments: str) -> str:
    message = str(exc)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


# ---------------------------------------------------------------------------------------- crafted XML


@pytest.mark.parametrize("v4", [True, False])
def test_reads_both_forces(tmp_path: Path, v4: bool) -> None:
    _, names, data = _grf_file(tmp_path / "grf.mot")
    forces = read_external_loads(_loads_xml(tmp_path / "loads.xml", _both_feet(v4), version="40000" if v4 else "20302"))
    assert [(f.name, f.body) for f in forces] == [("right", "foot_r"), ("left", "foot_l")]
    right, left = forces
    np.testing.assert_array_equal(right.time, np.arange(4) * 0.01)
    np.testing.assert_array_equal(right.force, data[:, 0:3])
    np.testing.assert_array_equal(right.point, data[:, 3:6])
    np.testing.assert_array_equal(right.torque, data[:, 6:9])
    np.testing.assert_array_equal(left.force, data[:, names.index("1_ground_force_vx"):][:, :3])
    assert right.force.shape == (4, 3)
    assert (right.force_identifier, right.point_identifier, right.torque_identifier) == (
        "ground_force_v", "ground_force_p", "ground_torque_")


def test_disabled_forces_are_skipped(tmp_path: Path) -> None:
    _grf_file(tmp_path / "grf.mot")
    forces = _force_xml("off4", "calcn_r", "ground_force_v", "", "").replace("<appliesForce>true", "<appliesForce>false")
    forces += _force_xml("off3", "calcn_r", "ground_force_v", "", "", v4=False).replace("false </isDisabled>", "true </isDisabled>")
    forces += _force_xml("on", "calcn_l", "1_ground_force_v", "", "")
    result = read_external_loads(_loads_xml(tmp_path / "loads.xml", forces))
    assert [f.name for f in result] == ["on"]
    assert result[0].point is None and result[0].torque is None
    assert result[0].point_identifier is None and result[0].torque_identifier is None


def test_datafile_resolution(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "setup").mkdir()
    (tmp_path / "data").mkdir()
    _grf_file(tmp_path / "data" / "grf.mot")
    xml = _loads_xml(tmp_path / "setup" / "loads.xml", _both_feet(), datafile="../data/grf.mot")
    monkeypatch.chdir(tmp_path / "data")  # relative to the XML, not to the working folder
    assert len(read_external_loads(xml)) == 2
    # An explicit data file overrides <datafile>.
    _, _, other = _grf_file(tmp_path / "other.mot", n_rows=6)
    forces = read_external_loads(xml, datafile=tmp_path / "other.mot")
    np.testing.assert_array_equal(forces[0].force, other[:, :3])


def test_windows_separators_in_datafile(tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    _grf_file(tmp_path / "data" / "grf.mot")
    assert len(read_external_loads(_loads_xml(tmp_path / "loads.xml", _both_feet(), datafile="data\\grf.mot"))) == 2


def test_missing_columns_are_named(tmp_path: Path) -> None:
    _grf_file(tmp_path / "grf.mot", prefixes=PREFIXES[:2])
    xml = _loads_xml(tmp_path / "loads.xml", _both_feet())
    with pytest.raises(ExternalLoadsError) as info:
        read_external_loads(xml)
    _one_line(info.value, "loads.xml", "ExternalForce 'right'", "ground_torque_x", "ground_torque_y", "ground_torque_z")


@pytest.mark.parametrize(
    ("forces", "fragments"),
    [
        (_force_xml("r", "humerus_r", "ground_force_v", "", ""), ("ExternalForce 'r'", "humerus_r")),
        (_force_xml("r", "calcn_r", "ground_force_v", "", "").replace(
            "<force_expressed_in_body>ground", "<force_expressed_in_body>calcn_r"),
         ("ExternalForce 'r'", "force_expressed_in_body", "calcn_r")),
        (_force_xml("r", "calcn_r", "ground_force_v", "ground_force_p", "").replace(
            "<point_expressed_in_body>ground", "<point_expressed_in_body>tibia_r"),
         ("ExternalForce 'r'", "point_expressed_in_body", "tibia_r")),
        (_force_xml("r", "calcn_r", "ground_force_v", "", "").replace("<appliesForce>true", "<appliesForce>maybe"),
         ("ExternalForce 'r'", "appliesForce", "maybe")),
        (_force_xml("r", "calcn_r", "", "ground_force_p", ""), ("ExternalForce 'r'", "neither a force nor a torque")),
        ("", ("no <ExternalForce>",)),
    ],
)
def test_bad_forces(tmp_path: Path, forces: str, fragments: tuple[str, ...]) -> None:
    _grf_file(tmp_path / "grf.mot")
    with pytest.raises(ExternalLoadsError) as info:
        read_external_loads(_loads_xml(tmp_path / "loads.xml", forces))
    _one_line(info.value, "loads.xml", *fragments)


def test_point_frame_ignored_without_point(tmp_path: Path) -> None:
    _grf_file(tmp_path / "grf.mot")
    forces = _force_xml("r", "calcn_r", "ground_force_v", "", "ground_torque_").replace(
        "<point_expressed_in_body>ground", "<point_expressed_in_body>calcn_r")
    (force,) = read_external_loads(_loads_xml(tmp_path / "loads.xml", forces))
    assert force.point is None and force.torque is not None


def test_torque_only_force_is_zero(tmp_path: Path) -> None:
    _grf_file(tmp_path / "grf.mot")
    (force,) = read_external_loads(_loads_xml(tmp_path / "loads.xml", _force_xml("m", "calcn_r", "", "", "ground_torque_")))
    np.testing.assert_array_equal(force.force, np.zeros((4, 3)))
    assert force.force_identifier is None


def test_malformed_and_missing_xml(tmp_path: Path) -> None:
    bad = tmp_path / "broken.xml"
    bad.write_text("<OpenSimDocument><ExternalLoads>\n<objects>\n</ExternalLoads>")
    with pytest.raises(ExternalLoadsError) as info:
        read_external_loads(bad)
    _one_line(info.value, "broken.xml", "malformed XML")
    with pytest.raises(ExternalLoadsError) as info:
        read_external_loads(tmp_path / "absent.xml")
    _one_line(info.value, "absent.xml", "not found")
    other = tmp_path / "model.xml"
    other.write_text("<OpenSimDocument><Model/></OpenSimDocument>")
    with pytest.raises(ExternalLoadsError) as info:
        read_external_loads(other)
    _one_line(info.value, "model.xml", "ExternalLoads")


def test_missing_datafile(tmp_path: Path) -> None:
    with pytest.raises(ExternalLoadsError) as info:
        read_external_loads(_loads_xml(tmp_path / "loads.xml", _both_feet(), datafile="Unassigned"))
    _one_line(info.value, "loads.xml", "datafile")
    with pytest.raises(MotionFileError) as info:
        read_external_loads(_loads_xml(tmp_path / "loads.xml", _both_feet(), datafile="nowhere.mot"))
    _one_line(info.value, "nowhere.mot", "not found")


def test_side_mismatch_warns(tmp_path: Path) -> None:
    prefixes = ("right_foot_force_v", "right_foot_force_p", "left_foot_torque_")
    _, _, data = _grf_file(tmp_path / "grf.mot", prefixes=prefixes)
    xml = _loads_xml(tmp_path / "loads.xml", _force_xml("right_foot", "calcn_r", *prefixes))
    with pytest.warns(ExternalLoadsWarning, match="left_foot_torque_"):
        (force,) = read_external_loads(xml)
    np.testing.assert_array_equal(force.torque, data[:, 6:9])  # read as written


def test_matching_sides_do_not_warn(tmp_path: Path) -> None:
    _grf_file(tmp_path / "grf.mot")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_external_loads(_loads_xml(tmp_path / "loads.xml", _both_feet()))


# ------------------------------------------------------------------------------------ body names


@pytest.mark.parametrize(
    ("opensim", "ours"),
    [("calcn_r", "foot_r"), ("calcn_l", "foot_l"), ("foot_r", "foot_r"), ("talus_l", "foot_l"), ("toes_r", "foot_r"),
     ("tibia_r", "leg_r"), ("femur_l", "thigh_l"), ("pelvis", "pelvis"), (" calcn_r ", "foot_r"),
     ("humerus_r", None), ("calcn", None), ("calcn_x", None), ("torso", None)],
)
def test_model_body(opensim: str, ours: str | None) -> None:
    assert model_body(opensim) == ours


# --------------------------------------------------------------------------------------- mappings


def _storage(prefixes: tuple[str, ...]) -> Storage:
    names = tuple(f"{prefix}{axis}" for prefix in prefixes for axis in "xyz")
    data = np.arange(2 * len(names), dtype=float).reshape(2, len(names))
    return Storage(Path("grf.mot"), "grf", names, np.array([0.0, 0.1]), data)


def test_external_forces_from_storage() -> None:
    storage = _storage(PREFIXES)
    forces = external_forces_from_storage(
        storage, {"foot_r": ("ground_force_v", "ground_force_p", "ground_torque_"), "calcn_l": ("1_ground_force_v", None, None)}
    )
    assert [(f.name, f.body) for f in forces] == [("foot_r", "foot_r"), ("foot_l", "foot_l")]
    np.testing.assert_array_equal(forces[0].torque, storage.data[:, 6:9])
    assert forces[1].point is None and forces[1].torque is None
    np.testing.assert_array_equal(forces[1].force, storage.data[:, 9:12])


def test_external_forces_from_storage_errors() -> None:
    storage = _storage(PREFIXES[:1])
    with pytest.raises(ExternalLoadsError) as info:
        external_forces_from_storage(storage, {"foot_r": ("ground_force_v", "ground_force_p", None)})
    _one_line(info.value, "grf.mot", "ground_force_px", "ground_force_pz")
    with pytest.raises(ExternalLoadsError) as info:
        external_forces_from_storage(storage, {"hand_r": ("ground_force_v",)})
    _one_line(info.value, "grf.mot", "hand_r")
    with pytest.raises(ExternalLoadsError):
        external_forces_from_storage(storage, {"foot_r": ()})


def test_parse_grf_map() -> None:
    text = "foot_r=ground_force_v,ground_force_p,ground_torque_;foot_l=1_ground_force_v,1_ground_force_p,1_ground_torque_"
    assert parse_grf_map(text) == {
        "foot_r": ("ground_force_v", "ground_force_p", "ground_torque_"),
        "foot_l": ("1_ground_force_v", "1_ground_force_p", "1_ground_torque_"),
    }
    assert parse_grf_map(" calcn_r = f_v , , t_ ; ") == {"foot_r": ("f_v", None, "t_")}
    assert parse_grf_map("foot_l=f_v") == {"foot_l": ("f_v", None, None)}


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "empty"),
        ("foot_r", "BODY=FORCE"),
        ("=a,b,c", "BODY=FORCE"),
        ("foot_r=", "BODY=FORCE"),
        ("foot_r=,p,t", "force"),
        ("foot_r=a,b,c,d", "1 to 3"),
        ("foot_r=a b", "spaces"),
        ("hand_r=a,b,c", "hand_r"),
        ("foot_r=a;calcn_r=b", "twice"),
        ("foot_r=a;;foot_l=b", "BODY=FORCE"),
    ],
)
def test_parse_grf_map_errors(text: str, fragment: str) -> None:
    with pytest.raises(ExternalLoadsError) as info:
        parse_grf_map(text)
    _one_line(info.value, fragment)


@pytest.mark.parametrize(
    ("prefixes", "expected"),
    [
        (PREFIXES, {"foot_r": PREFIXES[:3], "foot_l": PREFIXES[3:]}),
        (("right_foot_force_v", "right_foot_force_p", "left_foot_force_v", "left_foot_torque_"),
         {"foot_r": ("right_foot_force_v", "right_foot_force_p", None), "foot_l": ("left_foot_force_v", None, "left_foot_torque_")}),
        (("ground_force_r_v", "ground_force_r_p", "ground_torque_r_"),
         {"foot_r": ("ground_force_r_v", "ground_force_r_p", "ground_torque_r_")}),
    ],
)
def test_default_grf_mapping(prefixes: tuple[str, ...], expected: dict) -> None:
    assert default_grf_mapping(_storage(prefixes)) == expected


def test_default_grf_mapping_lists_columns_when_unknown() -> None:
    with pytest.raises(ExternalLoadsError) as info:
        default_grf_mapping(_storage(("fp1_force_", "fp1_cop_")))
    _one_line(info.value, "grf.mot", "fp1_force_x", "fp1_cop_z")


# ------------------------------------------------------------------------------------- real files
