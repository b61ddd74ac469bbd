"""``lbmsk view``: the page of the bundled squat, track and ik output folders (their subject, forces,
markers and reference found from the headers), and the refusals (one line, exit 2): a user's file,
an output that is an input, a folder with no lbmsk motion, a missing viewer extra."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from _cli_probe import refused
from conftest import REPO

from lbmsk.cli.main import main
from lbmsk.examples import EXAMPLE_SUBJECT
from lbmsk.io.output_paths import written_by_lbmsk
from lbmsk.io.result_origin import SUBJECT_KEY, subject_sha256
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATE_NAMES, COORDINATES
from lbmsk.report import viewer_html

EXAMPLES = REPO / "data" / "examples"
SQUAT = ["view", EXAMPLES / "squat.mot", EXAMPLES / "subject.toml", "--loads", EXAMPLES / "squat_loads.xml"]


def scene_of(page: Path) -> dict:
    text = page.read_text(encoding="utf-8")
    return json.loads(re.search(r'<script type="application/json" id="lbmsk-scene">(.*?)</script>', text, re.S)[1])


def test_squat_page(tmp_path, capsys):
    out = tmp_path / "squat.html"
    assert main([str(a) for a in [*SQUAT, "-o", out]]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}: 201 frames" in printed
    assert written_by_lbmsk(out)  # an lbmsk page: a re-run may replace it
    head = out.read_text(encoding="utf-8")[:3000]
    assert "motion_sha256=" in head and "loads_sha256=" in head and "subject_sha256=" in head  # the provenance record
    document = scene_of(out)
    paths = {node["path"].rsplit("/", 1)[0] for node in document["nodes"]}
    assert {"/meshcat/lbmsk/body", "/meshcat/lbmsk/forces/0"} <= paths
    assert any(node["path"].endswith("/body/upper_body") for node in document["nodes"])  # the example has the upper body
    assert main([str(a) for a in [*SQUAT, "-o", out]]) == 0  # its own page is replaced


def test_refusals(tmp_path, capsys):
    user = tmp_path / "mine.html"
    user.write_text("<html>my notes</html>", encoding="utf-8")
    refused(capsys, [*SQUAT, "-o", user], str(user), "not written by lbmsk")
    assert user.read_text(encoding="utf-8") == "<html>my notes</html>"
    refused(capsys, [*SQUAT, "--reference", user, "-o", user], "reference input")
    refused(capsys, [*SQUAT, "-o", tmp_path / "x.png"], "must end in .html")
    refused(capsys, ["view", tmp_path / "absent.mot", EXAMPLES / "subject.toml", "-o", tmp_path / "a.html"], "absent.mot", "no such file")
    refused(capsys, ["view", tmp_path, "-o", tmp_path / "a.html"], "MOTION", "no lbmsk track output")
    refused(capsys, ["view", EXAMPLES / "squat.mot", "-o", tmp_path / "a.html"], "SUBJECT", "records no subject")
    refused(capsys, [*SQUAT[:2], "--grf-map", "foot_r=a,b,c", "-o", tmp_path / "a.html"], "--grf-map", "needs --grf")
    assert not (tmp_path / "a.html").exists()


def test_missing_extra_says_how_to_install(tmp_path, capsys, monkeypatch):
    real = viewer_html.importlib.util.find_spec
    monkeypatch.setattr(viewer_html.importlib.util, "find_spec", lambda name, *a: None if name == "meshcat" else real(name, *a))
    refused(capsys, [*SQUAT, "-o", tmp_path / "squat.html"], "pip install 'lbmsk[view]'")
    assert not (tmp_path / "squat.html").exists()


def _degrees(q: np.ndarray) -> np.ndarray:
    out = q.copy()
    out[:, [not c.translational for c in COORDINATES]] = np.degrees(out[:, [not c.translational for c in COORDINATES]])
    return out


def test_track_folder(tmp_path, capsys):
    """A track output folder: kinematics.sto is the motion, reference_kinematics.sto the reference,
    the header's subject description the subject and its loads_file the ground reactions."""
    storage = read_storage(EXAMPLES / "squat.mot")
    assert storage.in_degrees  # the example motion is in degrees, translations in m
    q = storage.data[:, [storage.index(name) for name in COORDINATE_NAMES]]
    q[:, [not c.translational for c in COORDINATES]] = np.radians(q[:, [not c.translational for c in COORDINATES]])
    folder = tmp_path / "squat_track"
    header = {"lbmsk_version": "test", "subject": EXAMPLE_SUBJECT.describe(), SUBJECT_KEY: subject_sha256(EXAMPLE_SUBJECT),
              "loads_file": str(EXAMPLES / "squat_loads.xml"), "profile": "none"}
    folder.mkdir()
    write_storage(folder / "kinematics.sto", storage.time, COORDINATE_NAMES, _degrees(q), name="lbmsk track kinematics",
                  in_degrees=True, header=header)
    shifted = q.copy()
    shifted[:, 0] += 0.1  # the reference 10 cm ahead
    write_storage(folder / "reference_kinematics.sto", storage.time, COORDINATE_NAMES, _degrees(shifted),
                  name="lbmsk track reference_kinematics", in_degrees=True, header=header)
    out = tmp_path / "track.html"
    assert main(["view", str(folder), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "reference reference_kinematics.sto" in printed and "subject 'male, 24 yr, 1.8 m" in printed
    assert "ground reactions squat_loads.xml (from the header)" in printed
    document = scene_of(out)
    body = {n["path"]: n for n in document["nodes"]}
    tracked, reference = body["/meshcat/lbmsk/body/pelvis"], body["/meshcat/lbmsk/reference/pelvis"]
    assert np.allclose(np.array(reference["position"][0::3]) - np.array(tracked["position"][0::3]), 0.1, atol=2e-4)
    # a header subject that does not give back its fields' hash is refused, naming the file
    header[SUBJECT_KEY] = "0" * 64
    write_storage(folder / "kinematics.sto", storage.time, COORDINATE_NAMES, _degrees(q), name="lbmsk track kinematics",
                  in_degrees=True, header=header)
    refused(capsys, ["view", folder, "-o", out], "kinematics.sto", "give the subject file")
    assert main(["view", str(folder), str(EXAMPLES / "subject.toml"), "-o", str(out)]) == 0  # SUBJECT given: used


def test_ik_folder(tmp_path, capsys):
    """An ik output folder: the motion whose header names the marker file and the subject marker
    file; the subject marker file gives the subject and the model markers."""
    # deferred for start-up: lbmsk.model.multibody 238 ms
    from lbmsk.model.multibody import build_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(EXAMPLE_SUBJECT)
    storage = read_storage(EXAMPLES / "squat.mot")
    time = storage.time[::10]
    q = storage.data[::10][:, [storage.index(name) for name in COORDINATE_NAMES]]
    rotational = [not c.translational for c in COORDINATES]
    q_rad = q.copy()
    q_rad[:, rotational] = np.radians(q[:, rotational])  # the example motion is in degrees
    heel = next(lm for lm in model.skeleton.landmarks if lm.name == "r_CAL").position
    markers = tmp_path / "squat.trc"
    positions = np.stack([model.frame_position("r_CAL", qk) for qk in q_rad])
    lines = ["PathFileType\t4\t(X/Y/Z)\tsquat.trc", "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"10\t10\t{time.size}\t1\tm\t10\t1\t{time.size}", "Frame#\tTime\tR.Heel\t\t", "\t\tX1\tY1\tZ1", ""]
    lines += [f"{k + 1}\t{t:.4f}\t" + "\t".join(f"{v:.6f}" for v in p) for k, (t, p) in enumerate(zip(time, positions))]
    markers.write_text("\n".join(lines) + "\n", encoding="utf-8")
    subject_markers = tmp_path / "subject_markers.toml"
    subject_markers.write_text("# lbmsk_version=test\n\n" + EXAMPLE_SUBJECT.to_toml() + "\n[markers.\"R.Heel\"]\nlandmark = \"r_CAL\"\n"
                               f"segment = \"foot_r\"\nposition = [{heel[0]:.6f}, {heel[1]:.6f}, {heel[2]:.6f}]\n", encoding="utf-8")
    folder = tmp_path / "ik"
    folder.mkdir()
    write_storage(folder / "squat_ik.mot", time, COORDINATE_NAMES, q, name="lbmsk_ik", in_degrees=True,
                  header={"lbmsk_version": "test", "markers_file": str(markers), "subject_markers_file": str(subject_markers)})
    out = tmp_path / "ik.html"
    assert main(["view", str(folder), "-o", str(out)]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert "markers squat.trc (from the header)" in printed and "model markers: 1 of 1 placed by subject_markers.toml" in printed
    assert "subject of subject_markers.toml (from the header)" in printed
    nodes = {n["path"]: n for n in scene_of(out)["nodes"]}
    measured, model_marker = nodes["/meshcat/lbmsk/markers/0"], nodes["/meshcat/lbmsk/model_markers/0"]
    # the measured heel was made at the model's heel: the two coincide (to the file's 1e-6 m and the page's 1e-4 m)
    assert np.abs(np.array(measured["position"]) - np.array(model_marker["position"])).max() < 2e-4
    assert measured["label"] == "R.Heel"


@pytest.mark.parametrize("flag", ["--help"])
def test_help_is_true(flag, capsys):
    with pytest.raises(SystemExit):
        main(["view", flag])
    text = capsys.readouterr().out
    for option in ("--loads", "--grf", "--markers", "--reference", "--marker-map", "SUBJECT", "lbmsk[view]"):
        assert option in text


def test_plot_report_embeds_the_view(tmp_path, capsys, monkeypatch):
    """lbmsk plot's report.html carries the trial's 3D view (the motion its ID header records, on the
    subject it describes) in an iframe; without the view extra it says so and keeps the figures."""
    table = tmp_path / "squat_id.sto"
    assert main(["id", str(EXAMPLES / "squat.mot"), "--loads", str(EXAMPLES / "squat_loads.xml"), "--subject",
                 str(EXAMPLES / "subject.toml"), "-o", str(table)]) == 0
    assert main(["plot", str(table), "-o", str(tmp_path / "plots")]) == 0
    page = (tmp_path / "plots" / "report.html").read_text(encoding="utf-8")
    assert page.count("<iframe") == 1 and "lbmsk-scene" in page and "MeshCat" in page
    real = viewer_html.importlib.util.find_spec
    monkeypatch.setattr(viewer_html.importlib.util, "find_spec", lambda name, *a: None if name == "meshcat" else real(name, *a))
    capsys.readouterr()
    assert main(["plot", str(table), "-o", str(tmp_path / "plots")]) == 0
    assert "no 3D view: the 3D viewer needs meshcat" in capsys.readouterr().out
    page = (tmp_path / "plots" / "report.html").read_text(encoding="utf-8")
    assert "<iframe" not in page and "moments.png" in page
