"""Writing a subject's strength report (:class:`lbmsk.experiments.strength.StrengthCurves`): the three
tables as plain CSV and the two figures as PNG, every file atomically (the files are described in
:mod:`lbmsk.experiments.strength`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.experiments.strength import StrengthCurves, Table, _direction_names
from lbmsk.io.atomic import atomic_output, atomic_write_text, staged_outputs
from lbmsk.io.output_paths import record_outputs
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.model.subject import Subject
from lbmsk.muscle.parameters import DIRECTIONS, DOF_CODES


def write_strength_report(curves: StrengthCurves, subject: Subject, out_dir: str | Path) -> list[Path]:
    """Write the strength curves (:func:`lbmsk.experiments.strength.strength_curves` of ``subject``,
    named in the figures' titles) as peak_torques.csv, isometric.csv, isokinetic.csv, isometric.png
    and isokinetic.png into ``out_dir`` (created if needed); returns their paths in that order."""
    out = Path(out_dir)
    paths = []
    with staged_outputs():  # the five files (and the record) appear together or not at all
        for table, name in ((curves.peak_torques, "peak_torques.csv"), (curves.isometric, "isometric.csv"),
                            (curves.isokinetic, "isokinetic.csv")):
            atomic_write_text(out / name, table.to_csv())
            paths.append(out / name)
        paths += _plot(curves, subject, out)
        record_outputs(paths)  # plain CSV and PNG: recorded, so that only these bytes are ever replaced
    return paths


# -- figures ---------------------------------------------------------------------------------

_DOF_LABELS = {"HFE": "hip flexion", "HAA": "hip adduction", "HIER": "hip internal rotation", "KFE": "knee extension",
               "ADPF": "ankle dorsiflexion", "AEI": "ankle eversion", "AAA": "ankle adduction"}


def _column_arrays(table: Table, coordinate: str, direction: str, x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    coords = np.asarray(table.data["coordinate"])
    dirs = np.asarray(table.data["direction"])
    mask = (coords == coordinate) & (dirs == direction)
    return np.asarray(table.data[x], float)[mask], np.asarray(table.data[y], float)[mask]


def strength_figures(curves: StrengthCurves, subject: Subject) -> dict[str, Any]:
    """The matplotlib Figures of isometric.png (against angle, deg) and isokinetic.png (against
    angular velocity, deg/s: the unit of lbmsk dynamometer's figures), by file name. Each panel's
    legend sits below its axes, outside the data area, where it covers no curve."""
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
        ("isokinetic.png", curves.isokinetic, "omega_deg_s", "torque_Nm", "angular velocity (deg/s)",
         "Maximum isokinetic torque (full activation, optimum angle)"),
    )
    figures: dict[str, Any] = {}
    for filename, table, x, y, xlabel, title in specs:
        fig = Figure(figsize=(16, 10), constrained_layout=True)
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
            # below the axes (constrained layout makes room): inside, it covered the knee's curve
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
        axes[-1].set_axis_off()
        fig.suptitle(f"{title}\n{subject.describe()}")
        figures[filename] = fig
    return figures


def _plot(curves: StrengthCurves, subject: Subject, out: Path) -> list[Path]:
    paths = []
    for filename, fig in strength_figures(curves, subject).items():
        path = out / filename
        with atomic_output(path, "wb") as stream:
            fig.savefig(stream, format="png", dpi=100)
        paths.append(path)
    return paths
