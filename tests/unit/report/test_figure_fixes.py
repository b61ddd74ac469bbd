"""Figures of issue 27: the reference missing from the % gait cycle figure is said (on the figure
and in the notes), strength's isokinetic figure in deg/s (as dynamometer's), its legends clear of
the curves, activation panels titled with both MTGs they draw."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from lbmsk.report.gait_events import GaitEvents
from lbmsk.report.trial_data import Series, TrialData

# right heel strikes 0.1, 0.9, 1.7 s (toe off 0.6, 1.4 s): cycles 0.1-0.9 and 0.9-1.7 s
RIGHT = GaitEvents("r", (), (), (0.1, 0.9, 1.7), (0.6, 1.4), 20.0, 0.05)


def _walk(reference_span: tuple[float, float] | None, moments_span=(0.0, 2.0)) -> TrialData:
    t = np.linspace(*moments_span, 201)
    moments = Series(t, np.stack([np.sin(6 * t), np.cos(6 * t)], axis=1), ("knee_angle_r", "hip_flexion_r"), "N·m")
    reference = None
    if reference_span is not None:
        tr = np.linspace(*reference_span, 101)
        reference = Series(tr, np.stack([np.sin(6 * tr)], axis=1), ("knee_angle_r",), "N·m")
    return TrialData("walk", moments=moments, reference=reference, reference_name="opensim_id_output",
                     events={"r": RIGHT})


def test_a_reference_without_a_cycle_is_said_on_the_figure_and_in_the_notes():
    from lbmsk.report.build import event_notes
    from lbmsk.report.panels import cycle_figure, cycle_notes

    short = _walk((1.0, 2.0))  # covers neither right cycle: it was left out silently
    spec = cycle_figure(short, "moments")
    assert spec is not None and not any("opensim_id_output" in c.label for c in spec.curves)
    assert "reference opensim_id_output (1 to 2 s) holds no complete right gait cycle: not drawn" in spec.title
    assert cycle_notes(short) == ["walk: reference opensim_id_output (1 to 2 s) holds no complete right gait cycle: "
                                  "not drawn for the right side"]
    assert cycle_notes(short)[0] in event_notes(short)  # what lbmsk plot prints
    full = _walk((0.0, 2.0))
    spec = cycle_figure(full, "moments")
    assert any("opensim_id_output" in c.label for c in spec.curves) and "not drawn" not in spec.title
    assert cycle_notes(full) == []


def test_a_window_without_a_cycle_says_there_are_no_cycle_figures():
    from lbmsk.report.panels import cycle_figure, cycle_notes

    window = _walk((0.2, 0.8), moments_span=(0.2, 0.8))
    assert cycle_figure(window, "moments") is None
    (note,) = cycle_notes(window)
    assert "no % gait cycle figures: the data's 0.2 to 0.8 s hold no complete gait cycle" in note
    assert note.endswith("the reference is drawn against time only")


def test_activation_panels_name_both_mtgs_they_draw():
    from lbmsk.report.figures import render
    from lbmsk.report.panels import time_figure

    t = np.linspace(0.0, 1.0, 11)
    labels = ("knee_angle_r_pos", "knee_angle_r_neg", "knee_angle_l_pos", "knee_angle_l_neg")
    trial = TrialData("so", activations=Series(t, np.full((11, 4), 0.2), labels, "1"))
    fig = render(time_figure(trial, "activations"))
    (ax,) = fig.axes
    assert len(ax.get_lines()) == 4  # + and - MTG of each side on the one panel
    assert ax.get_title() == "knee extension (+) / flexion (−)"  # was "knee extension (+)"
    moments = TrialData("id", moments=Series(t, np.zeros((11, 1)), ("knee_angle_r",), "N·m"))
    assert render(time_figure(moments, "moments")).axes[0].get_title() == "knee extension (+)"  # a moment's sign


@pytest.fixture(scope="module")
def strength(male):
    from lbmsk.experiments.strength import strength_curves
    from lbmsk.outputs.strength import strength_figures

    curves = strength_curves(male, n_points=25)
    return curves, strength_figures(curves, male)


def test_strength_isokinetic_in_deg_per_s_as_the_dynamometer(strength):
    curves, figures = strength
    fig = figures["isokinetic.png"]
    knee = fig.axes[3]
    assert knee.get_xlabel() == "knee extension angular velocity (deg/s)"  # was rad/s
    omega_max = float(np.abs(curves.params.omega_max[:, 3]).max())  # KFE's MTGs, rad/s
    curves_x = [np.abs(np.asarray(line.get_xdata(), float)) for line in knee.get_lines() if len(line.get_xdata()) > 2]
    assert max(x.max() for x in curves_x) == pytest.approx(np.degrees(omega_max), rel=1e-9)
    rows = list(csv.DictReader(io.StringIO(curves.isokinetic.to_csv())))
    assert all(float(r["omega_deg_s"]) == pytest.approx(np.degrees(float(r["omega_rad_s"])), rel=1e-9, abs=1e-12)
               for r in rows)


def test_strength_legends_cover_no_curve(strength):
    _, figures = strength
    for name, fig in figures.items():
        fig.canvas.draw()
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is None:
                continue
            box = legend.get_window_extent()
            for line in ax.get_lines():
                points = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
                inside = ((points[:, 0] >= box.x0) & (points[:, 0] <= box.x1)
                          & (points[:, 1] >= box.y0) & (points[:, 1] <= box.y1))
                assert not inside.any(), (name, ax.get_title(), line.get_label())  # isometric KFE's legend did


def test_dynamometer_csv_has_the_figures_deg_per_s(male):
    from lbmsk.experiments import dynamometer as D
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.dynamometer import _table

    report = D.run_dynamometer(build_model(male), None, ["knee_angle_r"], directions=("+",), n_angles=3, n_velocities=3,
                               tests=("isokinetic",))
    rows = list(csv.DictReader(io.StringIO(_table(report.sweeps))))
    assert rows and all(float(r["velocity_deg_s"]) == pytest.approx(np.degrees(float(r["velocity_rad_s"])), rel=1e-9, abs=1e-12)
                        for r in rows)
