"""Strength report of one subject: peak torques, isometric and isokinetic curves (the paper's
Figs. 8-11), from the MTG parameters of :mod:`lbmsk.muscle.parameters`.

Files written by :func:`lbmsk.outputs.strength.write_strength_report` (plain CSV, one header line, SI units, angles in rad
unless the column says deg; every file is written atomically):

``peak_torques.csv`` -- one row per MTG (14 coordinates x 2 directions, right limb then left):
    coordinate        joint coordinate (e.g. knee_angle_r)
    dof               DoF code (HFE HAA HIER KFE ADPF AEI AAA)
    side              r or l
    direction         + or - (the MTG's torque sign, decision 8)
    direction_name    Table 4's name of the direction (e.g. Extension)
    tau0_Nm           τ0 of Eq. 6, N·m, signed (> 0 for +, < 0 for -)
    regression_Nm     |τ0| of the linear part of Eq. 6 (β1 + β2 s + β3 age + β4 h + β5 m), N·m
    side_factor       1 - μ/2 + μ d (1.045 dominant, 0.955 other, 1 unknown dominance)
    activity_factor   1 + ς w
    temperature_factor  1 without a skin temperature, else Eq. 6's factor (1.300 at 30 degC)
    provenance        paper / estimate / user, of τ0
  tau0_Nm = ± regression_Nm x side_factor x activity_factor x temperature_factor, unless τ0 itself
  was overridden (provenance user).

``isometric.csv`` -- long format, per coordinate (both sides), direction and angle over the ROM
  θmax-..θmax+ at ω = 0 and full activation of that direction's MTG:
    coordinate, direction, angle_rad, angle_deg,
    active_Nm   C± = τθ±(θ) τ0± (signed), N·m
    passive_Nm  τp(θ, 0) of Eq. 5 (the same for both directions), N·m
    total_Nm    active_Nm + passive_Nm, N·m

``isokinetic.csv`` -- long format, per coordinate (both sides) and direction, joint angular
  velocity from -|ωmax| to +|ωmax| of that MTG's row, at the MTG's optimum angle (the argmax of
  τθ within the ROM), full activation, active part only:
    coordinate, direction, omega_rad_s, omega_deg_s,
    torque_Nm   C± = τω±(ω) τθ±(θopt) τ0± (signed), N·m
  For the "+" MTG positive ω is concentric; for the "-" MTG negative ω is. omega_deg_s is the
  figures' unit (as lbmsk dynamometer's).

``isometric.png``, ``isokinetic.png`` -- one panel per DoF, both directions, the right limb (the
  left limb dashed when it differs), the subject in the title.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lbmsk import _validate
from lbmsk.model.coordinates import BY_NAME, JOINT_NAMES
from lbmsk.model.subject import Subject
from lbmsk.muscle.parameters import DIRECTIONS, MTGParameters, mtg_parameters
from lbmsk.muscle.torques import capacities, optimum_angle, passive_torque
from lbmsk.resources import read_table

PEAK_COLUMNS = ("coordinate", "dof", "side", "direction", "direction_name", "tau0_Nm", "regression_Nm",
                "side_factor", "activity_factor", "temperature_factor", "provenance")
ISOMETRIC_COLUMNS = ("coordinate", "direction", "angle_rad", "angle_deg", "active_Nm", "passive_Nm", "total_Nm")
ISOKINETIC_COLUMNS = ("coordinate", "direction", "omega_rad_s", "omega_deg_s", "torque_Nm")
FILES = ("peak_torques.csv", "isometric.csv", "isokinetic.csv", "isometric.png", "isokinetic.png")


@dataclass(frozen=True)
class Table:
    """A table as named columns of equal length (numpy arrays or lists)."""

    columns: tuple[str, ...]
    data: Mapping[str, Sequence[Any]]

    def __len__(self) -> int:
        return len(self.data[self.columns[0]])

    def to_csv(self) -> str:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        cells = [[_cell(v) for v in self.data[c]] for c in self.columns]
        writer.writerows(zip(*cells))
        return buffer.getvalue()


def _cell(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return format(float(value), ".10g")
    return str(value)


@dataclass(frozen=True)
class StrengthCurves:
    """The three tables of the strength report, and the parameters they come from."""

    params: MTGParameters
    peak_torques: Table
    isometric: Table
    isokinetic: Table


def _direction_names() -> dict[tuple[str, str], str]:
    return {(r["dof"], r["direction_sign"].strip()): r["direction_name"] for r in read_table("joints.csv")}


MAX_POINTS = 100_000  # per curve: 28 curves x 2 tables x 1e5 rows is already a 10 MB CSV


def strength_curves(subject: Subject, n_points: int = 91, params: MTGParameters | None = None,
                    overrides: Mapping[str, Any] | None = None) -> StrengthCurves:
    """Peak torques and the isometric (vs angle) and isokinetic (vs velocity) curves at full
    activation, ``n_points`` per curve, both sides; ``params`` defaults to ``mtg_parameters(subject,
    overrides)``. See the module docstring for the columns."""
    n_points = _validate.integer(n_points, "n_points", 2, MAX_POINTS)
    p = params if params is not None else mtg_parameters(subject, overrides)
    names = _direction_names()

    peak: dict[str, list[Any]] = {c: [] for c in PEAK_COLUMNS}
    for j, name in enumerate(JOINT_NAMES):
        coord = BY_NAME[name]
        for i, direction in enumerate(DIRECTIONS):
            for column, value in (("coordinate", name), ("dof", coord.dof), ("side", coord.side), ("direction", direction),
                                  ("direction_name", names[(coord.dof, direction)]), ("tau0_Nm", p.tau0[i, j]),
                                  ("regression_Nm", p.tau0_regression[i, j]), ("side_factor", p.side_factor[i, j]),
                                  ("activity_factor", p.activity_factor[i, j]),
                                  ("temperature_factor", p.temperature_factor[i, j]),
                                  ("provenance", p.provenance_of("tau0", name, direction))):
                peak[column].append(value)

    # Isometric: every coordinate's ROM sampled at once, (n, 14); no loop over frames.
    s = np.linspace(0.0, 1.0, n_points)[:, None]
    theta = p.theta_min + (p.theta_max - p.theta_min) * s
    active = capacities(p, theta, np.zeros_like(theta))  # (2, n, 14)
    passive = passive_torque(p, theta, np.zeros_like(theta))  # (n, 14)
    iso: dict[str, list[Any]] = {c: [] for c in ISOMETRIC_COLUMNS}
    for j, name in enumerate(JOINT_NAMES):
        for i, direction in enumerate(DIRECTIONS):
            iso["coordinate"] += [name] * n_points
            iso["direction"] += [direction] * n_points
            iso["angle_rad"] += list(theta[:, j])
            iso["angle_deg"] += list(np.degrees(theta[:, j]))
            iso["active_Nm"] += list(active[i, :, j])
            iso["passive_Nm"] += list(passive[:, j])
            iso["total_Nm"] += list(active[i, :, j] + passive[:, j])

    # Isokinetic: per direction, ω from -|ωmax| to +|ωmax| at that MTG's optimum angle.
    theta_opt = optimum_angle(p)  # (2, 14)
    u = np.linspace(-1.0, 1.0, n_points)[:, None]
    kin: dict[str, list[Any]] = {c: [] for c in ISOKINETIC_COLUMNS}
    torque = []
    for i in range(2):
        omega = u * p.omega_max[i]
        torque.append((omega, capacities(p, np.broadcast_to(theta_opt[i], omega.shape), omega)[i]))
    for j, name in enumerate(JOINT_NAMES):
        for i, direction in enumerate(DIRECTIONS):
            omega, cap = torque[i]
            kin["coordinate"] += [name] * n_points
            kin["direction"] += [direction] * n_points
            kin["omega_rad_s"] += list(omega[:, j])
            kin["omega_deg_s"] += list(np.degrees(omega[:, j]))
            kin["torque_Nm"] += list(cap[:, j])

    return StrengthCurves(p, Table(PEAK_COLUMNS, peak), Table(ISOMETRIC_COLUMNS, iso), Table(ISOKINETIC_COLUMNS, kin))


__all__ = ["FILES", "ISOKINETIC_COLUMNS", "ISOMETRIC_COLUMNS", "PEAK_COLUMNS", "StrengthCurves", "Table",
           "strength_curves"]
