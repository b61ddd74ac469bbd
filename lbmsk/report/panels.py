"""The figures ``lbmsk plot`` makes, as :class:`~lbmsk.report.figures.FigureSpec` s: joint moments,
joint powers and activations against time, the same against % gait cycle (mean +- SD across one
trial's cycles) and against % gait cycle across trials (mean +- SD of the trials' cycle means).

Panels are degrees of freedom (right and left limb on the same panel); each limb is normalised to
its own gait cycles (heel strike to heel strike of that foot)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lbmsk.model.coordinates import BY_NAME
from lbmsk.report.cycles import CycleAverage, average_cycles, covers, mean_sd
from lbmsk.report.figures import SIDE_COLOURS, Curve, FigureSpec
from lbmsk.report.trial_data import Series, TrialData

DOF_TITLES = {"HFE": "hip flexion", "HAA": "hip adduction", "HIER": "hip internal rotation", "KFE": "knee extension",
              "ADPF": "ankle dorsiflexion", "AEI": "ankle eversion", "AAA": "ankle adduction"}
PANELS = [(code, f"{title} (+)") for code, title in DOF_TITLES.items()]
SIDE_NAMES = {"r": "right", "l": "left"}
MTG_COLOURS = {("r", "pos"): "tab:blue", ("r", "neg"): "tab:cyan", ("l", "pos"): "tab:red", ("l", "neg"): "tab:orange"}
# kind -> (y label, per-kg label, file stem, title)
KINDS = {"moments": ("joint moment (N·m)", "N·m/kg", "moments", "Joint moments"),
         "powers": ("joint power (W)", "W/kg", "powers", "Joint powers (moment × angular velocity; + generation)"),
         "activations": ("activation (0-1)", "", "activations", "MTG activations (static optimisation)")}


def _coordinate(label: str) -> tuple[str, str | None, str]:
    """(coordinate, side (None for the pelvis), direction "pos"/"neg"/"") of a series label."""
    for direction in ("pos", "neg"):
        if label.endswith(f"_{direction}"):
            name = label[: -len(direction) - 1]
            return name, BY_NAME[name].side, direction
    return label, BY_NAME[label].side, ""


def _style(label: str) -> tuple[str, str, str]:
    """(panel, legend label, colour) of a series column."""
    name, side, direction = _coordinate(label)
    assert side is not None  # series are of joint coordinates, each on a side
    if direction:
        return BY_NAME[name].dof, f"{SIDE_NAMES[side]} {'+' if direction == 'pos' else '−'} MTG", MTG_COLOURS[side, direction]
    return BY_NAME[name].dof, SIDE_NAMES[side], SIDE_COLOURS[side]


def _labels(kind: str, per_kg: float | None, title: str, name: str, xlabel: str) -> FigureSpec:
    ylabel, kg_label, stem, what = KINDS[kind]
    return FigureSpec(name, f"{what}: {title}", xlabel, ylabel, PANELS, [], per_kg=per_kg,
                      per_kg_label=kg_label if per_kg else "", zero_line=kind != "activations")


def time_figure(trial: TrialData, kind: str) -> FigureSpec | None:
    """``kind`` ("moments", "powers", "activations") against time; None if the trial lacks it."""
    series: Series | None = getattr(trial, kind)
    if series is None:
        return None
    spec = _labels(kind, trial.mass_kg if kind != "activations" else None, trial.name, f"{kind}", "time (s)")
    for j, label in enumerate(series.labels):
        panel, legend, colour = _style(label)
        spec.curves.append(Curve(panel, legend, series.time, series.values[:, j], color=colour))
    if kind == "moments" and trial.reference is not None:
        for j, label in enumerate(trial.reference.labels):
            panel, legend, colour = _style(label)
            spec.curves.append(Curve(panel, f"{legend}: {trial.reference_name}", trial.reference.time,
                                     trial.reference.values[:, j], color="0.25" if legend == "right" else "0.55",
                                     style="--", width=1.1))
    return spec


def side_average(series: Series, trial: TrialData, side: str) -> tuple[CycleAverage, list[str], float] | None:
    """Mean and SD across the side's cycles of the side's columns, their labels and the mean toe
    off (% cycle); None without a cycle the series covers."""
    events = trial.events.get(side)
    columns = [j for j, label in enumerate(series.labels) if _coordinate(label)[1] == side]
    if events is None or not columns:
        return None
    cycles = events.cycles()
    average = average_cycles(series.time, series.values[:, columns], [(c.start, c.end) for c in cycles])
    if average is None:
        return None
    stance = [c.stance_percent for c in cycles if covers(series.time, c.start, c.end)]
    return average, [series.labels[j] for j in columns], float(np.mean(stance))


def cycle_figure(trial: TrialData, kind: str) -> FigureSpec | None:
    """``kind`` against % gait cycle, mean +- SD across the trial's cycles; None without cycles."""
    series: Series | None = getattr(trial, kind)
    if series is None or not trial.events:
        return None
    counts = []
    spec = _labels(kind, trial.mass_kg if kind != "activations" else None, "", f"{kind}_cycle", "gait cycle (%)")
    for side in ("r", "l"):
        found = side_average(series, trial, side)
        if found is None:
            continue
        average, labels, toe_off = found
        counts.append(f"{average.n} {SIDE_NAMES[side]}")
        for j, label in enumerate(labels):
            panel, legend, colour = _style(label)
            spec.curves.append(Curve(panel, legend, average.percent, average.mean[:, j], average.sd[:, j], color=colour))
            spec.vlines.append((panel, toe_off, SIDE_COLOURS[side]))
        if kind == "moments" and trial.reference is not None:
            ref = side_average(trial.reference, trial, side)
            if ref is not None:
                for j, label in enumerate(ref[1]):
                    panel, legend, _ = _style(label)
                    spec.curves.append(Curve(panel, f"{legend}: {trial.reference_name}", ref[0].percent, ref[0].mean[:, j],
                                             color="0.25" if side == "r" else "0.55", style="--", width=1.1))
    if not counts:
        return None
    spec.title += f"{trial.name}, mean ± SD of {' and '.join(counts)} cycle(s); dotted: toe off"
    return spec


def batch_cycle_figure(trials: Sequence[TrialData], kind: str) -> FigureSpec | None:
    """``kind`` against % gait cycle across trials: mean +- SD of the trials' cycle means (per kg
    when every trial's body mass is known); None when fewer than two trials have cycles."""
    per_kg = kind != "activations" and all(t.mass_kg for t in trials)
    spec = _labels(kind, None, "", f"trials_{kind}_cycle", "gait cycle (%)")
    if per_kg:
        spec.ylabel = f"joint {kind[:-1]} ({KINDS[kind][1]})"
    counts = []
    for side in ("r", "l"):
        means: dict[str, list[np.ndarray]] = {}
        for trial in trials:
            series = getattr(trial, kind)
            found = None if series is None else side_average(series, trial, side)
            if found is None:
                continue
            average, labels, _ = found
            for j, label in enumerate(labels):
                means.setdefault(label, []).append(average.mean[:, j] / (trial.mass_kg if per_kg else 1.0))
        n = max((len(v) for v in means.values()), default=0)
        if n < 2:
            continue
        counts.append(f"{n} {SIDE_NAMES[side]}")
        for label, curves in means.items():
            across = mean_sd(curves)
            panel, legend, colour = _style(label)
            spec.curves.append(Curve(panel, legend, across.percent, across.mean, across.sd, color=colour))
    if not counts:
        return None
    spec.title += f"mean ± SD across trials ({' and '.join(counts)}), each trial the mean of its cycles"
    return spec


__all__ = ["DOF_TITLES", "KINDS", "batch_cycle_figure", "cycle_figure", "side_average", "time_figure"]
