"""The moving trunk on the shared Gait2354 walk (tests/conftest.py's shared_data(): skipped with a reason
when absent), issue 25; benchmarks/compare_opensim_trunk.py prints the full table.

- the readers: the lumbar_* columns become Motion.lumbar (rad) with the upper body; through the source
  model its torso relative to lbmsk's pelvis gives the same angles (Gait2354's pelvis and torso frames
  are aligned at zero, its back joint is Z-X-Y); without the upper body they are ignored, saying why;
- ``lbmsk id --upper-body``, plain and with ``--source-model``: the pelvis residuals against OpenSim's
  ID (opensim_id_output.sto). Measured (6 Hz, loads filtered, lbmsk's HAT): RMS/OpenSim tx 1.01, ty
  0.66, tz 1.41-1.45, tilt 1.47-1.55, list 0.88-0.90, rotation 1.01; mean tilt -19.0/-20.1 N*m vs
  OpenSim's -7.3; welded (before issue 25): tz 2.75, tilt 3.78, mean tilt -53.7. The issue's target
  (each <= 1.25x, mean tilt within 10 N*m) is missed for tz and tilt: the benchmark's README section
  gives the cause (HAT COM and lumbar joint centre vs OpenSim's torso; lbmsk's lower body). Asserted
  here: the measured level with a margin, and that the welded trunk is far worse;
- ``--trunk-inertia source`` (the source torso and its back joint): every force <= 1.25x OpenSim's and
  the lumbar extension moment's mean within 1 N*m of OpenSim's (measured 17.2 vs 17.0).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from conftest import shared_data

from lbmsk.cli.main import main
from lbmsk.dynamics.inverse import inverse_dynamics
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.model.subject import Subject

PELVIS = ("pelvis_tx_force", "pelvis_ty_force", "pelvis_tz_force", "pelvis_tilt_moment", "pelvis_list_moment",
          "pelvis_rotation_moment")
FLAGS = ["--profile", "opensim", "--upper-body", "--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]


def _model(upper_body: bool):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_model(Subject("male", 25, 1.75, 72.6, upper_body=upper_body))


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def test_readers_fill_motion_lumbar_or_say_why_not():
    folder = shared_data("opensim_gait2354_walk1")
    columns = read_storage(folder / "subject01_walk1_ik.mot")
    expected = np.radians(np.column_stack([columns.column(name) for name in LUMBAR_COORDINATE_NAMES]))
    model = _model(True)
    plain = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim")
    np.testing.assert_allclose(plain.lumbar, expected, rtol=0, atol=1e-12)
    assert plain.lumbar_origin.startswith("motion columns")
    assert np.degrees(plain.lumbar[:, 0].mean()) == pytest.approx(-19.2, abs=0.1)  # the trunk leans forward
    mapped = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim", source_model=folder / "subject01_simbody.osim")
    np.testing.assert_allclose(mapped.lumbar, expected, rtol=0, atol=1e-9)
    assert mapped.lumbar_origin.startswith("source model")
    assert not any("move no segment" in note and "lumbar" in note for note in mapped.notes)
    paper = _model(False)
    for source_model in (None, folder / "subject01_simbody.osim"):
        motion = read_motion(folder / "subject01_walk1_ik.mot", paper, profile="opensim", source_model=source_model)
        assert motion.lumbar is None
        assert any("ignored: the model has no upper body" in note for note in motion.notes), motion.notes


def _id(tmp_path, name: str, *extra: str):
    folder = shared_data("opensim_gait2354_walk1")
    out = tmp_path / f"{name}.sto"
    code = main(["id", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"),
                 *FLAGS, *[str(folder / e) if e.endswith(".osim") else e for e in extra], "-o", str(out)])
    assert code == 0
    return read_storage(out), read_storage(folder / "opensim_id_output.sto")


@pytest.mark.parametrize("extra", [(), ("--source-model", "subject01_simbody.osim")], ids=["plain", "source-model"])
def test_id_upper_body_with_lumbar_against_opensim(tmp_path, extra):
    ours, reference = _id(tmp_path, "walk", *extra)
    assert ours.header["lumbar_angles"].startswith("source model" if extra else "motion columns")
    ratio = {label: _rms(ours.column(label)) / _rms(reference.column(label)) for label in PELVIS}
    tilt_gap = float(np.mean(ours.column("pelvis_tilt_moment")) - np.mean(reference.column("pelvis_tilt_moment")))
    print("RMS / OpenSim's:", {k: round(v, 2) for k, v in ratio.items()}, "mean tilt - OpenSim's:", round(tilt_gap, 1))
    for label in ("pelvis_tx_force", "pelvis_ty_force", "pelvis_list_moment", "pelvis_rotation_moment"):
        assert ratio[label] <= 1.25, (label, ratio[label])
    assert ratio["pelvis_tz_force"] <= 1.6 and ratio["pelvis_tilt_moment"] <= 1.7, ratio  # measured 1.41-1.55
    assert abs(tilt_gap) <= 15.0  # measured -11.7 / -12.8
    extension = ours.column("lumbar_extension_moment")
    assert np.corrcoef(extension, reference.column("lumbar_extension_moment"))[0, 1] >= 0.9
    assert np.corrcoef(ours.column("lumbar_bending_moment"), reference.column("lumbar_bending_moment"))[0, 1] >= 0.9


def test_welded_trunk_is_far_worse_on_the_same_walk():
    folder = shared_data("opensim_gait2354_walk1")
    model = _model(True)
    motion = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim")
    loads = read_external_loads(folder / "subject01_walk1_grf.xml")
    moving = inverse_dynamics(model, motion, loads, 6.0, time_range=(0.4, 1.6))
    welded = inverse_dynamics(model, dataclasses.replace(motion, lumbar=None), loads, 6.0, time_range=(0.4, 1.6))
    reference = read_storage(folder / "opensim_id_output.sto")
    osim_tilt = _rms(reference.column("pelvis_tilt_moment"))
    assert _rms(welded.column("pelvis_tilt")) > 3.0 * osim_tilt  # measured 3.78x
    assert _rms(moving.column("pelvis_tilt")) < 0.5 * _rms(welded.column("pelvis_tilt"))
    assert _rms(moving.column("pelvis_tz")) < 0.6 * _rms(welded.column("pelvis_tz"))
    assert welded.lumbar_moments is None and moving.lumbar_moments.shape == (moving.time.size, 3)


def test_trunk_inertia_from_the_source_model(tmp_path):
    ours, reference = _id(tmp_path, "walk_torso", "--source-model", "subject01_simbody.osim", "--trunk-inertia", "source")
    assert "torso" in ours.header["upper_body_inertia"] and "33.068 kg" in ours.header["upper_body_inertia"]
    for label in PELVIS[:3]:
        assert _rms(ours.column(label)) <= 1.25 * _rms(reference.column(label)), label  # tz measured 0.88x
    gap = np.mean(ours.column("lumbar_extension_moment")) - np.mean(reference.column("lumbar_extension_moment"))
    assert abs(gap) <= 1.0  # measured 0.2 N*m (lbmsk's own HAT: 4.7 N*m)


def test_trunk_inertia_source_refused_without_what_it_needs(tmp_path, capsys):
    folder = shared_data("opensim_gait2354_walk1")
    base = ["id", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"),
            "--trunk-inertia", "source", "--profile", "opensim", "--sex", "male", "--age", "25", "--height", "1.75",
            "--mass", "72.6", "-o", str(tmp_path / "x.sto")]
    assert main([*base, "--upper-body"]) == 2
    assert "--trunk-inertia: source needs --source-model OSIM" in capsys.readouterr().err
    assert main([*base, "--source-model", str(folder / "subject01_simbody.osim")]) == 2
    assert "--trunk-inertia: source needs --upper-body" in capsys.readouterr().err
    assert not (tmp_path / "x.sto").exists()


def test_so_reports_the_lumbar_moments_without_optimising_them(tmp_path):
    """``so`` with the moving trunk: summary.json carries the lumbar moments (no MTG there, no reserve)."""
    import json

    folder = shared_data("opensim_gait2354_walk1")
    base = ["so", str(folder / "subject01_walk1_ik.mot"), "--loads", str(folder / "subject01_walk1_grf.xml"), *FLAGS]
    assert main([*base, "-o", str(tmp_path / "so")]) == 0
    summary = json.loads((tmp_path / "so" / "summary.json").read_text())
    lumbar = summary["lumbar_moments"]
    assert lumbar["lumbar_angles"].startswith("motion columns")
    assert lumbar["lumbar_extension"]["mean"] == pytest.approx(21.7, abs=0.5)  # as lbmsk id reports it
    assert "lumbar_extension" not in json.dumps(summary["max_reserve_Nm"])  # not an optimised DoF
    assert read_storage(tmp_path / "so" / "activations.sto").header["lumbar_angles"].startswith("motion columns")
