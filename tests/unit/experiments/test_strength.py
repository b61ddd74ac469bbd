"""The strength report: tables, their documented columns, and the files written."""

from __future__ import annotations

import csv
import math
import os
import re
import warnings

import numpy as np
import pytest

from lbmsk import Subject
from lbmsk.errors import SubjectRangeWarning
from lbmsk.experiments.strength import (
    FILES,
    ISOKINETIC_COLUMNS,
    ISOMETRIC_COLUMNS,
    PEAK_COLUMNS,
    strength_curves,
)
from lbmsk.io.output_paths import OUTPUTS_RECORD
from lbmsk.model.coordinates import BY_NAME, JOINT_NAMES
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import optimum_angle
from lbmsk.outputs.strength import write_strength_report


@pytest.fixture(scope="module")
def subject() -> Subject:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SubjectRangeWarning)
        return Subject("female", 30, 1.65, 62, dominant="left", workouts_per_week=2, skin_temperature=32)


def read_csv(path) -> tuple[list[str], list[dict[str, str]]]:
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        return list(reader.fieldnames or []), list(reader)


def _documented_columns(doc: str) -> dict[str, tuple[str, ...]]:
    """The columns the module docstring lists under each ``<file>.csv`` heading, in order: lines
    indented by exactly four spaces; a line ending in ',' lists several names, any other line
    starts with one name."""
    out: dict[str, list[str]] = {}
    current = None
    for line in doc.splitlines():
        heading = re.match(r"^``(\w+\.csv)``", line)
        if heading:
            current = out.setdefault(heading.group(1), [])
        elif line.startswith("``"):
            current = None
        elif current is not None and re.match(r"^    \S", line):
            body = line.strip()
            current.extend([c.strip() for c in body.split(",") if c.strip()] if body.endswith(",") else [body.split()[0]])
    return {name: tuple(columns) for name, columns in out.items()}


def test_written_columns_are_the_documented_ones(subject, tmp_path):
    """The header of each CSV written is the column list of the module docstring, name for name
    and in order (a column added, renamed or moved without its documentation fails)."""
    import lbmsk.experiments.strength as module

    documented = _documented_columns(module.__doc__)
    assert set(documented) == {"peak_torques.csv", "isometric.csv", "isokinetic.csv"}
    write_strength_report(strength_curves(subject, n_points=3), subject, tmp_path)
    for name, columns in documented.items():
        written, _ = read_csv(tmp_path / name)
        assert tuple(written) == columns, name
    assert (PEAK_COLUMNS, ISOMETRIC_COLUMNS, ISOKINETIC_COLUMNS) == tuple(
        documented[n] for n in ("peak_torques.csv", "isometric.csv", "isokinetic.csv"))


def test_write_strength_report_writes_all_files(subject, tmp_path):
    out = tmp_path / "new" / "dir"
    paths = write_strength_report(strength_curves(subject, n_points=25), subject, out)
    assert [p.name for p in paths] == list(FILES)
    for path in paths:
        assert path.is_file() and path.stat().st_size > 0
    assert sorted(os.listdir(out)) == sorted([*FILES, OUTPUTS_RECORD])  # no temporary files left behind
    for name in ("isometric.png", "isokinetic.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000

    params = mtg_parameters(subject)
    columns, rows = read_csv(out / "peak_torques.csv")
    assert tuple(columns) == PEAK_COLUMNS and len(rows) == 28
    for row in rows:
        j, i = JOINT_NAMES.index(row["coordinate"]), "+-".index(row["direction"])
        tau0 = float(row["tau0_Nm"])
        assert tau0 == pytest.approx(params.tau0[i, j], rel=1e-9)
        product = float(row["regression_Nm"]) * float(row["side_factor"]) * float(row["activity_factor"]) \
            * float(row["temperature_factor"])
        assert tau0 == pytest.approx(product if i == 0 else -product, rel=1e-9)
        # Eq. 6 factors from the paper's constants (paper §3.1 text after Eq. 6: mu = 0.09, "9% greater
        # strength" of the dominant side; varsigma = 0.065 per weekly workout session; rho = 3 % per
        # degC above 20 degC): left dominant (d = 1 left, 0 right, decision 9), w = 2, T = 32 degC.
        d = 1.0 if row["side"] == "l" else 0.0
        assert float(row["side_factor"]) == pytest.approx(1 - 0.09 / 2 + 0.09 * d, rel=1e-9)  # 1.045 / 0.955
        assert float(row["activity_factor"]) == pytest.approx(1 + 0.065 * 2, rel=1e-9)  # 1.13
        g = 10 + (20 / math.pi) * math.atan((32 - 30) * math.pi / 20)  # equations.md Eq. (6), verbatim form
        assert float(row["temperature_factor"]) == pytest.approx(1 + 0.03 * g, rel=1e-9)  # 1.3596
        assert row["provenance"] == "paper"
        assert (row["side"], row["dof"]) == (BY_NAME[row["coordinate"]].side, BY_NAME[row["coordinate"]].dof)
    names = {(r["dof"], r["direction"]): r["direction_name"] for r in rows}
    assert names[("KFE", "+")] == "Extension" and names[("HFE", "+")] == "Flexion" and names[("AEI", "-")] == "Inversion"

    columns, rows = read_csv(out / "isometric.csv")
    assert tuple(columns) == ISOMETRIC_COLUMNS and len(rows) == 28 * 25
    for row in rows:
        j = JOINT_NAMES.index(row["coordinate"])
        angle = float(row["angle_rad"])
        assert params.theta_min[j] - 1e-12 <= angle <= params.theta_max[j] + 1e-12
        assert float(row["angle_deg"]) == pytest.approx(np.degrees(angle))
        active = float(row["active_Nm"])
        assert (active >= 0) if row["direction"] == "+" else (active <= 0)
        assert float(row["total_Nm"]) == pytest.approx(active + float(row["passive_Nm"]), abs=1e-6)

    columns, rows = read_csv(out / "isokinetic.csv")
    assert tuple(columns) == ISOKINETIC_COLUMNS and len(rows) == 28 * 25
    knee = [r for r in rows if r["coordinate"] == "knee_angle_r" and r["direction"] == "+"]
    omega = np.array([float(r["omega_rad_s"]) for r in knee])
    torque = np.array([float(r["torque_Nm"]) for r in knee])
    j = JOINT_NAMES.index("knee_angle_r")
    assert omega[0] == pytest.approx(-params.omega_max[0, j]) and omega[-1] == pytest.approx(params.omega_max[0, j])
    assert torque[-1] == pytest.approx(0.0, abs=1e-9)  # concentric at |ωmax|
    assert torque[12] == pytest.approx(params.tau0[0, j], rel=2e-4)  # ω = 0 at the optimum angle
    # eccentric at v = -|w_max| (Eq. 8, Gamma = 3, S = 2, R = 1.5, decision 8):
    # ((1-R) + S R (Gamma+1)) / ((1-R) + S (Gamma+1)) with v/|w_max| = -1, i.e. 12.5 / 8.5
    assert torque[0] / torque[12] == pytest.approx((-0.5 - 2 * 1.5 * 4) / (-0.5 - 2 * 4), rel=1e-9)
    # KFE+ regression by hand, strength.csv row KFE,+: b1..b5 = -12.13, 37.84, -1.22, 90, 1.025;
    # female (s = 0), 30 yr, 1.65 m, 62 kg
    row = next(r for r in read_csv(out / "peak_torques.csv")[1] if r["coordinate"] == "knee_angle_r" and r["direction"] == "+")
    assert float(row["regression_Nm"]) == pytest.approx(-12.13 - 1.22 * 30 + 90 * 1.65 + 1.025 * 62, rel=1e-9)


def test_strength_curves_tables(subject):
    curves = strength_curves(subject, n_points=11)
    assert len(curves.peak_torques) == 28
    assert len(curves.isometric) == 28 * 11 and len(curves.isokinetic) == 28 * 11
    # The "-" isokinetic curve is concentric for negative ω: zero at -|ωmax|.
    data = curves.isokinetic.data
    idx = [k for k in range(len(curves.isokinetic)) if data["coordinate"][k] == "ankle_angle_l" and data["direction"][k] == "-"]
    assert data["torque_Nm"][idx[0]] == pytest.approx(0.0, abs=1e-9) and data["torque_Nm"][idx[-1]] < 0
    # At the optimum angle, full activation, ω = 0: |C| is the peak of τθ times |τ0|.
    params = curves.params
    theta = optimum_angle(params)
    assert np.all(theta >= params.theta_min - 1e-12) and np.all(theta <= params.theta_max + 1e-12)


def test_report_with_user_parameters(subject, tmp_path):
    params = mtg_parameters(subject, {"tau0": {"knee_angle_r:+": 300.0}})
    write_strength_report(strength_curves(subject, n_points=5, params=params), subject, tmp_path)
    _, rows = read_csv(tmp_path / "peak_torques.csv")
    row = next(r for r in rows if r["coordinate"] == "knee_angle_r" and r["direction"] == "+")
    assert float(row["tau0_Nm"]) == 300.0 and row["provenance"] == "user"


def test_report_failure_leaves_no_temporary_files(subject, tmp_path, monkeypatch):
    import lbmsk.outputs.strength as module

    def broken(*args, **kwargs):
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(module, "_plot", broken)
    with pytest.raises(RuntimeError):
        write_strength_report(strength_curves(subject, n_points=7), subject, tmp_path)
    assert sorted(os.listdir(tmp_path)) == []  # the tables go with the figures: all or nothing (issue 24)
