"""``lbmsk track`` with the upper body on the prescribed lumbar joint (issue 25), on the bundled squat
(4 intervals, 0-0.1 s, standing): a motion with lumbar columns is tracked with the trunk posed as they say, the
kinematics tables carry the angles (deg) after the 20 coordinates, lumbar_moments.sto holds the torque
the joint needs and summary.json says where the angles came from; without lumbar columns the trunk
stands neutral. (The wrench itself is checked against Pinocchio and lbmsk.dynamics.trunk in
tests/unit/codegen/test_lumbar_branch.py; here, that the files carry it consistently.) The squat's loads
were made for the upright trunk, so the flexed run balances its forward COM by moving the pelvis a
little: no closed form of the gravity moment alone holds for it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO

pytest.importorskip("casadi")

from lbmsk.cli.main import main  # noqa: E402
from lbmsk.io.storage_reader import read_storage  # noqa: E402

EXAMPLE = REPO / "data" / "examples"
LOADS = ["--loads", str(EXAMPLE / "squat_loads.xml"), "--subject", str(EXAMPLE / "subject.toml")]
SHORT = ["--start", "0.0", "--stop", "0.1", "--nodes", "4"]  # the squat stands still
FLEXION_DEG = -20.0  # lumbar_extension: the trunk leaning 20 deg forward on the pelvis


def _with_lumbar(path, out):
    """The squat .mot with lumbar_extension = -20 deg, lumbar_bending = lumbar_rotation = 0 appended."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    header = [line.replace("nColumns=21", "nColumns=24") for line in lines[:end + 1]]
    body = [lines[end + 1] + "\tlumbar_extension\tlumbar_bending\tlumbar_rotation"]
    body += [line + f"\t{FLEXION_DEG}\t0.0\t0.0" for line in lines[end + 2:] if line.strip()]
    out.write_text("\n".join(header + body) + "\n")
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("track_lumbar")
    motion = _with_lumbar(EXAMPLE / "squat.mot", folder / "squat_lumbar.mot")
    out = {}
    for name, path in (("lumbar", motion), ("neutral", EXAMPLE / "squat.mot")):
        assert main(["track", str(path), *LOADS, *SHORT, "-o", str(folder / name)]) == 0
        out[name] = folder / name
    return out


def test_outputs_carry_the_prescribed_lumbar_joint(runs):
    kin = read_storage(runs["lumbar"] / "kinematics.sto")
    assert kin.column_names[-3:] == ("lumbar_extension", "lumbar_bending", "lumbar_rotation")
    assert kin.header["lumbar_joint"].startswith("prescribed from the motion (motion columns"), kin.header
    np.testing.assert_allclose(kin.data[:, -3], FLEXION_DEG, atol=1e-9)
    ref = read_storage(runs["lumbar"] / "reference_kinematics.sto")
    np.testing.assert_allclose(ref.data[:, -3:], kin.data[:, -3:])
    moments = read_storage(runs["lumbar"] / "lumbar_moments.sto")
    assert moments.column_names[:3] == ("lumbar_extension_moment", "lumbar_bending_moment", "lumbar_rotation_moment")
    summary = json.loads((runs["lumbar"] / "summary.json").read_text())
    assert summary["lumbar"]["source"] == "motion"
    assert summary["lumbar"]["angles_deg"]["lumbar_extension"]["min"] == pytest.approx(FLEXION_DEG)
    assert summary["lumbar"]["moments_Nm"]["lumbar_extension"]["peak"] == pytest.approx(np.abs(moments.data[:, 0]).max())
    tilt = summary["residuals"]["pelvis_tilt"]
    assert {"rms", "peak", "rms_percent_body_weight_height"} <= set(tilt)
    neutral = json.loads((runs["neutral"] / "summary.json").read_text())
    assert neutral["lumbar"]["source"] == "neutral"
    assert np.all(read_storage(runs["neutral"] / "kinematics.sto").data[:, -3:] == 0.0)


def test_lumbar_moments_are_the_upper_bodys_wrench_on_the_joint_axes(runs):
    """lumbar_moments.sto's torques are the joint axes (lbmsk.model.lumbar: pelvis Z, then X turned by the
    extension, ...) dotted with the upper body's moment at the LJC in the same file; the force is about
    the upper body's weight (the squat stands still over 0-0.1 s: within 3 %, and vertical); and the
    flexed trunk needs an extensor moment (positive) larger than the neutral one."""
    from lbmsk import Subject
    from lbmsk.model.lumbar import lumbar_joint_axes
    from lbmsk.model.multibody import build_model

    model = build_model(Subject.from_toml(EXAMPLE / "subject.toml"))
    weight = model.anthropometry.upper_body.mass * float(np.linalg.norm(model.skeleton.gravity))
    flexed, neutral = (read_storage(runs[name] / "lumbar_moments.sto").data for name in ("lumbar", "neutral"))
    for table, extension in ((flexed, FLEXION_DEG), (neutral, 0.0)):
        axes = lumbar_joint_axes(np.radians([extension, 0.0, 0.0]))
        np.testing.assert_allclose(table[:, :3], table[:, 6:9] @ axes, atol=2e-6)  # files print 6+ digits
        np.testing.assert_allclose(np.linalg.norm(table[:, 3:6], axis=1), weight, rtol=0.03)
        assert np.all(table[:, 4] > 0.97 * np.linalg.norm(table[:, 3:6], axis=1))  # the pelvis holds it up
    assert flexed[:, 0].min() > 10.0 and flexed[:, 0].mean() > neutral[:, 0].mean() + 10.0
