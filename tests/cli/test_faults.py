"""Faults and the one-line contract: requests that would take unbounded time or memory are refused
with a message that says what to change; bad command lines get one line, exit 2, nothing written."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

import lbmsk
from lbmsk.dynamics import integrators
from lbmsk.dynamics.forward import simulate
from lbmsk.dynamics.integrators import Integrator
from lbmsk.errors import ResourceLimitError, SimulationError

EXAMPLE = REPO / "data" / "examples"


@pytest.fixture(scope="module")
def model():
    return lbmsk.build_model(lbmsk.Subject("male", 24, 1.8, 80.0))


def test_tiny_rk4_step_is_refused_before_allocating(model):
    inputs = (np.array([0.0, 1.0]), np.zeros((2, 20)))
    with pytest.raises(ResourceLimitError, match=r"output samples over 0.1 s need about 80 GB"):
        simulate(model, "torque", inputs, 0.1, integrator=Integrator(method="rk4", dt=1e-9))
    with pytest.raises(ResourceLimitError, match=r"rk4 with dt = 1e-06 s over 100 s takes 1e\+08 steps"):
        simulate(model, "torque", (np.array([0.0, 100.0]), np.zeros((2, 20))), 100.0,
                 integrator=Integrator(method="rk4", dt=1e-6, output_dt=0.01))


def test_a_run_that_makes_no_progress_stops_with_its_own_error(model, monkeypatch):
    monkeypatch.setattr(integrators, "MAX_RHS_EVALUATIONS", 2000)
    inputs = (np.array([0.0, 1.0]), np.full((2, 20), 1e12))  # 1e12 N*m: RK45 shrinks its step forever
    with pytest.raises(SimulationError, match=r"reached only t = .* of 1 s in 2,000 evaluations: the system is stiff"):
        simulate(model, "torque", inputs, 1.0, integrator=Integrator(method="RK45"))


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "lbmsk", *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("args, message", [
    (["id", "squat.mot", "--loads", "squat_loads.xml", "--subject", "subject.toml", "--mass", "-5", "-o", "o.sto"],
     "lbmsk: error: command line (--mass): subject field 'mass' = -5 kg"),
    (["id", "squat.mot", "--grf", "squat_grf.mot", "--grf-map", "", "--subject", "subject.toml", "-o", "o.sto"],
     "lbmsk: error: --grf-map: is empty"),
    (["urdf", "--subject", "subject.toml", "-o", "x.sto"], "lbmsk: error: -o: x.sto: output must end in .urdf"),
    (["batch", "squat.mot", "-o", "out"], "lbmsk: error: a glob has no subject"),
    (["batch", "m.csv", "-o", "out", "--subject", "subject.toml"], "lbmsk: error: m.csv, line 2: unbalanced quote"),
])
def test_one_line_contract(tmp_path, args, message):
    for name in ("squat.mot", "squat_loads.xml", "squat_grf.mot", "subject.toml"):
        (tmp_path / name).write_bytes((EXAMPLE / name).read_bytes())
    (tmp_path / "m.csv").write_text('trial,motion\n"t1,squat.mot\n')
    before = sorted(p.name for p in tmp_path.iterdir())
    result = _cli(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [result.stderr.strip()] and result.stderr.startswith(message), result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_negative_numbers_in_scientific_notation_are_numbers(tmp_path):
    for name in ("squat.mot", "squat_loads.xml", "squat_grf.mot", "subject.toml"):
        (tmp_path / name).write_bytes((EXAMPLE / name).read_bytes())
    result = _cli("id", "squat.mot", "--loads", "squat_loads.xml", "--subject", "subject.toml",
                  "--source-hip-offset", "-7.07e-2", "-6.61e-2", "8.35e-2", "-o", "o.sto", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "-0.0707 -0.0661 0.0835" in (tmp_path / "o.sto").read_text()
