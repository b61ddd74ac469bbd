"""`lbmsk batch` offers what `lbmsk so` offers: --solver dynamic, --cocontraction, --weights,
--mtg-params, --excitation-lowpass, --reserve-weight (and --rate-limits as a deprecated alias), and
the manifest columns of the same names; old column names still read, warning once."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from conftest import REPO

from lbmsk import _deprecation
from lbmsk.batch.manifest import read_manifest
from lbmsk.batch.markers import fingerprint
from lbmsk.batch.trial import TrialTask, subject_of
from lbmsk.cli.main import main
from lbmsk.errors import DeprecatedNameWarning
from lbmsk.io.storage_reader import read_storage

EXAMPLES = REPO / "data" / "examples"
MOTION = str(EXAMPLES / "squat.mot")
LOADS = str(EXAMPLES / "squat_loads.xml")
SUBJECT = str(EXAMPLES / "subject.toml")


def _manifest(tmp_path, header: str, row: str):
    path = tmp_path / "manifest.csv"
    path.write_text(f"trial,motion,loads,subject,{header}\nsquat,{MOTION},{LOADS},{SUBJECT},{row}\n")
    return path


def test_manifest_so_columns_match_lbmsk_so(tmp_path, capsys):
    weights = tmp_path / "weights.toml"
    weights.write_text("[weights]\n'knee_angle_r:+' = 3.0\nHFE = 1.5\n")
    stronger = tmp_path / "mtg.toml"  # twice the knee extensors' peak torque: half their activation
    stronger.write_text("[tau0]\n'KFE:+' = 400.0\n")
    manifest = _manifest(tmp_path, "solver,cocontraction,weights,mtg_params", f"qp,-0.5,{weights},{stronger}")
    assert main(["batch", str(manifest), "--steps", "id,so", "--workers", "0", "-o", str(tmp_path / "batch")]) == 0
    assert main(["so", MOTION, "--loads", LOADS, "--subject", SUBJECT, "--solver", "qp", "--cocontraction", "-0.5",
                 "--weights", str(weights), "--mtg-params", str(stronger), "-o", str(tmp_path / "so")]) == 0
    assert main(["so", MOTION, "--loads", LOADS, "--subject", SUBJECT, "--solver", "qp",
                 "-o", str(tmp_path / "so_plain")]) == 0
    batch = read_storage(tmp_path / "batch" / "squat" / "activations.sto").data
    single = read_storage(tmp_path / "so" / "activations.sto").data
    plain = read_storage(tmp_path / "so_plain" / "activations.sto").data
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-12)
    assert np.abs(batch - plain).max() > 1e-2  # the options reached the solver


def test_command_line_so_options_fill_the_manifest(tmp_path):
    assert main(["batch", MOTION, "--loads-pattern", "{stem}_loads.xml", "--subject", SUBJECT, "--steps", "id,so",
                 "--solver", "dynamic", "--reserve-weight", "50", "--workers", "0", "-o", str(tmp_path / "b")]) == 0
    summary = (tmp_path / "b" / "squat" / "summary.json").read_text()
    assert '"solver": "dynamic"' in summary


def test_rate_limits_is_a_deprecated_alias_of_solver_dynamic(tmp_path):
    _deprecation._warned.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trials = read_manifest(_manifest(tmp_path, "rate_limits,workouts,skin_temp", "yes,3,32"))
    messages = [str(w.message) for w in caught if issubclass(w.category, DeprecatedNameWarning)]
    assert len(messages) == 3 and any("solver = dynamic" in m for m in messages)
    trial = trials[0]
    assert trial.solver == "dynamic" and trial.error is None
    subject = subject_of(trial)
    assert subject.workouts_per_week == 3.0 and subject.skin_temperature == 32.0


@pytest.mark.parametrize("argv, needle", [
    (["--cocontraction", "0.1"], "--steps id,so"),
    (["--steps", "id,so", "--cocontraction", "0.1"], "qp"),
    (["--steps", "id,so", "--solver", "qp", "--reserve-weight", "5"], "dynamic"),
])
def test_so_options_that_cannot_apply_are_refused_before_work(tmp_path, capsys, argv, needle):
    out = tmp_path / "b"
    code = main(["batch", MOTION, "--loads-pattern", "{stem}_loads.xml", "--subject", SUBJECT, *argv, "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0]
    assert not out.exists()


def test_resume_fingerprint_covers_the_so_options(tmp_path):
    trial = read_manifest(_manifest(tmp_path, "solver", "qp"))[0]
    subject = subject_of(trial)
    task = TrialTask(trial, str(tmp_path / "out"), ("id", "so"))
    base = fingerprint(task, subject)[0]
    assert fingerprint(dataclasses.replace(task, trial=dataclasses.replace(trial, cocontraction=0.1)), subject)[0] != base
    assert fingerprint(dataclasses.replace(task, trial=dataclasses.replace(trial, solver="exact")), subject)[0] != base
    id_only = TrialTask(trial, str(tmp_path / "out"), ("id",))
    assert fingerprint(dataclasses.replace(id_only, trial=dataclasses.replace(trial, cocontraction=0.1)), subject)[0] \
        == fingerprint(id_only, subject)[0]  # options of a step that does not run change nothing
