"""``lbmsk plot`` (lbmsk.report): cycle averaging against closed forms, joint powers against an
independent finite difference, the command end to end on the bundled squat (README's first
command) and on the real Gait2354 walk, the self-contained HTML, bad input, and the dynamometer's
figure."""

from __future__ import annotations

import base64
import re
import shutil

import numpy as np
import pytest
from conftest import REPO

from lbmsk.cli.main import main
from lbmsk.errors import ArgumentError
from lbmsk.io.storage_reader import read_storage
from lbmsk.io.storage_writer import write_storage
from lbmsk.report import cycles as C
from lbmsk.report.figures import grid_shape
from lbmsk.report.trial_data import body_mass_from_metadata, load_trial

README_ID = ("id data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml "
             "-o out/squat_id.sto")


# -- cycle normalisation and averaging --------------------------------------------------------


def test_cycle_mean_and_sd_closed_form():
    """y_k = A_k sin(2 pi (t - s_k) / T_k) + c over cycles of different lengths and sample rates:
    normalised, every cycle is A_k sin(2 pi p) + c, so the mean is mean(A) sin + c and the sample
    SD is std(A, ddof=1) |sin|."""
    amplitudes, offset = np.array([1.0, 2.5, 4.0]), 0.7
    starts, periods, rates = [0.13, 1.41, 2.87], [1.1, 1.3, 0.95], [997.0, 1201.0, 1500.0]
    curves = []
    for a, s, T, rate in zip(amplitudes, starts, periods, rates):
        t = np.arange(s - 0.05, s + T + 0.05, 1.0 / rate)
        y = np.stack([a * np.sin(2 * np.pi * (t - s) / T) + offset, -a * np.ones_like(t)], axis=1)
        curves.append(C.normalise_cycle(t, y, s, s + T))
    avg = C.mean_sd(curves)
    p = avg.percent / 100.0
    assert avg.n == 3 and avg.mean.shape == (101, 2)
    np.testing.assert_allclose(avg.mean[:, 0], amplitudes.mean() * np.sin(2 * np.pi * p) + offset, atol=2e-5)
    np.testing.assert_allclose(avg.sd[:, 0], amplitudes.std(ddof=1) * np.abs(np.sin(2 * np.pi * p)), atol=2e-5)
    np.testing.assert_allclose(avg.mean[:, 1], -amplitudes.mean())
    np.testing.assert_allclose(avg.sd[:, 1], amplitudes.std(ddof=1))
    single = C.mean_sd(curves[:1])
    assert np.all(single.sd == 0.0)


def test_average_cycles_skips_cycles_the_samples_do_not_cover():
    t = np.linspace(0.0, 2.0, 201)
    y = np.sin(t)
    avg = C.average_cycles(t, y, [(0.1, 0.9), (1.0, 1.9), (1.5, 2.5)])
    assert avg.n == 2
    assert C.average_cycles(t, y, [(1.5, 2.5)]) is None
    with pytest.raises(ArgumentError, match="do not cover"):
        C.normalise_cycle(t, y, 1.5, 2.5)


def test_grid_fits_the_panels():
    assert [grid_shape(n) for n in (1, 2, 4, 5, 7, 8, 9)] == [(1, 1), (1, 2), (1, 4), (2, 3), (2, 4), (2, 4), (3, 3)]


def test_figure_grid_and_legend_below_every_panel():
    """Moments of two DoFs: two panels (no empty frames), a per-kg axis, the legend under them all."""
    from lbmsk.report.figures import render
    from lbmsk.report.panels import time_figure
    from lbmsk.report.trial_data import Series, TrialData

    t = np.linspace(0.0, 1.0, 51)
    values = np.stack([np.sin(t), np.cos(t), 2 * t], axis=1)
    trial = TrialData("synthetic", moments=Series(t, values, ("knee_angle_r", "knee_angle_l", "hip_flexion_r"), "N·m"),
                      mass_kg=70.0)
    fig = render(time_figure(trial, "moments"))
    fig.canvas.draw()
    assert [ax.get_title() for ax in fig.axes] == ["hip flexion (+)", "knee extension (+)"]
    legend = fig.legends[0].get_window_extent()
    assert all(legend.y1 <= ax.get_tightbbox().y0 + 1e-6 for ax in fig.axes)
    assert all(any(c.get_ylabel() == "N·m/kg" for c in ax.child_axes) for ax in fig.axes)


def test_body_mass_from_the_header():
    assert body_mass_from_metadata({"subject": "male, 24 yr, 1.8 m, 78 kg, dominant right"}) == 78.0
    assert body_mass_from_metadata({"subject": "female, 22 yr, 1.65 m, 60.5 kg"}) == 60.5
    assert body_mass_from_metadata({"mass": "71.2"}) == 71.2
    assert body_mass_from_metadata({"subject": "unknown"}) is None


# -- the bundled squat ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def squat(tmp_path_factory):
    """README's first command run verbatim in a copy of the repository's examples, then lbmsk so."""
    root = tmp_path_factory.mktemp("squat")
    shutil.copytree(REPO / "data" / "examples", root / "data" / "examples")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        assert main(README_ID.split()) == 0
        assert main(["so", "data/examples/squat.mot", "--loads", "data/examples/squat_loads.xml",
                     "--subject", "data/examples/subject.toml", "-o", "out/squat_so"]) == 0
    return root


def _walk_grf(path, duration=2.0, rate=500.0):
    """A force file whose vertical forces step on and off: right heel strikes at 0.1, 0.9 and 1.7 s
    (toe off 0.6 and 1.4 s), left at 0.5 and 1.3 s (toe off 0.2, 1.0, 1.8 s)."""
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    right = np.where(((t >= 0.1) & (t < 0.6)) | ((t >= 0.9) & (t < 1.4)) | (t >= 1.7), 700.0, 0.0)
    left = np.where((t < 0.2) | ((t >= 0.5) & (t < 1.0)) | ((t >= 1.3) & (t < 1.8)), 700.0, 0.0)
    zeros = np.zeros_like(t)
    columns, data = [], []
    for prefix, fy in (("ground_force_", right), ("1_ground_force_", left)):
        columns += [f"{prefix}v{a}" for a in "xyz"] + [f"{prefix}p{a}" for a in "xyz"]
        data += [zeros, fy, zeros, zeros, zeros, zeros]
    write_storage(path, t, columns, np.stack(data, axis=1), name="steps")
    return path


def test_squat_end_to_end_readme_command(squat, capsys):
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(squat)
        capsys.readouterr()
        assert main(["plot", "out/squat_id.sto", "--so", "out/squat_so", "-o", "out/plots"]) == 0
    out = squat / "out" / "plots"
    names = sorted(p.name for p in out.iterdir())
    assert names == ["activations.png", "moments.png", "powers.png", "report.html"]  # feet never leave the floor: no cycles
    assert "heel strikes none" in capsys.readouterr().out
    page = (out / "report.html").read_text()
    for name in names[:-1]:  # every PNG is in the page, byte for byte
        assert base64.b64encode((out / name).read_bytes()).decode() in page
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", page)
    # the 3D view is the one script, inside its iframe (its page is checked in a browser by tests/unit/report/test_viewer.py)
    assert text.count('<section id="view3d">') == 1
    text = re.sub(r'<section id="view3d">.*?</section>', "", text, flags=re.S)
    assert not re.search(r"(https?:|//|\burl\(|<script|<link)", text)  # no external asset or URL
    assert text.count('src=""') == 3
    assert page.count("<img ") == 3
    # lbmsk recognises its figures and page (a rerun may replace them), and only those
    from lbmsk.io.output_paths import written_by_lbmsk

    assert all(written_by_lbmsk(out / name) for name in names)
    (out / "mine.png").write_bytes((out / "moments.png").read_bytes().replace(b"lbmsk", b"other"))
    assert not written_by_lbmsk(out / "mine.png")


def test_powers_are_moment_times_the_motions_angular_velocity(squat):
    trial = load_trial("squat", squat / "out" / "squat_id.sto", motion=squat / "data" / "examples" / "squat.mot")
    assert trial.mass_kg == 78.0  # from the header's subject
    motion = read_storage(squat / "data" / "examples" / "squat.mot")
    scale = np.pi / 180 if motion.in_degrees else 1.0
    for name in ("knee_angle_r", "hip_flexion_l", "ankle_angle_r"):
        speed = np.gradient(motion.column(name) * scale, motion.time)  # independent: central differences
        expected = trial.moments.column(name) * np.interp(trial.moments.time, motion.time, speed)
        power = trial.powers.column(name)
        inner = slice(5, -5)
        assert np.abs(power - expected)[inner].max() < 0.02 * np.abs(expected).max(), name
        assert np.abs(expected).max() > 1.0  # the squat's joints do work (W)


def test_gait_cycles_from_a_force_file(squat, tmp_path, capsys):
    from lbmsk.report.panels import cycle_figure

    grf = _walk_grf(tmp_path / "steps.mot")
    out = tmp_path / "plots"
    assert main(["plot", str(squat / "out" / "squat_id.sto"), "--so", str(squat / "out" / "squat_so"), "--grf", str(grf),
                 "--no-recorded", "-o", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["activations.png", "activations_cycle.png", "moments.png",
                                                     "moments_cycle.png", "report.html"]
    assert "2 complete cycle(s) (stance 62.5, 62.5 %), 2 inside" in capsys.readouterr().out
    trial = load_trial("squat", squat / "out" / "squat_id.sto", grf=grf, use_recorded=False)
    spec = cycle_figure(trial, "moments")
    right_knee = next(c for c in spec.curves if c.panel == "KFE" and c.label == "right")
    t, knee = trial.moments.time, trial.moments.column("knee_angle_r")
    by_hand = [np.interp(np.linspace(a, b, 101), t, knee) for a, b in ((0.1, 0.9), (0.9, 1.7))]
    np.testing.assert_allclose(right_knee.y, np.mean(by_hand, axis=0), atol=1e-9)
    np.testing.assert_allclose(right_knee.sd, np.std(by_hand, axis=0, ddof=1), atol=1e-9)
    toe_off = [x for panel, x, colour in spec.vlines if panel == "KFE" and colour == "tab:blue"]
    assert toe_off == [pytest.approx(62.5)]  # toe off at 62.5 % of the right cycle
    assert spec.per_kg == 78.0


def test_batch_folder_mean_sd_across_trials(squat, tmp_path):
    """Two trial folders (id.sto as lbmsk batch writes them; the second trial's moments doubled):
    across trials the mean is 1.5 x and the SD 0.5 sqrt(2) x the first trial's cycle mean per kg."""
    from lbmsk.report.inputs import discover
    from lbmsk.report.panels import batch_cycle_figure, cycle_figure

    grf = _walk_grf(tmp_path / "steps.mot")
    stored = read_storage(squat / "out" / "squat_id.sto")
    batch = tmp_path / "batch"
    for name, factor in (("a", 1.0), ("b", 2.0)):
        header = {k: v for k, v in stored.header.items() if k.lower() not in ("version", "nrows", "ncolumns", "indegrees")}
        header["grf_file"] = str(grf)
        header.pop("motion_file", None)  # moments only: fewer figures to draw
        header.pop("loads_file", None)
        write_storage(batch / name / "id.sto", stored.time, stored.column_names, factor * stored.data, header=header)
    found = discover([batch])
    assert [t.name for t in found] == ["a", "b"]
    trials = [load_trial(t.name, t.id_path) for t in found]
    spec = batch_cycle_figure(trials, "moments")
    assert "joint moment (N·m/kg)" == spec.ylabel
    single = load_trial("a", batch / "a" / "id.sto")
    first = next(c for c in cycle_figure(single, "moments").curves if c.panel == "HFE" and c.label == "left")
    across = next(c for c in spec.curves if c.panel == "HFE" and c.label == "left")
    np.testing.assert_allclose(across.y, 1.5 * first.y / 78.0, rtol=1e-12)
    np.testing.assert_allclose(across.sd, np.sqrt(0.5) * np.abs(first.y) / 78.0, rtol=1e-9, atol=1e-12)
    out = tmp_path / "plots"
    assert main(["plot", str(batch), "-o", str(out)]) == 0
    assert {"a_moments.png", "b_moments_cycle.png", "trials_moments_cycle.png", "report.html"} <= {p.name for p in out.iterdir()}


# -- bad input --------------------------------------------------------------------------------


def _one_line_exit_2(capsys, argv):
    capsys.readouterr()
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert err.startswith("lbmsk: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_bad_input_one_line_exit_2_nothing_written(squat, tmp_path, capsys):
    id_sto = str(squat / "out" / "squat_id.sto")
    out = tmp_path / "plots"
    for argv in (["plot", str(tmp_path / "absent.sto"), "-o", str(out)],
                 ["plot", id_sto, "--threshold", "-5", "-o", str(out)],
                 ["plot", id_sto, "--mass", "0", "-o", str(out)],
                 ["plot", id_sto, "--reference", str(squat / "data" / "examples" / "squat.mot"), "-o", str(out)],
                 ["plot", id_sto, "--grf", str(squat / "data" / "examples" / "subject.toml"), "-o", str(out)],
                 ["plot", str(squat / "data" / "examples" / "subject.toml"), "-o", str(out)],
                 ["plot", id_sto, id_sto, "-o", str(out)]):
        _one_line_exit_2(capsys, argv)
        assert not out.exists(), argv
    # a user's own file where a figure would go is never replaced
    out.mkdir()
    (out / "moments.png").write_bytes(b"mine")
    err = _one_line_exit_2(capsys, ["plot", id_sto, "-o", str(out)])
    assert "not written by lbmsk" in err
    assert sorted(p.name for p in out.iterdir()) == ["moments.png"] and (out / "moments.png").read_bytes() == b"mine"


def test_help_ends_with_examples(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "plot " in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(["plot", "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    from _help_examples import examples

    assert "examples:" in text and examples(text)[-1].argv[0] == "plot"  # long ones are continued with a backslash


# -- the real walk ----------------------------------------------------------------------------


# -- the dynamometer figure -------------------------------------------------------------------


@pytest.fixture(scope="module")
def knee_report(male):
    from lbmsk.experiments import dynamometer as D
    from lbmsk.model.multibody import build_model

    return D.run_dynamometer(build_model(male), None, ["knee_angle_r"], directions=("+",), n_angles=3, n_velocities=3)


def test_dynamometer_one_dof_one_axes_legend_clear_of_the_curves_deg_per_s(knee_report):
    from lbmsk.report.dynamometer_figure import dynamometer_figure

    for test in ("isometric", "isokinetic"):
        sweeps = [s for s in knee_report.sweeps if s.test == test]
        fig = dynamometer_figure(knee_report, test, sweeps, "subject")
        assert len(fig.axes) == 1
        fig.canvas.draw()
        ax = fig.axes[0]
        legend, frame = ax.get_legend().get_window_extent(), ax.get_window_extent()
        assert legend.y1 <= frame.y0  # below the data area: it covers no curve
        if test == "isokinetic":
            omega = np.abs(sweeps[0].velocity_ref).max()
            xmax = max(np.abs(line.get_xdata()).max() for line in ax.get_lines() if len(line.get_xdata()) > 2)
            assert xmax == pytest.approx(np.degrees(omega), rel=1e-9)  # deg/s, not rad/s
            assert "deg/s" in ax.get_xlabel()


def test_dynamometer_isometric_writes_no_isokinetic_csv(male, tmp_path, capsys):
    out = tmp_path / "dyn"
    assert main(["dynamometer", "--sex", "male", "--age", "25", "--height", "1.8", "--mass", "80", "--dof", "KFE",
                 "--direction", "pos", "--test", "isometric", "--angles", "3", "-o", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [".lbmsk-outputs.json", "isometric.csv", "isometric.png", "summary.json"]
    from PIL import Image

    with Image.open(out / "isometric.png") as image:  # one panel: a figure sized for one, not a 2 x 4 grid
        assert image.size[0] < 700
