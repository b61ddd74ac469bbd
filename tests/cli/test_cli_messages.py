"""Command-line messages that say what a command did, and results from elsewhere (issue 24):
``--lab-axes -x,y,-z``; a ``--time-range`` partly outside the data; a ``--grf-map`` naming one foot;
``--lock ''``; ``so --torques`` of another motion or subject; ``plot`` of an ID table and an SO
folder of different trials; ``nmpc --push`` that cannot act; absurd option values refused by name;
numpy's warnings never reaching the user."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _cli_probe import refused

from lbmsk.cli.main import build_parser, joined_dashed_values, main
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.model.coordinates import COORDINATE_NAMES

SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "75"]
OTHER_SUBJECT = ["--sex", "male", "--age", "25", "--height", "1.8", "--mass", "90"]


def _motion(path, t0: float = 0.0, t1: float = 1.0, amplitude_deg: float = 30.0):
    time = np.round(np.linspace(t0, t1, int(round((t1 - t0) * 100)) + 1), 10)
    q = np.zeros((time.size, 20))
    q[:, 1] = 0.95  # pelvis_ty, m
    amplitude = np.radians(amplitude_deg)
    q[:, COORDINATE_NAMES.index("knee_angle_r")] = -amplitude * (1 + np.sin(2 * np.pi * time)) / 2
    q[:, COORDINATE_NAMES.index("hip_flexion_r")] = amplitude * np.sin(2 * np.pi * time)
    degrees = np.degrees(q)
    degrees[:, :3] = q[:, :3]  # translations in m
    write_storage(path, time, list(COORDINATE_NAMES), degrees, name="motion", in_degrees=True)
    return path


def _grf(path, time):
    n = time.size
    columns, data = [], []
    for prefix, x in (("", 0.2), ("1_", -0.2)):
        columns += [f"{prefix}ground_force_v{a}" for a in "xyz"] + [f"{prefix}ground_force_p{a}" for a in "xyz"]
        data += [np.zeros(n), np.full(n, 350.0), np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, x)]
    for prefix in ("", "1_"):
        columns += [f"{prefix}ground_torque_{a}" for a in "xyz"]
        data += [np.zeros(n)] * 3
    write_storage(path, time, columns, np.column_stack(data), name="grf")
    return path


def test_lab_axes_with_a_leading_minus_is_read_as_its_value():
    assert joined_dashed_values(["calibrate", "s.trc", "--lab-axes", "-x,y,-z", "-o", "m.toml"]) == [
        "calibrate", "s.trc", "--lab-axes=-x,y,-z", "-o", "m.toml"]
    assert joined_dashed_values(["--lab-axes", "-o"]) == ["--lab-axes", "-o"]  # an option stays an option
    args = build_parser().parse_args(joined_dashed_values(
        ["calibrate", "s.trc", *SUBJECT, "--markers", "gait2354", "--lab-axes", "-x,y,-z", "-o", "m.toml"]))
    assert args.lab_axes == "-x,y,-z"
    args = build_parser().parse_args(joined_dashed_values(["id", "m.trc", *SUBJECT, "--lab-axes", "-z,y,x", "-o", "o.sto"]))
    assert args.lab_axes == "-z,y,x"


def test_lab_axes_with_a_leading_minus_reaches_the_command(tmp_path, capsys):
    # before: "argument --lab-axes: expected one argument"; now the spec reaches the TRC reader
    trc = tmp_path / "static.trc"
    trc.write_text("not a trc\n")
    err = refused(capsys, ["calibrate", trc, *SUBJECT, "--markers", "gait2354", "--lab-axes", "-x,y,-z",
                           "-o", tmp_path / "m.toml"], "static.trc")
    assert "expected one argument" not in err


def test_time_range_partly_outside_is_clipped_saying_so(tmp_path, capsys):
    motion = _motion(tmp_path / "m.mot")
    assert main(["id", str(motion), *SUBJECT, "--time-range", "0.5", "3", "-o", str(tmp_path / "id.sto")]) == 0
    err = capsys.readouterr().err
    assert "lbmsk: warning: time range 0.5 to 3 s reaches beyond the motion (0 to 1 s): kept 0.5 to 1 s (51 frames)" in err
    result = read_storage(tmp_path / "id.sto")
    assert result.time[0] == pytest.approx(0.5) and result.time[-1] == pytest.approx(1.0)
    # inside the data: no word
    assert main(["id", str(motion), *SUBJECT, "--time-range", "0.2", "0.8", "-o", str(tmp_path / "id2.sto")]) == 0
    assert "time range" not in capsys.readouterr().err
    # entirely outside: refused
    refused(capsys, ["id", motion, *SUBJECT, "--time-range", "2", "3", "-o", tmp_path / "id3.sto"],
            "time range 2 to 3 s is outside the motion (0 to 1 s)")


def test_grf_map_naming_one_foot_says_the_other_carries_no_load(tmp_path, capsys):
    motion = _motion(tmp_path / "m.mot")
    grf = _grf(tmp_path / "grf.mot", np.round(np.linspace(0.0, 1.0, 601), 10))
    argv = ["id", str(motion), *SUBJECT, "--grf", str(grf), "-o", str(tmp_path / "id.sto")]
    assert main([*argv, "--grf-map", "calcn_r=ground_force_v,ground_force_p,ground_torque_"]) == 0
    err = capsys.readouterr().err
    assert "the GRF map applies loads to foot_r only: the file's 1_ground_force_vx/y/z are not applied; " \
           "foot_l carries no load" in err, err
    assert main([*argv, "--grf-map", "calcn_r=ground_force_v,ground_force_p,ground_torque_;"
                 "calcn_l=1_ground_force_v,1_ground_force_p,1_ground_torque_"]) == 0
    assert "not applied" not in capsys.readouterr().err
    assert main(argv) == 0  # detected: both feet
    assert "not applied" not in capsys.readouterr().err


def test_empty_lock_is_refused_saying_what_the_choices_do(tmp_path, capsys):
    motion = _motion(tmp_path / "m.mot")
    refused(capsys, ["so", motion, *SUBJECT, "--lock", "", "-o", tmp_path / "so"],
            "--lock: is empty ('')", "'none' to lock nothing", "leave --lock out to lock the coordinates the motion does not determine")
    refused(capsys, ["so", motion, *SUBJECT, "--lock", ",", "-o", tmp_path / "so"], "--lock: is empty (',')")
    refused(capsys, ["simulate", "--level", "torque", "--inputs", motion, "--t-end", "0.1", *SUBJECT, "--lock", "",
                     "-o", tmp_path / "sim.sto"], "--lock: is empty", "leave --lock out to lock nothing")
    assert not (tmp_path / "so").exists()


def test_so_refuses_torques_of_another_motion_or_subject(tmp_path, capsys):
    motion = _motion(tmp_path / "m.mot")
    other = _motion(tmp_path / "other.mot", amplitude_deg=20.0)
    ident = tmp_path / "id.sto"
    assert main(["id", str(motion), *SUBJECT, "-o", str(ident)]) == 0
    header = read_storage(ident).header
    assert len(header["motion_sha256"]) == 64 and len(header["subject_fields_sha256"]) == 64
    capsys.readouterr()
    refused(capsys, ["so", other, *SUBJECT, "--torques", ident, "-o", tmp_path / "so1"],
            "--torques", "computed from another motion", "--foreign-torques")
    refused(capsys, ["so", motion, *OTHER_SUBJECT, "--torques", ident, "-o", tmp_path / "so2"],
            "--torques", "computed for another subject", "75 kg", "90 kg")
    assert not (tmp_path / "so1").exists() and not (tmp_path / "so2").exists()
    # the same motion and subject: used; the overrule: used and recorded
    assert main(["so", str(motion), *SUBJECT, "--torques", str(ident), "-o", str(tmp_path / "so3")]) == 0
    assert "foreign_torques" not in read_storage(tmp_path / "so3" / "activations.sto").header
    assert main(["so", str(other), *SUBJECT, "--torques", str(ident), "--foreign-torques", "-o", str(tmp_path / "so4")]) == 0
    recorded = read_storage(tmp_path / "so4" / "activations.sto").header["foreign_torques"]
    assert recorded.startswith("--foreign-torques: it was computed from another motion")
    refused(capsys, ["so", motion, *SUBJECT, "--foreign-torques", "-o", tmp_path / "so5"], "--foreign-torques", "--torques")


def test_plot_pairs_an_id_table_and_so_folder_only_of_the_same_motion(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    motion = _motion(tmp_path / "m.mot")
    other = _motion(tmp_path / "other.mot", amplitude_deg=20.0)
    assert main(["id", str(motion), *SUBJECT, "-o", str(tmp_path / "id.sto")]) == 0
    assert main(["so", str(other), *SUBJECT, "-o", str(tmp_path / "so_other")]) == 0
    assert main(["so", str(motion), *SUBJECT, "-o", str(tmp_path / "so_same")]) == 0
    refused(capsys, ["plot", tmp_path / "id.sto", "--so", tmp_path / "so_other", "-o", tmp_path / "fig1"],
            "--so", "so_other does not go with", "id.sto", "different trials", "m.mot", "other.mot")
    assert main(["plot", str(tmp_path / "id.sto"), "--so", str(tmp_path / "so_same"), "-o", str(tmp_path / "fig2")]) == 0


def test_nmpc_push_that_misses_the_run_is_refused(tmp_path, capsys):
    reference = _motion(tmp_path / "swing.mot", 0.0, 0.6)
    argv = ["nmpc", reference, *SUBJECT, "--horizon", "0.1", "--period", "0.05", "-o", tmp_path / "out"]
    refused(capsys, [*argv, "--push", "leg_r,40,0,0,2.2,2.3"], "--push: acts from 2.2 to 2.3 s, outside the run (0 to 0.6 s)")
    refused(capsys, [*argv, "--push", "leg_r,0,0,40,0.2,0.3"], "--push:", "does no work on the tracked coordinates")
    assert not (tmp_path / "out").exists()


def test_readme_nmpc_push_example_pushes_within_the_run(male):
    """The README's example (0.1: a lateral force on the shank, which only the held joints feel: the
    run was byte-identical to the unpushed one) now does work on the tracked joints."""
    import re

    from conftest import REPO

    from lbmsk.cli.nmpc import parse_push
    from lbmsk.control.nmpc import NMPCProblem, Reference
    from lbmsk.control.plant import _PushTorque
    from lbmsk.model.multibody import build_model
    from lbmsk.muscle.parameters import mtg_parameters

    spec = re.search(r"`--push ([^`]+)`", (REPO / "README.md").read_text(encoding="utf-8")).group(1)
    push = parse_push(spec)
    model = build_model(male)
    time = np.linspace(0.0, 0.6, 61)
    q = np.zeros((61, 20))
    q[:, COORDINATE_NAMES.index("knee_angle_r")] = -0.5
    torque = _PushTorque(model, push)(0.5 * (push.t_start + push.t_end), q[0], np.zeros(20))
    free = [COORDINATE_NAMES.index(c) for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")]
    assert np.abs(torque[free]).max() > 1.0  # N*m
    assert 0.0 <= push.t_start < 0.6  # within a swing reference's span
    NMPCProblem(model, mtg_parameters(male), Reference(time, q), push=push).check()


@pytest.mark.parametrize("argv, words", [
    (["dynamometer", *SUBJECT, "--stiffness", "1e300", "--dof", "KFE"], ["--stiffness", "1e+300", "at most 1e+10"]),
    (["nmpc", "REF", *SUBJECT, "--horizon", "0.2", "--period", "0.01", "--noise", "1e300"], ["--noise", "at most 180 deg"]),
    (["nmpc", "REF", *SUBJECT, "--horizon", "0.2", "--period", "0.01", "--plant-strength", "1e300"],
     ["--plant-strength", "at most 100", "1e+300"]),
    (["so", "MOTION", *SUBJECT, "--solver", "dynamic", "--reserve-weight", "1e300"], ["--reserve-weight", "1e+300"]),
    (["so", "MOTION", *SUBJECT, "--excitation-lowpass", "-1"], ["--excitation-lowpass", "-1"]),
])
def test_absurd_option_values_are_refused_by_name(tmp_path, capsys, argv, words):
    motion = _motion(tmp_path / "m.mot", 0.0, 0.6)
    argv = [str(motion) if a in ("REF", "MOTION") else a for a in argv] + ["-o", str(tmp_path / "out")]
    refused(capsys, argv, *words)


def test_extreme_but_valid_options_print_no_numpy_warning(tmp_path, capsys):
    """Each ran into a numpy/scipy warning or an internal error before: a cutoff of 1e-300 Hz (a
    LinAlgError, exit 1), so's weights at their limit, a servo of 1e300 N*m/rad (LSODA's warning,
    then an AttributeError). Now: a result or a one-line refusal, and no RuntimeWarning."""
    motion = _motion(tmp_path / "m.mot")
    weights = tmp_path / "w.toml"
    weights.write_text("[weights]\nKFE = 1e6\n")
    runs = [
        (["id", motion, *SUBJECT, "--lowpass", "1e-300", "-o", tmp_path / "id1.sto"], 2),
        (["id", motion, *SUBJECT, "--lowpass", "49.9", "-o", tmp_path / "id2.sto"], 0),
        (["so", motion, *SUBJECT, "--weights", weights, "-o", tmp_path / "so"], 0),
        (["dynamometer", *SUBJECT, "--stiffness", "1e300", "--dof", "KFE", "-o", tmp_path / "dyn"], 2),
    ]
    for argv, code in runs:
        capsys.readouterr()
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            assert main([str(a) for a in argv]) == code, capsys.readouterr().err
        err = capsys.readouterr().err
        assert "encountered" not in err and "internal error" not in err and "lsoda" not in err, err
