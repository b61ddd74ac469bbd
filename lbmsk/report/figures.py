"""Figures of ``lbmsk plot``: a grid of panels (one per degree of freedom) that fits the panels
drawn, curves with optional mean +- SD bands, one legend outside the panels (it covers no curve),
and an optional second y axis in per-kg units. Object-oriented matplotlib on the Agg canvas (no
pyplot global state), imported inside the functions: ``import lbmsk`` stays light.
"""

from __future__ import annotations

import dataclasses
import io
import math
from typing import TYPE_CHECKING

import numpy as np

from lbmsk._version import __version__
from lbmsk.errors import ArgumentError

if TYPE_CHECKING:  # annotations only: matplotlib is imported inside the functions
    from matplotlib.artist import Artist

PNG_DPI = 100
LEGEND_COLUMNS = 4
SOFTWARE = "lbmsk"  # PNG "Software" text chunk: lbmsk may replace the files it wrote


@dataclasses.dataclass
class Curve:
    """One line on panel ``panel``: ``y`` over ``x``; ``sd`` draws a mean +- SD band."""

    panel: str
    label: str
    x: np.ndarray
    y: np.ndarray
    sd: np.ndarray | None = None
    color: str = "C0"
    style: str = "-"
    width: float = 1.4


@dataclasses.dataclass
class FigureSpec:
    """What one figure shows. ``panels``: ordered (key, title); ``per_kg``: divide the y axis by
    this body mass (kg) on a second axis labelled ``per_kg_label``; ``vlines``: (panel, x, colour)."""

    name: str
    title: str
    xlabel: str
    ylabel: str
    panels: list[tuple[str, str]]
    curves: list[Curve]
    per_kg: float | None = None
    per_kg_label: str = ""
    vlines: list[tuple[str, float, str]] = dataclasses.field(default_factory=list)
    zero_line: bool = True


def grid_shape(n_panels: int, max_columns: int = 4) -> tuple[int, int]:
    """(rows, columns) of the grid that fits the panels: as few rows as ``max_columns`` allows,
    then as few columns as those rows need (5 panels: 2 x 3, not 2 x 4)."""
    if n_panels < 1:
        raise ArgumentError("n_panels", f"must be >= 1, got {n_panels}")
    rows = math.ceil(n_panels / max_columns)
    return rows, math.ceil(n_panels / rows)


def render(spec: FigureSpec):
    """The matplotlib Figure of ``spec`` (only panels that hold a curve are drawn)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    used = {c.panel for c in spec.curves}
    panels = [(key, title) for key, title in spec.panels if key in used]
    if not panels:
        raise ArgumentError("curves", f"figure '{spec.name}' has nothing to draw")
    rows, columns = grid_shape(len(panels))
    labels = list(dict.fromkeys(c.label for c in spec.curves))
    legend_rows = math.ceil(len(labels) / LEGEND_COLUMNS)
    # Fixed margins in inches (a layout engine would double the drawing time): room for the y
    # labels (and the per-kg axis on the right), the titles, and the legend below the panels.
    panel_w, panel_h, gap_w, gap_h = 3.0, 2.0, 0.9 + (0.75 if spec.per_kg else 0.0), 0.8
    left, right, top, bottom = 0.75, 0.75 if spec.per_kg else 0.25, 0.6 + 0.2 * spec.title.count("\n"), 0.6 + 0.22 * legend_rows
    width = left + right + columns * panel_w + (columns - 1) * gap_w
    height = top + bottom + rows * panel_h + (rows - 1) * gap_h
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, squeeze=False, gridspec_kw=dict(
        left=left / width, right=1 - right / width, top=1 - top / height, bottom=bottom / height,
        wspace=gap_w / panel_w, hspace=gap_h / panel_h)).ravel()
    handles: dict[str, Artist] = {}
    for ax, (key, title) in zip(axes, panels):
        for curve in (c for c in spec.curves if c.panel == key):
            (line,) = ax.plot(curve.x, curve.y, curve.style, color=curve.color, lw=curve.width, label=curve.label)
            if curve.sd is not None:
                ax.fill_between(curve.x, curve.y - curve.sd, curve.y + curve.sd, color=curve.color, alpha=0.18, lw=0)
            handles.setdefault(curve.label, line)
        for panel, x, color in spec.vlines:
            if panel == key:
                ax.axvline(x, color=color, lw=0.9, ls=":", zorder=0)
        if spec.zero_line:
            ax.axhline(0.0, color="0.75", lw=0.7, zorder=0)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(spec.xlabel, fontsize=9)
        ax.set_ylabel(spec.ylabel, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
        if spec.per_kg:
            mass = float(spec.per_kg)
            second = ax.secondary_yaxis("right", functions=(lambda v, m=mass: v / m, lambda v, m=mass: v * m))
            second.set_ylabel(spec.per_kg_label, fontsize=9)
            second.tick_params(labelsize=8)
    for ax in axes[len(panels):]:
        ax.remove()  # the grid fits the panels: no empty frames
    # One legend for the figure, outside every panel: it can cover no curve.
    fig.legend(list(handles.values()), list(handles), loc="lower center", bbox_to_anchor=(0.5, 0.0),
               ncol=min(len(handles), LEGEND_COLUMNS), fontsize=8, frameon=False)
    fig.suptitle(spec.title, fontsize=11, y=1 - 0.12 / height, va="top")
    return fig


def png_bytes(fig) -> bytes:
    """The figure as PNG, tagged Software=lbmsk (so that a later run may replace it)."""

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=PNG_DPI, metadata={"Software": f"{SOFTWARE} {__version__}"})
    return buffer.getvalue()


SIDE_COLOURS = {"r": "tab:blue", "l": "tab:red"}  # the limbs' colours in every figure


__all__ = ["Curve", "FigureSpec", "grid_shape", "png_bytes", "render", "SIDE_COLOURS"]

