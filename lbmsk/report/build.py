"""``lbmsk plot``'s report: every figure of the trials rendered in memory (so that bad input
writes nothing), then the PNGs and ``report.html`` written atomically into one folder.

One trial: ``moments.png``, ``moments_cycle.png``, ``powers*.png``, ``activations*.png`` (those
the inputs allow). Several trials: ``<trial>_<figure>.png`` for each and ``trials_<kind>_cycle.png``
(mean +- SD across trials)."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from lbmsk.report.cycles import covers
from lbmsk.report.trial_data import TrialData

if TYPE_CHECKING:  # annotations only: lbmsk.report.figures is imported when drawing
    from lbmsk.report.figures import FigureSpec

HTML_NAME = "report.html"
KIND_ORDER = ("moments", "powers", "activations")


@dataclasses.dataclass(frozen=True)
class RenderedFigure:
    file_name: str
    caption: str
    png: bytes
    n_axes: int  # panels drawn


def event_notes(trial: TrialData) -> list[str]:
    """One line per foot: the events found and the cycles the trial's series cover; then what the
    % gait cycle figures leave out (:func:`lbmsk.report.panels.cycle_notes`)."""
    # deferred for start-up: lbmsk.report.panels 6 ms
    from lbmsk.report.panels import cycle_notes

    notes = []
    series = trial.moments or trial.activations
    for side, events in trial.events.items():
        cycles = events.cycles()
        inside = [c for c in cycles if series is not None and covers(series.time, c.start, c.end)]
        strikes = ", ".join(f"{t:.3f}" for t in events.heel_strikes) or "none"
        offs = ", ".join(f"{t:.3f}" for t in events.toe_offs) or "none"
        stance = ", ".join(f"{c.stance_percent:.1f}" for c in cycles)
        text = (f"{trial.name} {'right' if side == 'r' else 'left'} foot (vertical force >= {events.threshold_n:g} N "
                f"for >= {events.min_duration_s:g} s): heel strikes {strikes} s, toe offs {offs} s; "
                f"{len(cycles)} complete cycle(s)" + (f" (stance {stance} %)" if cycles else ""))
        if series is not None:
            text += f", {len(inside)} inside the data's {series.time[0]:g} to {series.time[-1]:g} s"
        notes.append(text)
    return notes + cycle_notes(trial)


def _safe(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name).strip("._") or "trial"


def figure_specs(trials: Sequence[TrialData]) -> list[tuple[str, FigureSpec]]:
    """(file name, :class:`~lbmsk.report.figures.FigureSpec`) of every figure the trials allow:
    cheap, so that the outputs are known (and checked) before anything is drawn."""
    # deferred for start-up: lbmsk.report.panels 6 ms
    from lbmsk.report.panels import batch_cycle_figure, cycle_figure, time_figure

    several = len(trials) > 1
    specs: list[tuple[str, FigureSpec]] = []
    for trial in trials:
        prefix = f"{_safe(trial.name)}_" if several else ""
        for kind in KIND_ORDER:
            specs += [(f"{prefix}{spec.name}.png", spec) for spec in (time_figure(trial, kind), cycle_figure(trial, kind))
                      if spec is not None]
    if several:
        specs += [(f"{spec.name}.png", spec) for spec in (batch_cycle_figure(trials, kind) for kind in KIND_ORDER)
                  if spec is not None]
    return specs


def render_report(specs: Sequence[tuple[str, FigureSpec]]) -> list[RenderedFigure]:
    """The figures of :func:`figure_specs` as PNG bytes (nothing is written)."""
    # deferred for start-up: lbmsk.report.figures 5 ms
    from lbmsk.report.figures import png_bytes, render

    out = []
    for file_name, spec in specs:
        fig = render(spec)
        out.append(RenderedFigure(file_name, spec.title, png_bytes(fig), len(fig.axes)))
    return out


def report_title(trials: Sequence[TrialData]) -> str:
    return f"lbmsk report: {trials[0].name}" if len(trials) == 1 else f"lbmsk report: {len(trials)} trials"


def write_report(out_dir: str | Path, figures: Sequence[RenderedFigure], title: str, notes: Sequence[str] = (),
                 viewer: str | None = None) -> list[Path]:
    """Write the PNGs and ``report.html`` (the same images inlined, and ``viewer``, the trial's 3D
    view, when given), staged and moved in together (all or none: a full disk or Ctrl-C leaves no
    figure behind); returns the paths."""
    # deferred for start-up: lbmsk.io.atomic 8 ms, lbmsk.report.html 4 ms
    from lbmsk.io.atomic import atomic_write_bytes, atomic_write_text, staged_outputs
    from lbmsk.report.html import report_page

    out = Path(out_dir)
    paths = []
    with staged_outputs():
        for figure in figures:
            atomic_write_bytes(out / figure.file_name, figure.png)
            paths.append(out / figure.file_name)
        atomic_write_text(out / HTML_NAME, report_page(title, [(f.file_name, f.caption, f.png) for f in figures], notes,
                                                          viewer))
        paths.append(out / HTML_NAME)
    return paths


__all__ = ["HTML_NAME", "RenderedFigure", "event_notes", "figure_specs", "render_report", "report_title", "write_report"]
