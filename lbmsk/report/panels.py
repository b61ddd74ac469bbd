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
PANELS = [(code, f"{title} (+)") for code, title in DOF_TITLES.items()]  # a moment's or a power's sign


def _activation_panels() -> list[tuple[str, str]]:
    """Panels of the activation figures, which draw both MTGs of a DoF: both directions named."""
    # deferred for start-up: lbmsk.resources 9 ms
    from lbmsk.resources import read_table

    names = {(r["dof"], r["direction_sign"].strip()): r["direction_name"].lower() for r in read_table("joints.csv")}
    panels = []
    for code, title in DOF_TITLES.items():
        positive, negative = names[code, "+"].split(), names[code, "-"].split()
        if len(positive) > 1 and positive[-1] == negative[-1]:
            positive = positive[:-1]  # "internal (+) / external rotation (−)": the shared word once
        panels.append((code, f"{title.split()[0]} {' '.join(positive)} (+) / {' '.join(negative)} (−)"))
    return panels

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
    panels = _activation_panels() if kind == "activations" else PANELS
    return FigureSpec(name, f"{what}: {title}", xlabel, ylabel, panels, [], per_kg=per_kg,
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
    if kind == "moments":
        spec.title += "".join(f"\n{why}" for why in _reference_gaps(trial))  # said on the figure, not silently missing
    return spec


def _reference_gaps(trial: TrialData) -> list[str]:
    """Why the reference is not on the % gait cycle moments for a side whose cycles the moments
    cover: it covers none of that side's cycles, or has no column of that side."""
    if trial.reference is None or trial.moments is None:
        return []
    ref, out = trial.reference, []
    for side in ("r", "l"):
        if side_average(trial.moments, trial, side) is None or side_average(ref, trial, side) is not None:
            continue
        if not any(_coordinate(label)[1] == side for label in ref.labels):
            why = f"has no {SIDE_NAMES[side]} column"
        else:
            why = f"({ref.time[0]:g} to {ref.time[-1]:g} s) holds no complete {SIDE_NAMES[side]} gait cycle"
        out.append(f"reference {trial.reference_name} {why}: not drawn for the {SIDE_NAMES[side]} side")
    return out


def cycle_notes(trial: TrialData) -> list[str]:
    """What the % gait cycle figures of ``trial`` leave out, for stdout and the report: all of
    them when the data hold no complete cycle (heel strike to the next heel strike of one foot),
    the reference where it covers no cycle the moments cover."""
    series = trial.moments or trial.activations
    if series is None or not trial.events:
        return []
    if all(side_average(series, trial, side) is None for side in trial.events):
        text = (f"{trial.name}: no % gait cycle figures: the data's {series.time[0]:g} to {series.time[-1]:g} s hold no "
                "complete gait cycle (heel strike to the next heel strike of one foot)")
        return [text + ("; the reference is drawn against time only" if trial.reference is not None else "")]
    return [f"{trial.name}: {gap}" for gap in _reference_gaps(trial)]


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


__all__ = ["DOF_TITLES", "KINDS", "batch_cycle_figure", "cycle_figure", "cycle_notes", "side_average", "time_figure"]
