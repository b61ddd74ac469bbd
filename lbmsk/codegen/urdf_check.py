"""``lbmsk urdf --check``: load a written URDF in yourdfpy and MuJoCo and compare with lbmsk's model.

Needs the ``urdf`` extra (``pip install 'lbmsk[urdf]'``: yourdfpy, which pulls trimesh, and mujoco);
both are imported here only, never by the rest of lbmsk.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lbmsk import _validate
from lbmsk.errors import InputError
from lbmsk.model.coordinates import COORDINATE_NAMES
from lbmsk.model.multibody import Model

TOLERANCE = 1e-6  # kg, and N*m / kg*m^2 entries: the agreement the tests require of every consumer
INSTALL_HINT = "lbmsk urdf --check needs yourdfpy and mujoco: pip install 'lbmsk[urdf]'"


def require_checkers():
    """(yourdfpy, mujoco), or InputError (exit 2) saying how to install them; call before writing."""
    try:
        import mujoco
        import yourdfpy
    except ImportError:
        raise InputError(INSTALL_HINT) from None
    return yourdfpy, mujoco


def check_urdf(path: str | Path, model: Model, samples: int = 5, seed: int = 0) -> tuple[bool, list[str]]:
    """(ok, report lines): the file validates in yourdfpy; MuJoCo compiles it unmodified, and its total
    mass, mass matrix and gravity torques at ``samples`` random configurations equal ``model``'s
    within :data:`TOLERANCE` (joints matched by name; gravity from the file's ``<mujoco>`` element)."""

    _validate.integer(samples, "samples", 1, 10_000)
    _validate.integer(seed, "seed", 0)
    yourdfpy, mujoco = require_checkers()
    path = Path(path)
    lines, ok = [], True
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    valid = bool(robot.validate())
    ok &= valid
    lines.append(f"yourdfpy: {'valid' if valid else 'INVALID'}, {len(robot.link_map)} links, "
                 f"{len(robot.actuated_joint_names)} actuated joints")
    try:
        mj = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        return False, lines + [f"MuJoCo: refused the file: {str(exc).splitlines()[0]}"]
    data = mujoco.MjData(mj)
    mass_error = abs(float(np.sum(mj.body_mass)) - model.total_mass)
    qpos = np.array([mj.joint(name).qposadr[0] for name in COORDINATE_NAMES])
    dof = np.array([mj.joint(name).dofadr[0] for name in COORDINATE_NAMES])
    rng = np.random.default_rng(seed)
    worst_m = worst_g = 0.0
    for _ in range(samples):
        q = rng.uniform(-1.0, 1.0, model.nq)
        data.qpos[qpos], data.qvel[:] = q, 0.0
        mujoco.mj_forward(mj, data)
        full = np.zeros((mj.nv, mj.nv))
        try:
            mujoco.mj_fullM(mj, data, full)  # MuJoCo 4: (model, data, dst)
        except TypeError:
            mujoco.mj_fullM(mj, full, data.qM)  # MuJoCo 3: (model, dst, qM)
        worst_m = max(worst_m, float(np.abs(full[np.ix_(dof, dof)] - model.mass_matrix(q)).max()))
        gravity = model.rnea(q, np.zeros(model.nq), np.zeros(model.nq))
        worst_g = max(worst_g, float(np.abs(data.qfrc_bias[dof] - gravity).max()))
    agree = max(mass_error, worst_m, worst_g) <= TOLERANCE
    ok &= agree
    lines.append(f"MuJoCo {mujoco.__version__}: loads, gravity {tuple(float(g) for g in mj.opt.gravity)}, "
                 f"total mass off by {mass_error:.1e} kg, mass matrix by {worst_m:.1e}, gravity torques by "
                 f"{worst_g:.1e} N*m at {samples} random configurations ({'ok' if agree else 'MISMATCH'})")
    return ok, lines
