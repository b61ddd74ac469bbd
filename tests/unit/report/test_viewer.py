"""lbmsk view's scene (lbmsk.report.scene) and page (lbmsk.report.viewer_html): poses against closed
forms and Pinocchio's own frames, the drawn page in a real headless browser (WebGL) against an empty
scene, and the refusals (a missing viewer bundle, bad arguments)."""

from __future__ import annotations

import dataclasses
import json
import re
import warnings

import numpy as np
import pytest
from _browser import browser_check
from conftest import REPO
from scipy.spatial.transform import Rotation

from lbmsk.errors import ArgumentError, InputError
from lbmsk.examples import EXAMPLE_SUBJECT
from lbmsk.io.external_loads import read_external_loads
from lbmsk.io.motion import read_motion
from lbmsk.model.lumbar import pelvis_R_upper_body
from lbmsk.model.markers import MarkerTrajectories
from lbmsk.model.multibody import build_model
from lbmsk.model.subject import Subject
from lbmsk.report import viewer_html
from lbmsk.report.gait_events import detect_gait_events, gait_events_from_loads
from lbmsk.report.scene import MIN_DRAWN_FORCE_N, build_scene, cycle_percent, marker_tracks
from lbmsk.report.view_inputs import subject_from_description

EXAMPLES = REPO / "data" / "examples"


@pytest.fixture(scope="module")
def squat():
    model = build_model(EXAMPLE_SUBJECT)
    motion = read_motion(EXAMPLES / "squat.mot", model)
    forces = read_external_loads(EXAMPLES / "squat_loads.xml")
    return model, motion, forces


def _bodies(scene):
    return {body.name: body for body in scene.bodies}


def test_segments_join_at_the_joints(squat):
    """The bottom of each thigh capsule is the knee (the leg frame's origin), the bottom of each leg
    capsule the ankle, at every frame: the shapes sit in their link frames, posed by the motion."""
    model, motion, _ = squat
    bodies = _bodies(build_scene(model, motion))
    for side in ("r", "l"):
        for upper, lower in ((f"thigh_{side}", f"leg_{side}"), (f"leg_{side}", f"foot_{side}")):
            shapes = bodies[upper].shapes
            bottom = min((s["xyz"] for s in shapes if s["kind"] == "sphere"), key=lambda p: p[1])
            ground_bottom = bodies[upper].ground_p + np.einsum("nij,j->ni", bodies[upper].ground_R, bottom)
            gap = np.linalg.norm(ground_bottom - bodies[lower].ground_p, axis=1)
            assert gap.max() < 0.02, (upper, lower, gap.max())  # the knee and ankle centres are on the segment axes
    # Pinocchio's own frame of a landmark, independent of the scene's batch: the right heel at frame 50
    foot = bodies["foot_r"]
    heel = next(lm for lm in model.skeleton.landmarks if lm.name == "r_CAL").position
    assert np.allclose(foot.ground_p[50] + foot.ground_R[50] @ heel, model.frame_position("r_CAL", motion.q[50]), atol=1e-9)


def test_upper_body_follows_the_lumbar_angles(squat):
    """A motion with lumbar angles (Motion.lumbar, optional) turns the upper body about the LJC:
    +0.3 rad extension tips its Y axis backwards to (-sin 0.3, cos 0.3, 0) in the pelvis frame; without
    them it keeps the pelvis's orientation."""
    model, motion, _ = squat
    plain = _bodies(build_scene(model, motion))
    assert np.allclose(plain["upper_body"].ground_R, plain["pelvis"].ground_R)
    leaning = dataclasses.replace(motion)
    leaning.lumbar = np.tile([0.3, 0.0, 0.0], (motion.n_frames, 1))  # the attribute another module adds
    bodies = _bodies(build_scene(model, leaning))
    pelvis_y_axis = np.einsum("nji,nj->ni", bodies["pelvis"].ground_R, bodies["upper_body"].ground_R[:, :, 1])
    assert np.allclose(pelvis_y_axis, [-np.sin(0.3), np.cos(0.3), 0.0], atol=1e-12)
    assert np.allclose(bodies["upper_body"].ground_p, bodies["pelvis"].ground_p)
    twisted = dataclasses.replace(motion)
    twisted.lumbar = np.tile([0.1, -0.2, 0.25], (motion.n_frames, 1))
    bodies = _bodies(build_scene(model, twisted))
    assert np.allclose(bodies["upper_body"].ground_R[7], bodies["pelvis"].ground_R[7] @ pelvis_R_upper_body(np.array([0.1, -0.2, 0.25])))
    twisted.lumbar = np.zeros((motion.n_frames, 2))
    with pytest.raises(ArgumentError, match="motion lumbar"):
        build_scene(model, twisted)


def test_ground_reactions_carry_the_body(squat):
    """Over the whole squat (rest to rest) the drawn vertical forces average the body weight, each
    foot carries half, and the centre of pressure stays under its foot."""
    model, motion, forces = squat
    scene = build_scene(model, motion, forces=forces)
    total = sum(track.ground_force[:, 1] for track in scene.forces)
    weight = EXAMPLE_SUBJECT.mass * 9.80665
    assert abs(total.mean() / weight - 1.0) < 0.02
    bodies = _bodies(scene)
    for track in scene.forces:
        assert track.drawn.all()
        foot = bodies[track.body].ground_p
        assert np.abs(track.ground_p_cop[:, [0, 2]] - foot[:, [0, 2]]).max() < 0.25
    # a load that drops below the contact threshold is not drawn there
    lifted = dataclasses.replace(forces[0], force=forces[0].force * np.where(forces[0].time < 1.0, 1.0, 0.01)[:, None])
    track = build_scene(model, motion, forces=[lifted]).forces[0]
    assert track.drawn[motion.time < 0.99].all() and not track.drawn[motion.time > 1.01].any()
    assert (track.ground_force[~track.drawn, 1] < MIN_DRAWN_FORCE_N).all()


def test_markers_nearest_frame_and_model_places(squat):
    """Measured markers at the nearest marker frame (none interpolated, NaN outside the file and in
    gaps); a landmark marker's model place is Pinocchio's landmark frame."""
    model, motion, _ = squat
    time = np.arange(0.5, 1.5, 0.005)  # twice the motion's rate, part of its time
    path = np.stack([time, np.sin(time), np.cos(time)], axis=1)
    positions = np.stack([path, path + 1.0], axis=1)
    positions[40, 1] = np.nan  # a gap in the second marker
    markers = MarkerTrajectories(time, ("heel", "other"), positions)
    heel = next(lm for lm in model.skeleton.landmarks if lm.name == "r_CAL")
    measured, placed = marker_tracks(model, motion, markers, [("heel", "foot_r", heel.position), ("absent", "foot_r", heel.position)])
    inside = (motion.time >= 0.5) & (motion.time <= 1.495)
    assert np.allclose(measured.ground_p[inside, 0, 0], motion.time[inside], atol=1e-9)  # the same instants: 200 Hz holds 100 Hz's
    assert np.isnan(measured.ground_p[~inside]).all()
    k = int(np.argmin(np.abs(motion.time - time[40])))
    assert np.isnan(measured.ground_p[k, 1]).all() and np.isfinite(measured.ground_p[k, 0]).all()
    assert placed is not None and placed.labels == ("heel",)
    for frame in (0, 100, 200):
        assert np.allclose(placed.ground_p[frame, 0], model.frame_position("r_CAL", motion.q[frame]), atol=1e-12)


def test_cycle_percent_runs_heel_strike_to_heel_strike():
    time = np.arange(0.0, 3.0, 0.01)
    force = np.where((time % 1.0) < 0.6, 700.0, 0.0)
    force[time < 0.2] = 0.0  # the first strike at 0.2 s, then at 1.0 and 2.0 s
    events = {"r": detect_gait_events(time, force, "r")}
    percent = cycle_percent(time, events)["r"]
    assert np.isnan(percent[time < 0.2 - 1e-9]).all() and np.isnan(percent[time >= 2.0 - 1e-9]).all()
    first, second = (time >= 0.2 - 1e-9) & (time < 1.0 - 1e-9), (time >= 1.0 - 1e-9) & (time < 2.0 - 1e-9)
    assert np.allclose(percent[first], 100.0 * (time[first] - 0.2) / 0.8, atol=1e-6)  # 0.2 to 1.0 s
    assert np.allclose(percent[second], 100.0 * (time[second] - 1.0), atol=1e-6)


def test_quaternions_turn_y_onto_the_force():
    directions = np.array([[0.0, 1.0, 0.0], [1.0, 2.0, 0.3], [0.0, -1.0, 0.0], [-0.2, -1.0, 0.5], [0.0, 0.0, 0.0]])
    turned = Rotation.from_quat(viewer_html._y_onto(directions)).apply([0.0, 1.0, 0.0])
    expected = np.array([d / np.linalg.norm(d) if np.linalg.norm(d) else [0.0, 1.0, 0.0] for d in directions])
    assert np.allclose(turned, expected, atol=1e-12)
    rotations = Rotation.from_rotvec(np.outer(np.linspace(0, 6, 50), [0.3, 0.9, -0.2])).as_matrix()
    quats = viewer_html._quaternions(rotations)
    assert np.allclose(Rotation.from_quat(quats).as_matrix(), rotations, atol=1e-12)
    assert (np.sum(quats[1:] * quats[:-1], axis=1) > 0).all()  # no sign flip between frames (slerp takes the short way)


def test_page_is_self_contained(squat):
    model, motion, forces = squat
    scene = build_scene(model, motion, title="squat </script> test", forces=forces, events=gait_events_from_loads(forces))
    page = viewer_html.viewer_page(scene, provenance={"lbmsk_version": "x", "motion_file": "squat.mot"})
    assert page.count("</script>") == 3  # the scene, meshcat's bundle, lbmsk's script: no closing tag inside them
    assert '<meta name="generator" content="lbmsk' in page[:500] and "motion_file=squat.mot" in page[:2000]
    document = json.loads(re.search(r'<script type="application/json" id="lbmsk-scene">(.*?)</script>', page, re.S)[1])
    assert document["title"] == "squat </script> test" and len(document["times"]) == motion.n_frames
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)  # nothing to fetch
    # the shapes sit where segment_visuals puts them: a cylinder's matrix turns three.js's Y axis onto URDF's Z
    leg = next(o for o in document["objects"] if o["path"].endswith("/body/leg_r/0"))["object"]
    matrix = np.array(leg["object"]["matrix"]).reshape(4, 4).T
    assert leg["geometries"][0]["type"] == "CylinderGeometry"
    assert np.allclose(np.abs(matrix[:3, :3] @ [0, 1, 0]), [0, 1, 0], atol=1e-6)  # rpy (pi/2,0,0) then Y onto Z: along Y again


def test_missing_viewer_says_how_to_install(monkeypatch):
    real = viewer_html.importlib.util.find_spec
    monkeypatch.setattr(viewer_html.importlib.util, "find_spec", lambda name, *a: None if name == "meshcat" else real(name, *a))
    with pytest.raises(InputError, match=r"pip install 'lbmsk\[view\]'"):
        viewer_html.require_viewer()


def test_subject_from_header_description():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subjects = [EXAMPLE_SUBJECT, Subject("female", 31.5, 1.62, 58.25, dominant="left", workouts_per_week=3, skin_temperature=31.0),
                    Subject.from_mapping({"sex": "male", "age": 25, "height": 1.75, "mass": 72.6,
                                          "segment_scale": {"thigh_r": 1.0312, "leg_l": 0.9876}}, source="test")]
    # deferred for start-up: lbmsk.io.result_origin 1 ms
    from lbmsk.io.result_origin import subject_sha256

    for subject in subjects:
        assert subject_from_description(subject.describe(), subject_sha256(subject)) == subject
    with pytest.raises(InputError, match="does not give back"):
        subject_from_description(subjects[0].describe(), subject_sha256(subjects[1]))
    with pytest.raises(InputError, match="not an lbmsk subject description"):
        subject_from_description("subject01, 72.6 kg")


def test_page_draws_the_skeleton_in_a_browser(squat, tmp_path):
    """In headless Chromium (WebGL): no page or console error, no request leaves the file, and the
    skeleton covers a visible part of the screen more than the same page with no segment shapes."""
    model, motion, forces = squat
    scene = build_scene(model, motion, title="squat", forces=forces)
    empty = dataclasses.replace(scene, bodies=[dataclasses.replace(b, shapes=[]) for b in scene.bodies], forces=[])
    full_page, empty_page = tmp_path / "squat.html", tmp_path / "empty.html"
    full_page.write_text(viewer_html.viewer_page(scene), encoding="utf-8")
    empty_page.write_text(viewer_html.viewer_page(empty), encoding="utf-8")
    full, bare = browser_check(full_page, tmp_path / "squat.png"), browser_check(empty_page, tmp_path / "empty.png")
    for report in (full, bare):
        assert report["page_errors"] == [] and report["console_errors"] == [] and report["outside_requests"] == [], report
        assert report["webgl"] and report["canvases"] >= 1
    drawn, background = full["pixels"]["non_background_fraction"], bare["pixels"]["non_background_fraction"]
    assert drawn > background + 0.015, (drawn, background)


def test_isb_ground_hangs_y_up_in_meshcat():
    """meshcat's world is Z up (its camera frame turns Z up to three.js's Y up): the scene's root turns
    ISB Y (up) onto meshcat's Z, keeps X (anterior) and sends Z (right) to -Y, a proper rotation; the
    camera frame then has ISB coordinates (what the page's camera presets assume)."""
    turn = np.array(viewer_html._ISB_IN_MESHCAT, dtype=float).reshape(4, 4).T  # column-major, as three.js reads it
    assert np.allclose(turn[:3, :3] @ [0, 1, 0], [0, 0, 1]) and np.allclose(turn[:3, :3] @ [1, 0, 0], [1, 0, 0])
    assert np.allclose(turn[:3, :3] @ [0, 0, 1], [0, -1, 0]) and np.isclose(np.linalg.det(turn[:3, :3]), 1.0)
    meshcat_camera_frame = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # meshcat's Cameras/default/rotated
    assert np.allclose(meshcat_camera_frame.T @ turn[:3, :3], np.eye(3), atol=1e-12)
