"""Tables that pandas and OpenSim read with no options (issue 15) and the precision they are written
with (issue 16): CSV = one header row + numbers, metadata in a JSON sidecar; .sto headers with at
most one '=' per line; 15 significant digits, checked against the values in memory."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lbmsk.errors import OutputPathError
from lbmsk.io.number_format import DIGITS, format_table
from lbmsk.io.output_paths import check_outputs_not_inputs, check_replaceable, written_by_lbmsk
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.io.tables import sidecar_path, sto_header_value, write_csv

pd = pytest.importorskip("pandas", reason="pandas (test extra) checks that every CSV loads with read_csv(path)")


def _parse(text: bytes) -> np.ndarray:
    return np.array([[float(cell) for cell in line.split("\t")] for line in text.decode("ascii").splitlines()])


# ------------------------------------------------------------------------------ number formatting


def test_fifteen_digits_round_trip_within_1e_14_relative() -> None:
    rng = np.random.default_rng(7)
    table = rng.standard_normal((400, 9)) * 10.0 ** rng.integers(-12, 13, (400, 9))
    table[0] = [1e-300, 1.7976931348623157e308, 5e-324, -2.2250738585072014e-308, 1e15, 1e-5, 9.99999999999999e-6, 0.1, 6.0]
    back = _parse(format_table(table))
    # half a unit of the 15th digit (5e-15) plus one float rounding in the scaling
    np.testing.assert_allclose(back, table, rtol=1e-14, atol=0)
    # Against Python's own correctly rounded %.15g: at most one unit of the 15th digit apart.
    reference = np.array([[float(f"{x:.{DIGITS}g}") for x in row] for row in table])
    assert np.all(np.abs(back - reference) <= 1.01e-14 * np.abs(reference))


def test_text_is_short_and_stable() -> None:
    cells = format_table(np.array([[0.1, 6.0, -0.5, 1e15, 0.00001234, 2.5e-7, -0.0, 0.0, 100.0, 123.456]])).decode()
    assert cells == "0.1\t6\t-0.5\t1e+15\t0.00001234\t2.5e-07\t0\t0\t100\t123.456\n"
    # What a 15-digit file holds is written back unchanged (DBL_DIG): reading and writing again is stable.
    rng = np.random.default_rng(3)
    text = format_table(rng.standard_normal((200, 5)) * 1e3)
    assert format_table(_parse(text)) == text


def _reference_text(value: float) -> str:
    """The layout number_format promises, built from Python's own digits of the value read back (15
    digits survive decimal -> binary -> decimal, so they are the digits that were written)."""
    if value == 0.0:
        return "0"
    mantissa, exponent = f"{abs(value):.{DIGITS - 1}e}".split("e")
    e, digits = int(exponent), mantissa.replace(".", "").rstrip("0")
    if -5 <= e < 0:
        body = "0." + "0" * (-e - 1) + digits
    elif 0 <= e < DIGITS:
        body = digits.ljust(e + 1, "0") if len(digits) <= e + 1 else digits[:e + 1] + "." + digits[e + 1:]
    else:
        body = digits[0] + ("." + digits[1:] if len(digits) > 1 else "") + f"e{'-' if e < 0 else '+'}{abs(e):02d}"
    return ("-" if value < 0 else "") + body


def test_layout_of_every_kind_of_cell() -> None:
    """Sign, point, leading "0.000", zeros that fill an integer part, trailing zeros dropped and the
    exponent, for every decimal exponent and number of significant digits, against a formatter
    written from the rules (on the values read back, so only the layout is compared)."""
    rng = np.random.default_rng(16)
    significant = rng.integers(1, DIGITS + 1, 6000)
    mantissas = np.array([float(int(rng.integers(10 ** (d - 1), 10 ** d))) / 10 ** (d - 1) for d in significant])
    values = mantissas * 10.0 ** rng.integers(-120, 121, mantissas.size) * rng.choice([-1.0, 1.0], mantissas.size)
    values[:2000] = mantissas[:2000] * 10.0 ** rng.integers(-7, 17, 2000)  # the positional range and its edges
    edges = [0.0, -0.0, 1.0, -1.0, 10.0, 100.0, 1e14, 99999999999999.9, 1e15, 123000.0, 0.1, 0.00001, 1e-6, 1e100,
             -2.5e-100, 9.99999999999999e-6, 0.000123456789012345]
    table = np.concatenate([values, edges]).reshape(-1, 1)
    cells = format_table(table).decode("ascii").splitlines()
    for cell in cells:
        assert cell == _reference_text(float(cell)), cell


def test_written_torques_equal_computed_ones_within_1e_9(tmp_path: Path) -> None:
    # Issue 16: fewer digits than round-trip repr must not move the torques by 1e-9 relative.
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.examples import EXAMPLE_SUBJECT, write_squat_example
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.inverse_dynamics import write_inverse_dynamics

    model = build_model(EXAMPLE_SUBJECT)
    _, motion, _, loads = write_squat_example(tmp_path / "squat")
    result = inverse_dynamics(model, read_motion(motion, model), read_external_loads(loads), 6.0)
    for suffix in (".sto", ".csv"):
        stored = read_storage(write_inverse_dynamics(result, tmp_path / f"id{suffix}"))
        scale = np.maximum(np.max(np.abs(result.generalized_forces), axis=0), 1e-300)  # a column may be all 0
        assert np.max(np.abs(stored.data - result.generalized_forces) / scale) < 1e-9
        np.testing.assert_allclose(stored.data, result.generalized_forces, rtol=1e-14, atol=0)
        frame = pd.read_csv(tmp_path / "id.csv") if suffix == ".csv" else None
    assert list(frame.columns) == ["time", *result.labels]
    np.testing.assert_allclose(frame.to_numpy()[:, 1:], result.generalized_forces, rtol=1e-14, atol=0)
    sidecar = json.loads(sidecar_path(tmp_path / "id.csv").read_text())
    assert sidecar["lowpass_hz"] == 6.0 and isinstance(sidecar["sample_rate_hz"], float)  # numbers, not "6.0"
    assert sidecar["inDegrees"] is False and "lbmsk_version" in sidecar


# --------------------------------------------------------------------------------- CSV + sidecar


def test_csv_is_one_header_row_and_numbers_with_metadata_in_the_sidecar(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    header = {"subject": "male, 25 yr, 1.8 m", "integrator": "solve_ivp RK45 rtol=1e-06", "lowpass_hz": 6.0,
              "locked": None, "clip": True, "frames": 3}
    write_storage(path, [0.0, 0.01, 0.02], ["a", "b"], [[1.0, -0.0], [2.0, 3.5], [1e-9, 4.0]], name="T",
                  header=header, comments=["a note"])
    lines = path.read_text().splitlines()
    assert lines[0] == "time,a,b" and lines[1] == "0,1,0" and len(lines) == 4  # no comment line, no -0
    frame = pd.read_csv(path)
    assert frame.shape == (3, 3) and all(dtype.kind == "f" for dtype in frame.dtypes)
    sidecar = json.loads(sidecar_path(path).read_text())
    assert sidecar["subject"] == "male, 25 yr, 1.8 m" and sidecar["integrator"] == "solve_ivp RK45 rtol=1e-06"
    assert sidecar["lowpass_hz"] == 6.0 and sidecar["locked"] is None and sidecar["clip"] is True and sidecar["frames"] == 3
    assert sidecar["name"] == "T" and sidecar["inDegrees"] is False and sidecar["comments"] == ["a note"]
    storage = read_storage(path)  # lbmsk reads the metadata back from the sidecar
    assert storage.name == "T" and storage.in_degrees is False and storage.header["subject"] == "male, 25 yr, 1.8 m"
    assert storage.comments == ("a note",)
    assert written_by_lbmsk(path) and written_by_lbmsk(sidecar_path(path))


def test_sidecar_is_protected_like_the_table(tmp_path: Path) -> None:
    users = tmp_path / "trial.json"
    users.write_text('{"mine": 1}\n')
    with pytest.raises(OutputPathError, match="trial.json"):  # would replace the user's JSON
        check_replaceable([tmp_path / "trial.csv"])
    with pytest.raises(OutputPathError, match="sidecar of motion.csv"):  # the sidecar of an input
        check_outputs_not_inputs([tmp_path / "motion.json"], [("motion", tmp_path / "motion.csv")])
    with pytest.raises(OutputPathError, match="is the settings input"):  # the output's sidecar is an input
        check_outputs_not_inputs([tmp_path / "trial.csv"], [("settings", users)])
    plain = tmp_path / "plain.csv"
    plain.write_text("time,a\n0,1\n")
    assert not written_by_lbmsk(plain)  # a CSV without lbmsk's sidecar is the user's


def test_write_csv_helper(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "peaks.csv", ["name", "value", "ok"], [["knee, right", -0.0, True], ["hip", math.nan, False]],
                     metadata={"units": "N*m", "lowpass_hz": 6.0})
    frame = pd.read_csv(path)
    assert frame["name"].tolist() == ["knee, right", "hip"] and frame["value"].iloc[0] == 0.0
    assert math.isnan(frame["value"].iloc[1])
    assert json.loads(sidecar_path(path).read_text())["lowpass_hz"] == 6.0


# ------------------------------------------------------------------------------------ .sto header


def test_sto_header_lines_hold_at_most_one_equals_sign(tmp_path: Path) -> None:
    # OpenSim splits key=value at the last '=': 'integrator=solve_ivp RK45 rtol=1e-06' loses its key.
    path = tmp_path / "sim.sto"
    write_storage(path, [0.0, 1.0], ["a"], [[-0.0], [1.0]], header={
        "integrator": "solve_ivp RK45 rtol=1e-06 atol=1e-08", "lowpass_hz": 6.0, "clip": False, "locked": None})
    lines = path.read_text().splitlines()
    head = lines[:lines.index("endheader")]
    assert all(line.count("=") <= 1 for line in head)
    assert "integrator=solve_ivp RK45 rtol:1e-06 atol:1e-08" in head
    assert {"lowpass_hz=6.0", "clip=no", "locked=none"} <= set(head)
    assert lines[-2].split("\t") == ["0", "0"]  # -0.0 written as 0
    assert sto_header_value("a=b\tc\nd") == "a:b c d"


def test_simulation_header_survives_opensim_parser(tmp_path: Path) -> None:
    from lbmsk.dynamics.forward import simulate
    from lbmsk.dynamics.integrators import Integrator
    from lbmsk.examples import EXAMPLE_SUBJECT
    from lbmsk.model.multibody import build_model
    from lbmsk.muscle.parameters import mtg_parameters
    from lbmsk.outputs.simulation import write_simulation

    model = build_model(EXAMPLE_SUBJECT)
    result = simulate(model, "excitation", lambda t: np.zeros((2, 14)), 0.02, params=mtg_parameters(EXAMPLE_SUBJECT),
                      integrator=Integrator(method="rk4", dt=1e-3, output_dt=1e-2))
    for suffix in (".sto", ".csv"):
        path = write_simulation(result, tmp_path / f"sim{suffix}")
        text = path.read_text()
        assert "-0\t" not in text and "-0\n" not in text and "-0," not in text  # activations never -0.0
        if suffix == ".sto":
            head = text.split("endheader")[0].splitlines()
            assert all(line.count("=") <= 1 for line in head)
        else:
            assert pd.read_csv(path).shape == (result.time.size, 1 + 40 + 28)


# --------------------------------------------------------------------------- every CSV of lbmsk


def test_every_csv_lbmsk_writes_loads_with_pandas(tmp_path: Path) -> None:
    from lbmsk.batch.summary import BatchSummary, write_summary
    from lbmsk.batch.trial import TrialResult
    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.examples import EXAMPLE_SUBJECT, write_squat_example
    from lbmsk.experiments import dynamometer as D
    from lbmsk.experiments.strength import strength_curves
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model
    from lbmsk.muscle.parameters import mtg_parameters
    from lbmsk.optimisation.static import static_optimization
    from lbmsk.outputs.dynamometer import write_dynamometer_report
    from lbmsk.outputs.inverse_dynamics import write_inverse_dynamics
    from lbmsk.outputs.static_optimisation import write_static_optimization
    from lbmsk.outputs.strength import write_strength_report

    model, params = build_model(EXAMPLE_SUBJECT), mtg_parameters(EXAMPLE_SUBJECT)
    _, motion, _, loads = write_squat_example(tmp_path / "squat")
    result = inverse_dynamics(model, read_motion(motion, model), read_external_loads(loads), 6.0)
    write_inverse_dynamics(result, tmp_path / "id.csv")
    keep = slice(0, 12)
    so = static_optimization(params, result.time[keep], result.q[keep], result.qd[keep], result.generalized_forces[keep])
    written = write_static_optimization(so, tmp_path / "so", "csv")
    activations = (tmp_path / "so" / "activations.csv").read_text()
    assert "-0," not in activations and "-0\n" not in activations and ",-0.0" not in activations
    write_strength_report(strength_curves(EXAMPLE_SUBJECT), EXAMPLE_SUBJECT, tmp_path / "strength")
    report = D.run_dynamometer(model, params, ["knee_angle_r"], n_angles=2, n_velocities=2)
    write_dynamometer_report(report, tmp_path / "dyn")
    write_summary(BatchSummary([TrialResult("t01", "ok", frames=10, seconds=0.5, max_pelvis_residual_N=1.0),
                                TrialResult("t02", "failed", error="t02.mot, line 3: bad, really")],
                               tmp_path / "batch" / "summary.csv", 1.0))
    csvs = sorted(tmp_path.rglob("*.csv"))
    names = {p.relative_to(tmp_path).as_posix() for p in csvs}
    assert {"id.csv", "so/activations.csv", "so/mtg_torques.csv", "strength/peak_torques.csv",
            "dyn/isometric.csv", "batch/summary.csv"} <= names
    assert len([p for p in written if p.suffix == ".json"]) == 8  # 7 sidecars + summary.json
    for path in csvs:
        if path.parent.name == "squat":
            continue
        frame = pd.read_csv(path)  # no options
        assert frame.shape[1] > 1 and not any(str(c).startswith(("#", "Unnamed")) for c in frame.columns), path
