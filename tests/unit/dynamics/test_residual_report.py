"""Pelvis residuals as people read them (issue 25): forces in N and % body weight, moments in N·m
and % body weight x height, against closed forms, and the ``so`` summary against its own table."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import REPO

from lbmsk.cli.main import main
from lbmsk.dynamics.residual_report import residual_figures, residual_line
from lbmsk.errors import ArgumentError
from lbmsk.io.storage_reader import read_storage
from lbmsk.model.multibody import build_model
from lbmsk.model.subject import Subject


@pytest.fixture(scope="module")
def model():
    return build_model(Subject("male", 24, 1.80, 78.0, upper_body=True))


def test_closed_forms(model):
    t = np.linspace(0.0, 1.0, 2001)[:-1]  # whole periods: the RMS of A sin is A / sqrt(2)
    weight = 78.0 * 9.80665
    residuals = np.zeros((t.size, 6))
    residuals[:, 1] = weight  # the whole body weight, constant, on the vertical force
    residuals[:, 0] = 100.0 * np.sin(2 * math.pi * 3 * t)
    residuals[:, 3] = 0.02 * weight * 1.80 * np.sin(2 * math.pi * 2 * t)  # 2 % BW x height peak
    figures = residual_figures(residuals, model)
    assert figures["pelvis_ty"]["rms_percent_body_weight"] == pytest.approx(100.0, rel=1e-12)
    assert figures["pelvis_tx"]["rms"] == pytest.approx(100.0 / math.sqrt(2), rel=1e-9)
    assert figures["pelvis_tx"]["peak"] == pytest.approx(100.0, rel=1e-6)
    tilt = figures["pelvis_tilt"]
    assert tilt["unit"] == "N*m" and "rms_percent_body_weight" not in tilt  # a moment is not a % of a force
    assert tilt["peak_percent_body_weight_height"] == pytest.approx(2.0, rel=1e-6)
    assert tilt["rms_percent_body_weight_height"] == pytest.approx(2.0 / math.sqrt(2), rel=1e-9)
    assert figures["reference"] == {"body_weight_N": pytest.approx(weight), "height_m": 1.80}
    line = residual_line(figures)
    assert "pelvis_ty RMS 764.9 N (100.0 % BW)" in line and "pelvis_tilt" in line and "% BW*height" in line
    with pytest.raises(ArgumentError, match="residuals"):
        residual_figures(residuals[:, :5], model)


def test_body_weight_is_the_subjects_without_the_upper_body_too():
    lower = build_model(Subject("male", 24, 1.80, 78.0))  # the model weighs about half the body
    residuals = np.zeros((10, 6))
    residuals[:, 1] = 78.0 * 9.80665
    assert residual_figures(residuals, lower)["pelvis_ty"]["rms_percent_body_weight"] == pytest.approx(100.0)


def test_so_summary_reports_the_residual_table(tmp_path):
    examples = REPO / "data" / "examples"
    out = tmp_path / "so"
    assert main(["so", str(examples / "squat.mot"), "--loads", str(examples / "squat_loads.xml"),
                 "--subject", str(examples / "subject.toml"), "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())["pelvis_residuals"]
    table = read_storage(out / "residuals.sto")
    weight, height = 78.0 * 9.80665, 1.80
    for k, label in enumerate(table.column_names):
        name = label.rsplit("_", 1)[0]  # pelvis_tx_force -> pelvis_tx
        rms = float(np.sqrt(np.mean(table.data[:, k] ** 2)))
        assert summary[name]["rms"] == pytest.approx(rms, rel=1e-6, abs=1e-9), name
        key, scale = ("rms_percent_body_weight", weight) if k < 3 else ("rms_percent_body_weight_height", weight * height)
        assert summary[name][key] == pytest.approx(100.0 * rms / scale, rel=1e-6, abs=1e-9), name
