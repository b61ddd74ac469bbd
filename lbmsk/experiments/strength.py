"""Strength report of one subject: peak torques, isometric and isokinetic curves (the paper's
Figs. 8-11), from the MTG parameters of :mod:`lbmsk.muscle.parameters`.

Files written by :func:`write_strength_report` (plain CSV, one header line, SI units, angles in rad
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
    coordinate, direction, omega_rad_s,
    torque_Nm   C± = τω±(ω) τθ±(θopt) τ0± (signed), N·m
  For the "+" MTG positive ω is concentric; for the "-" MTG negative ω is.

``isometric.png``, ``isokinetic.png`` -- one panel per DoF, both directions, the right limb (the
  left limb dashed when it differs), the subject in the title.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.io.atomic import atomic_output, atomic_write_text
from lbmsk.model.coordinates import BY_NAME, JOINT_NAMES
from lbmsk.muscle.parameters import DIRECTIONS, DOF_CODES, mtg_parameters, MTGParameters
from lbmsk.muscle.torques import capacities, optimum_angle, passive_torque
from lbmsk.resources import read_table
from lbmsk.model.subject import Subject

PEAK_COLUMNS = ("coordinate", "dof", "side", "direction", "direction_name", "tau0_Nm", "regression_Nm",
                "side_factor", "activity_factor", "temperature_factor", "provenance")
ISOMETRIC_COLUMNS = ("coordinate", "direction", "angle_rad", "angle_deg", "active_Nm", "passive_Nm", "total_Nm")
ISOKINETIC_COLUMNS = ("coordinate", "direction", "omega_rad_s", "torque_Nm")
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


def strength_curves(subject: Subject, n_points: int = 91, params: MTGParameters | None = None,
                    overrides: Mapping[str, Any] | None = None) -> StrengthCurves:
    """Peak torques and the isometric (vs angle) and isokinetic (vs velocity) curves at full
    activation, ``n_points`` per curve, both sides; ``params`` defaults to ``mtg_parameters(subject,
    overrides)``. See the module docstring for the columns."""
    if n_points < 2:
        raise ValueError(f"n_points must be >= 2, got {n_points}")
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
            kin["torque_Nm"] += list(cap[:, j])

    return StrengthCurves(p, Table(PEAK_COLUMNS, peak), Table(ISOMETRIC_COLUMNS, iso), Table(ISOKINETIC_COLUMNS, kin))


def write_strength_report(subject: Subject, out_dir: str | Path, params: MTGParameters | None = None,
                          n_points: int = 91) -> list[Path]:
    """Write peak_torques.csv, isometric.csv, isokinetic.csv, isometric.png and isokinetic.png
    into ``out_dir`` (created if needed); returns their paths in that order."""
    out = Path(out_dir)
    curves = strength_curves(subject, n_points=n_points, params=params)
    paths = []
    for table, name in ((curves.peak_torques, "peak_torques.csv"), (curves.isometric, "isometric.csv"),
                        (curves.isokinetic, "isokinetic.csv")):
        atomic_write_text(out / name, table.to_csv())
        paths.append(out / name)
    paths += _plot(curves, subject, out)
    return paths


# -- figures ---------------------------------------------------------------------------------

_DOF_LABELS = {"HFE": "hip flexion", "HAA": "hip adduction", "HIER": "hip internal rotation", "KFE": "knee extension",
               "ADPF": "ankle dorsiflexion", "AEI": "ankle eversion", "AAA": "ankle adduction"}


def _column_arrays(table: Table, coordinate: str, direction: str, x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    coords = np.asarray(table.data["coordinate"])
    dirs = np.asarray(table.data["direction"])
    mask = (coords == coordinate) & (dirs == direction)
    return np.asarray(table.data[x], float)[mask], np.asarray(table.data[y], float)[mask]


def _plot(curves: StrengthCurves, subject: Subject, out: Path) -> list[Path]:
    # Lazy import and the object-oriented API with the Agg canvas: no pyplot global state.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = _direction_names()
    p = curves.params
    # Draw the left limb too only where it differs from the right (dominance or overrides).
    differs = {dof: not (np.allclose(p.tau0[:, k], p.tau0[:, k + 7]) and np.allclose(p.poly[:, k], p.poly[:, k + 7])
                         and np.allclose(p.omega_max[:, k], p.omega_max[:, k + 7])
                         and np.allclose(p.theta_min[k], p.theta_min[k + 7]) and np.allclose(p.theta_max[k], p.theta_max[k + 7]))
               for k, dof in enumerate(DOF_CODES)}
    colours = {"+": "tab:blue", "-": "tab:red"}
    specs = (
        ("isometric.png", curves.isometric, "angle_deg", "active_Nm", "angle (deg)",
         "Maximum isometric torque (full activation, ω = 0)"),
        ("isokinetic.png", curves.isokinetic, "omega_rad_s", "torque_Nm", "angular velocity (rad/s)",
         "Maximum isokinetic torque (full activation, optimum angle)"),
    )
    paths = []
    for filename, table, x, y, xlabel, title in specs:
        fig = Figure(figsize=(16, 8.5), constrained_layout=True)
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 4).ravel()
        for k, dof in enumerate(DOF_CODES):
            ax = axes[k]
            for side, style in (("r", "-"), ("l", "--")):
                if side == "l" and not differs[dof]:
                    continue
                coordinate = JOINT_NAMES[k if side == "r" else k + 7]
                for direction in DIRECTIONS:
                    xs, ys = _column_arrays(table, coordinate, direction, x, y)
                    label = f"{direction} {names[(dof, direction)].lower()}" + (f" ({side})" if differs[dof] else "")
                    ax.plot(xs, ys, style, color=colours[direction], label=label)
                if table is curves.isometric and side == "r":  # τp has no side factor: one curve
                    xs, ys = _column_arrays(table, coordinate, "+", x, "passive_Nm")
                    ax.plot(xs, ys, ":", color="0.4", label="passive")
            ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
            ax.set_title(f"{dof}: {_DOF_LABELS[dof]}")
            ax.set_xlabel(f"{_DOF_LABELS[dof]} {xlabel}")
            ax.set_ylabel("torque (N·m)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        axes[-1].set_axis_off()
        fig.suptitle(f"{title}\n{subject.describe()}")
        path = out / filename
        with atomic_output(path, "wb") as stream:
            fig.savefig(stream, format="png", dpi=100)
        paths.append(path)
    return paths


__all__ = ["FILES", "ISOKINETIC_COLUMNS", "ISOMETRIC_COLUMNS", "PEAK_COLUMNS", "StrengthCurves", "Table",
           "strength_curves", "write_strength_report"]
