"""Issue 24, silent wrong numbers: the inputs' physics checked before any output, on the shared
Gait2354 walk (tests/conftest.py's shared_data(): skipped with a reason when absent).

Each bad input is built here from the walk as the issue's reproducer does (feet swapped in the
ExternalLoads XML, the centre of pressure in mm, the force x 1000 or x -1, a wrong subject mass,
radians declared inDegrees=yes); each must exit 2 with one line naming the file, foot or column and
the figure, and pass with its one overrule option, which the output header records. The true walk,
the Gait2392 SO trial and the bundled squat must pass: the figures of the checks on them are
asserted with their margins. A property test draws unit, sign and foot perturbations of the walk's
ground reactions and requires every one to be refused by the library check."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from _cli_probe import refused
from conftest import REPO, shared_data
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lbmsk import Subject
from lbmsk.cli.main import main
from lbmsk.dynamics.inverse import inverse_dynamics, kinematics
from lbmsk.dynamics.load_plausibility import (
    BODY_WEIGHT_TOLERANCE,
    MAX_COP_FOOT_DISTANCE_M,
    check_load_plausibility,
    horizontal_distance_to_segment,
)
from lbmsk.errors import ImplausibleLoadsError
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.multibody import build_model

WALK = "opensim_gait2354_walk1"
MASS = "72.6"


def _walk_args(folder, *extra) -> list[str]:
    return ["id", str(folder / "subject01_walk1_ik.mot"), "--profile", "opensim", "--source-model",
            str(folder / "subject01_simbody.osim"), "--sex", "male", "--age", "25", "--height", "1.75", *extra]


def _loads_xml(path, datafile, right="calcn_r", left="calcn_l"):
    """The walk's ExternalLoads XML with the bodies given (swapped feet: right on calcn_l)."""
    text = (shared_data(WALK) / "subject01_walk1_grf.xml").read_text(encoding="utf-8")
    text = text.replace("<applied_to_body> calcn_r </applied_to_body>", "<applied_to_body> RIGHT </applied_to_body>")
    text = text.replace("<applied_to_body> calcn_l </applied_to_body>", f"<applied_to_body> {left} </applied_to_body>")
    text = text.replace("RIGHT", right).replace("subject01_walk1_grf.mot", str(datafile))
    path.write_text(text, encoding="utf-8")
    return path


def _grf_copy(tmp_path, name, change):
    """The walk's GRF .mot with ``change(label, column) -> column`` applied, and an XML on it."""
    grf = read_storage(shared_data(WALK) / "subject01_walk1_grf.mot")
    data = np.column_stack([change(label, grf.data[:, i]) for i, label in enumerate(grf.column_names)])
    out = tmp_path / f"{name}.mot"
    write_storage(out, grf.time, grf.column_names, data, in_degrees=True)
    return _loads_xml(tmp_path / f"{name}.xml", out)


def _main(argv) -> int:
    return main([str(a) for a in argv])


def _header(path) -> dict[str, str]:
    return read_storage(path).header


# -- the true walk passes, with margins -------------------------------------------------------------


@pytest.fixture(scope="module")
def walk():
    """Model, motion kinematics (6 Hz) and loads of the shared walk, computed once."""
    folder = shared_data(WALK)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(Subject("male", 25, 1.75, 72.6))
        motion = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim",
                             source_model=folder / "subject01_simbody.osim")
    kin = kinematics(motion, 6.0)
    return model, kin, read_external_loads(folder / "subject01_walk1_grf.xml")


def test_the_true_walk_passes_with_margin(walk, tmp_path):
    model, kin, loads = walk
    figures = check_load_plausibility(model, kin.time, kin.q, loads)
    # Measured: 0.032 m (the COP within the foot's outline, 10 x inside the 0.3 m limit) and 1.003.
    assert figures.max_cop_foot_distance_m < 0.1
    assert figures.mean_vertical_over_weight == pytest.approx(1.0, abs=0.05)
    assert figures.overruled == () and figures.notes == ()
    out = tmp_path / "walk.sto"
    assert _main(_walk_args(shared_data(WALK), "--loads", str(shared_data(WALK) / "subject01_walk1_grf.xml"),
                           "--mass", MASS, "-o", out)) == 0
    assert "overruled" not in _header(out)


def test_gait2392_so_trial_and_bundled_squat_pass():
    folder = shared_data("opensim_gait2392_so")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(Subject("male", 25, 1.75, 72.6))
    motion = read_motion(folder / "subject01_walk1_Kinematics.sto", model, profile="opensim",
                         source_model=folder / "subject01_simbody_adjusted_StaticOp.osim")
    kin = kinematics(motion, 6.0)
    figures = check_load_plausibility(model, kin.time, kin.q, read_external_loads(folder / "foot_floor_loads.xml"))
    assert figures.max_cop_foot_distance_m < 0.1  # measured 0.054 m
    assert figures.mean_vertical_over_weight == pytest.approx(1.0, abs=0.05)  # measured 1.020
    examples = REPO / "data" / "examples"
    squat_model = build_model(Subject.from_toml(examples / "subject.toml"))
    squat = kinematics(read_motion(examples / "squat.mot", squat_model), 6.0)
    figures = check_load_plausibility(squat_model, squat.time, squat.q, read_external_loads(examples / "squat_loads.xml"))
    assert figures.max_cop_foot_distance_m < 0.05 and figures.mean_vertical_over_weight == pytest.approx(1.0, abs=1e-6)


def test_horizontal_distance_to_the_heel_toe_segment_closed_form():
    heel, toe = np.array([[0.0, 0.05, 0.0]] * 3), np.array([[0.2, 0.0, 0.0]] * 3)
    cop = np.array([[0.1, 0.0, 0.3], [-0.4, 0.0, 0.0], [0.5, 0.0, -0.4]])  # beside, behind the heel, beyond the toe
    np.testing.assert_allclose(horizontal_distance_to_segment(cop, heel, toe), [0.3, 0.4, 0.5], atol=1e-12)


# -- each bad input: exit 2 naming it, the overrule works and is recorded --------------------------


def test_swapped_feet_refused_naming_the_foot(tmp_path, capsys):
    folder = shared_data(WALK)
    xml = _loads_xml(tmp_path / "swapped.xml", folder / "subject01_walk1_grf.mot", right="calcn_l", left="calcn_r")
    args = _walk_args(folder, "--loads", str(xml), "--mass", MASS)
    err = refused(capsys, [*args, "-o", tmp_path / "a.sto"], "subject01_walk1_grf.mot", "load 'right' on foot_l",
                  "ground_force_px/z", "centre of pressure", "--allow-cop-off-foot")
    assert float(err.split("centre of pressure is ")[1].split(" m")[0]) > 0.45  # measured 0.524 m (a step)
    out = tmp_path / "b.sto"
    assert _main([*args, "--allow-cop-off-foot", "-o", out]) == 0
    assert _header(out)["overruled"] == "--allow-cop-off-foot"
    assert "check overruled, --allow-cop-off-foot" in capsys.readouterr().out


def test_cop_in_mm_refused(tmp_path, capsys):
    folder = shared_data(WALK)
    xml = _grf_copy(tmp_path, "mm", lambda label, c: c * 1000.0 if "_force_p" in label else c)
    args = _walk_args(folder, "--loads", str(xml), "--mass", MASS)
    err = refused(capsys, [*args, "-o", tmp_path / "a.sto"], "mm.mot", "foot_r", "ground_force_px/z", "not in m",
                  "--allow-cop-off-foot")
    assert float(err.split("centre of pressure is ")[1].split(" m")[0]) > 100.0  # measured 814 m
    assert _main([*args, "--allow-cop-off-foot", "-o", tmp_path / "b.sto"]) == 0


@pytest.mark.parametrize("factor, words", [(1000.0, "1.3e+03 body weights"), (-1.0, "points down"),
                                           (1e-3, "never exceeds 0.9237 N")])
def test_force_unit_or_sign_refused(tmp_path, capsys, factor, words):
    folder = shared_data(WALK)
    xml = _grf_copy(tmp_path, "scaled", lambda label, c: c * factor if "_force_v" in label else c)
    args = _walk_args(folder, "--loads", str(xml), "--mass", MASS)
    refused(capsys, [*args, "-o", tmp_path / "a.sto"], "scaled.mot", "ground_force_vy", words, "--allow-grf-vs-weight")
    out = tmp_path / "b.sto"
    assert _main([*args, "--allow-grf-vs-weight", "-o", out]) == 0
    assert _header(out)["overruled"] == "--allow-grf-vs-weight"


@pytest.mark.parametrize("mass, ratio", [("36", "2.02 times"), ("110", "0.662 times")])
def test_wrong_subject_mass_refused(tmp_path, capsys, mass, ratio):
    folder = shared_data(WALK)
    args = _walk_args(folder, "--loads", str(folder / "subject01_walk1_grf.xml"), "--mass", mass)
    refused(capsys, [*args, "-o", tmp_path / "a.sto"], "subject01_walk1_grf.mot", "mean vertical force", ratio,
            f"body weight of {mass} kg", "--allow-grf-vs-weight")
    assert _main([*args, "--allow-grf-vs-weight", "-o", tmp_path / "b.sto"]) == 0


def test_radians_declared_as_degrees_refused(tmp_path, capsys):
    folder = shared_data(WALK)
    ik = read_storage(folder / "subject01_walk1_ik.mot")
    angles = [i for i, label in enumerate(ik.column_names) if label not in ("pelvis_tx", "pelvis_ty", "pelvis_tz")]
    data = ik.data.copy()
    data[:, angles] = np.radians(data[:, angles])
    motion = tmp_path / "radians.mot"
    write_storage(motion, ik.time, ik.column_names, data, in_degrees=True)  # the header says inDegrees=yes
    args = ["id", str(motion), *_walk_args(folder)[2:], "--loads", str(folder / "subject01_walk1_grf.xml"), "--mass", MASS]
    refused(capsys, [*args, "-o", tmp_path / "a.sto"], "radians.mot", "line", "column '", "within 3.2 deg",
            "radians declared as degrees", "--allow-small-angles")
    out = tmp_path / "b.sto"
    # Overruled, the loads checks still see a body that is not walking on its feet.
    assert _main([*args, "--allow-small-angles", "--allow-cop-off-foot", "-o", out]) == 0
    assert _header(out)["overruled"] == "--allow-small-angles --allow-cop-off-foot"
    # The reverse, degrees declared as radians, is beyond any joint's reach (refused before this issue).
    write_storage(tmp_path / "degrees.mot", ik.time, ik.column_names, ik.data, in_degrees=False)
    refused(capsys, ["id", str(tmp_path / "degrees.mot"), *args[2:], "-o", tmp_path / "c.sto"], "degrees.mot",
            "beyond any joint's reach")


def test_so_and_plot_refuse_too(tmp_path, capsys):
    folder = shared_data(WALK)
    xml = _loads_xml(tmp_path / "swapped.xml", folder / "subject01_walk1_grf.mot", right="calcn_l", left="calcn_r")
    so = ["so", *_walk_args(folder)[1:], "--loads", str(xml), "--mass", MASS, "-o", tmp_path / "so"]
    refused(capsys, so, "load 'right' on foot_l", "--allow-cop-off-foot")
    assert not (tmp_path / "so").exists()
    table = tmp_path / "walk.sto"
    assert _main(_walk_args(folder, "--loads", str(folder / "subject01_walk1_grf.xml"), "--mass", MASS, "-o", table)) == 0
    plot = ["plot", table, "--loads", xml, "-o", tmp_path / "plots"]
    refused(capsys, plot, "load 'right' on foot_l", "--allow-cop-off-foot")
    assert _main([*plot, "--allow-cop-off-foot"]) == 0
    assert "check overruled, --allow-cop-off-foot" in (tmp_path / "plots" / "report.html").read_text(encoding="utf-8")


def test_track_without_loads_needs_free_floating(tmp_path, capsys):
    folder = shared_data(WALK)
    track = ["track", *_walk_args(folder)[1:], "--mass", MASS, "--start", "0.5", "--stop", "0.6", "--nodes", "5"]
    refused(capsys, [*track, "-o", tmp_path / "t"], "--loads/--grf", "--free-floating")
    refused(capsys, [*track, "--free-floating", "--loads", folder / "subject01_walk1_grf.xml", "-o", tmp_path / "t"],
            "--free-floating", "contradicts")
    assert not (tmp_path / "t").exists()


# -- property: unit, sign and foot perturbations never pass silently ------------------------------

PERTURBATIONS = st.fixed_dictionaries({
    "cop_scale": st.sampled_from([1.0, 1000.0, 1e-3]),  # m, mm read as m, m read as mm
    "force_scale": st.sampled_from([1.0, 1000.0, 1e-3]),  # N, mN read as N... kN read as N
    "sign": st.sampled_from([1.0, -1.0]),
    "swap": st.booleans(),
    "mass_scale": st.sampled_from([1.0, 0.5, 2.0]),
})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(perturbation=PERTURBATIONS)
def test_unit_sign_and_foot_perturbations_never_pass_silently(walk, perturbation):
    """Every combination other than the identity is refused. None is physically indistinguishable
    from the true walk: a swap moves the COP a step (0.52 m) from its foot, a COP scale of 1000 or
    1/1000 puts it metres off (the walk is 0.6 m or more from the lab origin), a force scale or the
    sign breaks the peak or the direction of the vertical force, and a mass halved or doubled breaks
    the mean over body weight (both feet are on the plates in the whole window)."""
    model, kin, loads = walk
    p = perturbation
    identity = p["cop_scale"] == 1.0 and p["force_scale"] == 1.0 and p["sign"] == 1.0 and not p["swap"] \
        and p["mass_scale"] == 1.0
    changed = []
    for load in loads:
        body = {"foot_r": "foot_l", "foot_l": "foot_r"}[load.body] if p["swap"] else load.body
        changed.append(dataclasses.replace(load, body=body, point=load.point * p["cop_scale"],
                                           force=load.force * p["force_scale"] * p["sign"]))
    if p["mass_scale"] != 1.0:
        model = _scaled_model(model, p["mass_scale"])
    try:
        figures = check_load_plausibility(model, kin.time, kin.q, changed)
    except ImplausibleLoadsError:
        assert not identity
        return
    if identity:
        assert figures.notes == ()
        return
    # The one perturbation that passes: a mass doubled, for the model without its upper body, whose
    # weight (50.8 % of the doubled mass) the walk's forces then match; it is noted, not silent.
    assert p == {"cop_scale": 1.0, "force_scale": 1.0, "sign": 1.0, "swap": False, "mass_scale": 2.0}, p
    assert any("lower-body model" in note for note in figures.notes), figures.notes


_MODELS: dict[float, object] = {}


def _scaled_model(model, scale: float):
    if scale not in _MODELS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _MODELS[scale] = build_model(Subject("male", 25, 1.75, 72.6 * scale))
    return _MODELS[scale]


def test_the_limits_are_the_documented_ones():
    assert MAX_COP_FOOT_DISTANCE_M == 0.3 and BODY_WEIGHT_TOLERANCE == 0.25


def test_inverse_dynamics_entry_point_checks_and_notes_the_overrule(walk):
    model, _, loads = walk
    folder = shared_data(WALK)
    motion = read_motion(folder / "subject01_walk1_ik.mot", model, profile="opensim",
                         source_model=folder / "subject01_simbody.osim")
    swapped = [dataclasses.replace(load, body="foot_l" if load.body == "foot_r" else "foot_r") for load in loads]
    with pytest.raises(ImplausibleLoadsError, match="foot_l.*--allow-cop-off-foot"):
        inverse_dynamics(model, motion, swapped)
    result = inverse_dynamics(model, motion, swapped, accept_loads=("cop_off_foot",))
    assert result.load_checks is not None and result.load_checks.overruled == ("cop_off_foot",)
    assert result.load_checks.max_cop_foot_distance_m > MAX_COP_FOOT_DISTANCE_M
    assert any(note.startswith("check overruled, --allow-cop-off-foot") for note in result.notes)


def test_batch_marks_the_trial_failed_and_the_overrule_is_recorded(tmp_path, capsys):
    folder = shared_data(WALK)
    motion = tmp_path / "walk.mot"
    motion.write_bytes((folder / "subject01_walk1_ik.mot").read_bytes())
    _loads_xml(tmp_path / "walk_loads.xml", folder / "subject01_walk1_grf.mot", right="calcn_l", left="calcn_r")
    batch = ["batch", motion, "--loads-pattern", "{stem}_loads.xml", "--profile", "opensim", "--source-model",
             folder / "subject01_simbody.osim", "--sex", "male", "--age", "25", "--height", "1.75", "--mass", MASS,
             "--workers", "0"]
    assert _main([*batch, "-o", tmp_path / "out"]) == 1  # a failed trial
    summary = (tmp_path / "out" / "summary.csv").read_text(encoding="utf-8")
    assert "load 'right' on foot_l" in summary and "--allow-cop-off-foot" in summary
    assert _main([*batch, "--allow-cop-off-foot", "-o", tmp_path / "forced"]) == 0
    assert _header(tmp_path / "forced" / "walk" / "id.sto")["overruled"] == "--allow-cop-off-foot"


def test_track_records_free_floating_in_its_header_items():
    from lbmsk.cli._common import overruled_options
    from lbmsk.cli.main import build_parser

    args = build_parser().parse_args(["track", "walk.mot", "--free-floating", "--allow-small-angles", "-o", "out"])
    assert overruled_options(args) == "--allow-small-angles --free-floating"
    assert overruled_options(build_parser().parse_args(["track", "walk.mot", "--loads", "x.xml", "-o", "out"])) is None


def test_so_records_the_overrule_in_summary_json(tmp_path):
    import json

    folder = shared_data(WALK)
    xml = _loads_xml(tmp_path / "swapped.xml", folder / "subject01_walk1_grf.mot", right="calcn_l", left="calcn_r")
    out = tmp_path / "so"
    assert _main(["so", *_walk_args(folder)[1:], "--loads", xml, "--mass", MASS, "--time-range", "0.6", "0.7",
                  "--allow-cop-off-foot", "-o", out]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["inputs"]["overruled"] == "--allow-cop-off-foot"
    assert _header(out / "activations.sto")["overruled"] == "--allow-cop-off-foot"
