"""The emitted URDF loads unmodified in MuJoCo and Pinocchio and has lbmsk's dynamics (issue 15).

Mass matrix and gravity torques at random configurations are compared with lbmsk's own model
(built in memory, not from the URDF), joints matched by name. MuJoCo's gravity comes from the
file's ``<mujoco><option>`` (its own default would be -Z).
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from conftest import REPO

from lbmsk.codegen.urdf import PLACEHOLDER_MASS, urdf_string
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.outputs.urdf import write_urdf

mujoco = pytest.importorskip("mujoco", reason="mujoco not installed (it is in the test extra)")

G = 9.80665


@pytest.fixture(scope="module", params=["lower body", "upper body"])
def emitted(request, tmp_path_factory, male):
    subject = male
    if request.param == "upper body":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            subject = dataclasses.replace(male, upper_body=True)
    model = build_model(subject)
    return model, write_urdf(model, tmp_path_factory.mktemp("urdf") / "subject.urdf")


def _configurations(model, seed: int, count: int = 10):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(-1.0, 1.0, 20)
        q[:3] = rng.uniform(-2.0, 2.0, 3)  # pelvis translations, m
        yield q, rng.uniform(-2.0, 2.0, 20)


def test_mujoco_loads_the_file_with_lbmsk_dynamics(emitted):
    model, path = emitted
    mj = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(mj)
    np.testing.assert_allclose(mj.opt.gravity, [0.0, -G, 0.0], rtol=0, atol=1e-12)
    assert mj.nq == mj.nv == 20
    assert sum(mj.body_mass) == pytest.approx(model.total_mass, abs=1e-6)
    # the compiler options kept the file's inertias: no balancing, no bounds, visuals massless
    assert not (mj.geom_contype.any() or mj.geom_conaffinity.any())
    qpos = np.array([mj.joint(name).qposadr[0] for name in COORDINATE_NAMES])
    dof = np.array([mj.joint(name).dofadr[0] for name in COORDINATE_NAMES])
    worst_m = worst_g = 0.0
    for q, v in _configurations(model, 31):
        data.qpos[qpos], data.qvel[:] = q, 0.0
        mujoco.mj_forward(mj, data)
        full = np.zeros((20, 20))
        try:
            mujoco.mj_fullM(mj, data, full)  # MuJoCo 4: (model, data, dst)
        except TypeError:
            mujoco.mj_fullM(mj, full, data.qM)  # MuJoCo 3: (model, dst, qM)
        expected_m = model.mass_matrix(q)
        worst_m = max(worst_m, np.abs(full[np.ix_(dof, dof)] - expected_m).max())
        gravity = model.rnea(q, np.zeros(20), np.zeros(20))
        worst_g = max(worst_g, np.abs(data.qfrc_bias[dof] - gravity).max())
        data.qvel[dof] = v  # Coriolis and centrifugal terms too: qfrc_bias = rnea(q, v, 0)
        mujoco.mj_forward(mj, data)
        np.testing.assert_allclose(data.qfrc_bias[dof], model.rnea(q, v, np.zeros(20)), rtol=0, atol=1e-6)
    print(f"MuJoCo vs lbmsk: max |dM| {worst_m:.1e}, max |d gravity torque| {worst_g:.1e}")
    assert worst_m < 1e-6 and worst_g < 1e-6, (worst_m, worst_g)
    assert np.abs(gravity).max() > 100  # the comparison is not between zeros


def test_pinocchio_loads_the_file_with_lbmsk_dynamics(emitted):
    model, path = emitted
    parsed = pin.buildModelFromUrdf(str(path))
    parsed.gravity = pin.Motion(np.array([0.0, -G, 0.0]), np.zeros(3))
    data = parsed.createData()
    order = np.array([COORDINATE_NAMES.index(parsed.names[j]) for j in range(1, parsed.njoints)])
    assert sum(i.mass for i in parsed.inertias) == pytest.approx(model.total_mass, abs=1e-6)
    for q, v in _configurations(model, 32):
        full = pin.crba(parsed, data, q[order])
        full = np.triu(full) + np.triu(full, 1).T
        np.testing.assert_allclose(full, model.mass_matrix(q)[np.ix_(order, order)], rtol=0, atol=1e-6)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(parsed, data, q[order]),
                                   model.rnea(q, np.zeros(20), np.zeros(20))[order], rtol=0, atol=1e-6)


def test_placeholder_inertias_change_no_dynamics(male):
    """Against the file with the placeholders removed (links without <inertial>, as before):
    below 1e-9 everywhere."""
    model = build_model(male)
    text = urdf_string(model)
    root = ET.fromstring(text)
    stripped = 0
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if float(inertial.find("mass").get("value")) == PLACEHOLDER_MASS:
            link.remove(inertial)
            stripped += 1
    assert stripped == len(root.findall("link")) - len(model.anthropometry.segments)
    with_, without = (pin.buildModelFromXML(t) for t in (text, ET.tostring(root, encoding="unicode")))
    for m in (with_, without):
        m.gravity = pin.Motion(np.array([0.0, -G, 0.0]), np.zeros(3))
    d1, d2 = with_.createData(), without.createData()
    for q, _ in _configurations(model, 33):
        np.testing.assert_allclose(pin.crba(with_, d1, q), pin.crba(without, d2, q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(with_, d1, q),
                                   pin.computeGeneralizedGravity(without, d2, q), rtol=0, atol=1e-9)


def test_visual_shapes_are_sized_from_the_segments(male):
    model = build_model(male)
    root = ET.fromstring(urdf_string(model))
    links = {link.get("name"): link for link in root.findall("link")}
    segments = model.anthropometry.segments
    for name in ("thigh_r", "leg_l"):
        cylinder = links[name].find("visual/geometry/cylinder")
        assert float(cylinder.get("length")) == pytest.approx(segments[name].length, rel=1e-15)
        origin = [float(x) for x in links[name].find("visual/origin").get("xyz").split()]
        assert origin == pytest.approx([0.0, -segments[name].length / 2, 0.0])
    foot = links["foot_r"].find("visual/geometry/box")
    heel_to_toe = float(foot.get("size").split()[0])
    marks = {landmark.name: landmark.position for landmark in model.skeleton.landmarks}
    assert heel_to_toe == pytest.approx(marks["r_TTII"][0] - marks["r_CAL"][0])
    assert all(links[name].find("visual") is not None for name in segments)
    assert root.find("mujoco/compiler").get("inertiafromgeom") == "false"


def test_urdf_check_command(tmp_path, capsys, monkeypatch):
    from lbmsk.cli.main import main

    flags = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "80"]
    out = tmp_path / "s.urdf"
    assert main(["urdf", *flags, "-o", str(out), "--check"]) == 0
    report = capsys.readouterr().out
    assert "yourdfpy: valid" in report and "MuJoCo" in report and "(ok)" in report
    monkeypatch.setitem(sys.modules, "mujoco", None)  # the urdf extra not installed: exit 2, nothing written
    missing = tmp_path / "t.urdf"
    assert main(["urdf", *flags, "-o", str(missing), "--check"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "lbmsk[urdf]" in err and not missing.exists()


def test_the_core_never_imports_the_urdf_or_c3d_extras():
    code = ("import json, sys; import lbmsk, lbmsk.cli.main, lbmsk.codegen.urdf, lbmsk.io.external_loads, lbmsk.io.c3d; "
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & {'yourdfpy', 'trimesh', 'mujoco', 'ezc3d'})))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
