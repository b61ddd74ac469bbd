"""The virtual dynamometer's figure (``lbmsk dynamometer``): the simulated points over the direct
MTG curves, one panel per DoF tested in a grid that fits them (``--dof KFE``: one panel), angles
in degrees and angular velocities in degrees per second (radians stay inside the package), and
each panel's legend below its axes, where it covers no curve."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence

import numpy as np

from lbmsk.model.coordinates import BY_NAME
from lbmsk.muscle.parameters import DOF_CODES
from lbmsk.report.figures import grid_shape, png_bytes
from lbmsk.report.panels import DOF_TITLES

_COLOURS = {"+": "tab:blue", "-": "tab:red"}
_TITLES = {"isometric": "Maximum isometric torque (virtual dynamometer, full activation, passive included)",
           "isokinetic": "Maximum isokinetic torque (virtual dynamometer at the optimum angle, full activation, passive included)"}


def dynamometer_figure(report, test: str, sweeps: Sequence, title: str = ""):
    """The matplotlib Figure of one test's sweeps (``report``: a
    :class:`lbmsk.experiments.dynamometer.DynamometerReport`); one axes per DoF tested."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # deferred for start-up: lbmsk.experiments.dynamometer 128 ms
    from lbmsk.experiments.dynamometer import direct_curve

    dofs = [dof for dof in DOF_CODES if any(BY_NAME[s.coordinate].dof == dof for s in sweeps)]
    rows, columns = grid_shape(len(dofs))
    fig = Figure(figsize=(4.4 * columns + 0.4, 4.0 * rows + 0.9), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[len(dofs):]:
        ax.remove()
    for s in sweeps:
        c = BY_NAME[s.coordinate]
        ax = axes[dofs.index(c.dof)]
        x, total = direct_curve(report, s)
        style = "-" if c.side == "r" else "--"
        if test == "isometric":
            xs, xm = np.degrees(x), np.degrees(s.angle)
        else:
            xs, xm = np.degrees(x), np.degrees(s.velocity)  # deg/s on the plot
        ax.plot(xs, total, style, color=_COLOURS[s.direction], lw=1.2, label=f"{s.direction} direct ({c.side})")
        ax.plot(xm, s.measured, "o", color=_COLOURS[s.direction], ms=4, mfc="none",
                label=f"{s.direction} dynamometer ({c.side}), max err {s.max_error_pct:.2f} %")
    for ax, dof in zip(axes, dofs):
        ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
        ax.set_title(f"{dof}: {DOF_TITLES[dof]}")
        ax.set_xlabel(f"{DOF_TITLES[dof]} " + ("angle (deg)" if test == "isometric" else "angular velocity (deg/s)"))
        ax.set_ylabel("torque (N·m)")
        ax.grid(True, alpha=0.3)
        # Below the axes, outside the data area: the legend covers no curve.
        entries = len(ax.get_legend_handles_labels()[1])
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2 if entries > 4 else 1, frameon=False)
    width = int(11 * fig.get_figwidth())  # characters that fit across the figure at this font size
    text = textwrap.fill(_TITLES[test], width) + (f"\n{textwrap.fill(title, width)}" if title else "")
    fig.suptitle(text, fontsize=10)
    return fig


def dynamometer_pngs(report, title: str = "") -> dict[str, bytes]:
    """PNG bytes of :func:`dynamometer_figure` for each test the report ran, by test name (what
    :func:`lbmsk.outputs.dynamometer.write_dynamometer_report` writes as ``<test>.png``)."""
    # deferred for start-up: lbmsk.experiments.dynamometer 128 ms
    from lbmsk.experiments.dynamometer import TESTS

    figures = {}
    for test in TESTS:
        sweeps = [s for s in report.sweeps if s.test == test]
        if sweeps:
            figures[test] = png_bytes(dynamometer_figure(report, test, sweeps, title))
    return figures


__all__ = ["dynamometer_figure", "dynamometer_pngs"]
