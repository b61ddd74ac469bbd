"""The 3D viewer page of ``lbmsk view``: one self-contained HTML file that plays a :class:`Scene`
(:mod:`lbmsk.report.scene`) in meshcat, the Pinocchio ecosystem's WebGL viewer (three.js).

The page inlines meshcat's compiled viewer (``meshcat/viewer/dist/main.min.js`` of the PyPI
``meshcat`` package, the ``view`` extra: ``pip install 'lbmsk[view]'``; the file is found without
importing meshcat, whose Python side needs a zmq server we do not run), the scene as JSON, and a
little script that feeds the scene to the viewer through its own command interface
(``viewer.handle_command``: ``set_object`` with three.js object JSON, ``set_transform``,
``set_property``, ``set_animation`` with three.js keyframe tracks), exactly the commands
meshcat-python sends over its socket, and adds the controls meshcat lacks: play/pause, a frame
scrubber, speed, front/side/top cameras, following the pelvis, and the time and % gait cycle.
No request leaves the file: it opens offline and can be mailed.

meshcat's world is Z up; lbmsk's ground (ISB) is Y up: the scene hangs under one node turned +90 deg
about X, so that ISB Y is meshcat's Z, the floor (ISB y = 0) is meshcat's grid (0.5 m squares), and
meshcat's camera frame (which turns Z up back to Y up) has ISB coordinates.
"""

from __future__ import annotations

import html
import importlib.util
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from lbmsk._version import __version__
from lbmsk.errors import InputError
from lbmsk.model.upper_body import UPPER_BODY_LINK
from lbmsk.report.scene import ARROW_M_PER_N, BodyTrack, Scene

INSTALL_HINT = "the 3D viewer needs meshcat's viewer bundle: pip install 'lbmsk[view]' (PyPI meshcat)"
GENERATOR = "lbmsk"  # <meta name="generator">: lbmsk may replace the pages it wrote
ROOT = "/meshcat/lbmsk"
# ISB ground (Y up) in meshcat's world (Z up): +90 deg about X, column-major as three.js reads it.
_ISB_IN_MESHCAT = [1, 0, 0, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1]

BONE = 0xE8DCC8
REFERENCE = 0x3F7FD0
MEASURED_MARKER = 0xF05A28
MODEL_MARKER = 0x1B9E77
FORCE = 0x2CA02C
MARKER_RADIUS_M = 0.012
MODEL_MARKER_SIZE_M = 0.018  # model markers are cubes: told apart from the measured spheres where they meet
REFERENCE_THICKNESS = 1.15
ARROW_RADIUS_M = 0.008
ARROW_HEAD_M = (0.022, 0.06)  # cone radius and height


def meshcat_bundle_path() -> Path:
    """The compiled meshcat viewer of the installed ``meshcat`` package (not imported: its
    ``__init__`` loads zmq, tornado and IPython). InputError (exit 2) with the install hint when absent."""
    spec = importlib.util.find_spec("meshcat")
    folders = list(spec.submodule_search_locations or []) if spec is not None else []
    for folder in folders:
        path = Path(folder) / "viewer" / "dist" / "main.min.js"
        if path.is_file():
            return path
    raise InputError(INSTALL_HINT)


def require_viewer() -> str:
    """The viewer bundle's text (call before any work: a missing extra fails fast)."""
    path = meshcat_bundle_path()
    text = path.read_text(encoding="utf-8")
    if "MeshCat" not in text:
        raise InputError(f"{path}: is not meshcat's viewer bundle ({INSTALL_HINT})")
    return text.replace("</script", "<\\/script")


# -- three.js object JSON (meshcat's set_object payload) ---------------------------------------------


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _column_major(rotation: np.ndarray, translation: Sequence[float]) -> list[float]:
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = np.asarray(translation, dtype=float)
    return [round(float(x), 6) for x in matrix.T.ravel()]


# three.js cylinders lie along their Y axis, URDF's along Z: Rx(+90 deg) turns Y onto Z.
_Y_ONTO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


class _Objects:
    """Builds set_object payloads with deterministic uuids (the same scene gives the same bytes)."""

    def __init__(self) -> None:
        self.count = 0

    def uid(self, kind: str) -> str:
        self.count += 1
        return f"lbmsk-{kind}-{self.count}"

    def mesh(self, geometry: dict, colour: int, opacity: float, matrix: list[float]) -> dict:
        geometry = {"uuid": self.uid("geometry"), **geometry}
        material = {"uuid": self.uid("material"), "type": "MeshPhongMaterial", "color": colour, "reflectivity": 0.5,
                    "side": 2, "transparent": opacity < 1.0, "opacity": opacity, "depthWrite": opacity >= 1.0}
        return {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [geometry], "materials": [material],
                "object": {"uuid": self.uid("object"), "type": "Mesh", "geometry": geometry["uuid"],
                           "material": material["uuid"], "matrix": matrix}}

    def shape(self, shape: dict, colour: int, opacity: float) -> dict:
        """A ``segment_visuals`` shape (URDF box, sphere or cylinder) in its link frame."""
        rotation = _rpy_matrix(shape["rpy"])
        kind = shape["kind"]
        if kind == "box":
            sx, sy, sz = (float(v) for v in shape["size"])
            geometry = {"type": "BoxGeometry", "width": sx, "height": sy, "depth": sz}
        elif kind == "sphere":
            geometry = {"type": "SphereGeometry", "radius": float(shape["radius"]), "widthSegments": 20, "heightSegments": 14}
        elif kind == "cylinder":
            radius = float(shape["radius"])
            geometry = {"type": "CylinderGeometry", "radiusTop": radius, "radiusBottom": radius,
                        "height": float(shape["length"]), "radialSegments": 24}
            rotation = rotation @ _Y_ONTO_Z
        else:
            raise InputError(f"segment visual of unknown kind '{kind}'")
        return self.mesh(geometry, colour, opacity, _column_major(rotation, shape["xyz"]))


# -- animation tracks (three.js KeyframeTrack JSON: meshcat's set_animation payload) ------------------


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(n, 4) x, y, z, w of (n, 3, 3) rotations, signs continuous from frame to frame."""
    # deferred for start-up: scipy.spatial.transform 60 ms
    from scipy.spatial.transform import Rotation

    quats = Rotation.from_matrix(rotations).as_quat()
    for k in range(1, quats.shape[0]):
        if np.dot(quats[k], quats[k - 1]) < 0.0:
            quats[k] = -quats[k]
    return quats


def _y_onto(direction: np.ndarray) -> np.ndarray:
    """(n, 4) x, y, z, w quaternions turning +Y onto each row of ``direction`` (n, 3) (+Y for a zero row)."""
    norm = np.linalg.norm(direction, axis=1, keepdims=True)
    u = np.where(norm > 1e-12, direction / np.maximum(norm, 1e-12), np.array([0.0, 1.0, 0.0]))
    quats = np.column_stack([u[:, 2], np.zeros(len(u)), -u[:, 0], 1.0 + u[:, 1]])  # (e_y x u, 1 + e_y . u)
    size = np.linalg.norm(quats, axis=1)
    down = size < 1e-9  # straight down: half a turn about X
    quats[down] = [1.0, 0.0, 0.0, 0.0]
    size[down] = 1.0
    return quats / size[:, None]


def _flat(values: np.ndarray, digits: int) -> list[float]:
    return [float(v) for v in np.round(np.asarray(values, dtype=float), digits).ravel()]


def _node(path: str, position: np.ndarray, quaternion: np.ndarray | None = None, scale: np.ndarray | None = None,
          visible: np.ndarray | None = None) -> dict:
    """One animated node: per-frame position (m, ISB), orientation, scale and visibility."""
    node: dict = {"path": path, "position": _flat(position, 4)}
    if quaternion is not None:
        node["quaternion"] = _flat(quaternion, 5)
    if scale is not None:
        node["scale"] = _flat(scale, 4)
    if visible is not None and not np.all(visible):
        node["visible"] = [bool(v) for v in visible]
    return node


def _inflated(shape: dict, factor: float) -> dict:
    """A shape ``factor`` times as thick (radius; a box in every direction), about the same axis."""
    out = dict(shape)
    if "radius" in out:
        out["radius"] = factor * float(out["radius"])
    if "size" in out:
        out["size"] = [factor * float(v) for v in out["size"]]
    return out


def _body_nodes(objects: _Objects, bodies: Sequence[BodyTrack], prefix: str, colour: int, opacity: float,
                visible: np.ndarray | None = None, thickness: float = 1.0) -> tuple[list[dict], list[dict]]:
    shapes, nodes = [], []
    for body in bodies:
        path = f"{ROOT}/{prefix}/{body.name}"
        for k, shape in enumerate(body.shapes):
            shapes.append({"path": f"{path}/{k}", "object": objects.shape(_inflated(shape, thickness), colour, opacity)})
        nodes.append(_node(path, body.ground_p, _quaternions(body.ground_R), visible=visible))
    return shapes, nodes


def _point_nodes(objects: _Objects, labels: Sequence[str], ground_p: np.ndarray, prefix: str, colour: int,
                 geometry: dict) -> tuple[list[dict], list[dict]]:
    shapes, nodes = [], []
    for j, label in enumerate(labels):
        track = ground_p[:, j]
        present = np.all(np.isfinite(track), axis=1)
        if not present.any():
            continue
        filled = track.copy()
        filled[~present] = track[present][0]  # hidden there; any finite place will do
        path = f"{ROOT}/{prefix}/{j}"
        shapes.append({"path": f"{path}/ball", "object": objects.mesh(geometry, colour, 1.0, _column_major(np.eye(3), (0, 0, 0)))})
        node = _node(path, filled, visible=present)
        node["label"] = label
        nodes.append(node)
    return shapes, nodes


def _force_nodes(objects: _Objects, scene: Scene) -> tuple[list[dict], list[dict]]:
    shapes, nodes = [], []
    head_radius, head_height = ARROW_HEAD_M
    for i, load in enumerate(scene.forces):
        shaft, head = f"{ROOT}/forces/{i}/shaft", f"{ROOT}/forces/{i}/head"
        cylinder = {"type": "CylinderGeometry", "radiusTop": ARROW_RADIUS_M, "radiusBottom": ARROW_RADIUS_M, "height": 1.0,
                    "radialSegments": 12}
        cone = {"type": "ConeGeometry", "radius": head_radius, "height": head_height, "radialSegments": 16}
        # the shaft's unit cylinder from the node origin up its Y axis (scaled to the force), the head at its tip
        shapes.append({"path": f"{shaft}/mesh", "object": objects.mesh(cylinder, FORCE, 1.0, _column_major(np.eye(3), (0, 0.5, 0)))})
        shapes.append({"path": f"{head}/mesh", "object": objects.mesh(cone, FORCE, 1.0,
                                                                     _column_major(np.eye(3), (0, 0.5 * head_height, 0)))})
        cop = np.where(np.isfinite(load.ground_p_cop), load.ground_p_cop, 0.0)
        length = np.maximum(np.linalg.norm(load.ground_force, axis=1) * ARROW_M_PER_N, 1e-4)
        turn = _y_onto(load.ground_force)
        scale = np.column_stack([np.ones_like(length), length, np.ones_like(length)])
        tip = cop + load.ground_force * ARROW_M_PER_N
        nodes.append(_node(shaft, cop, turn, scale, visible=load.drawn))
        nodes.append(_node(head, tip, turn, visible=load.drawn))
    return shapes, nodes


def _axes(objects: _Objects) -> list[dict]:
    """ISB ground axes at the origin: X anterior red, Y up green, Z right blue (0.25 m)."""
    out = []
    length, radius = 0.25, 0.006
    for axis, colour, rotation in (("x", 0xD62728, np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]])),  # Y onto X
                                   ("y", 0x2CA02C, np.eye(3)),
                                   ("z", 0x1F77B4, _Y_ONTO_Z)):
        tip = rotation @ np.array([0.0, 0.5 * length, 0.0])
        geometry = {"type": "CylinderGeometry", "radiusTop": radius, "radiusBottom": radius, "height": length,
                    "radialSegments": 8}
        out.append({"path": f"{ROOT}/axes/{axis}", "object": objects.mesh(geometry, colour, 1.0, _column_major(rotation, tip))})
    return out


def _floor(objects: _Objects, scene: Scene, spacing_m: float = 0.5, margin_m: float = 1.0) -> dict:
    """A floor grid (ISB y = 0) of ``spacing_m`` squares under the motion's footprint and ``margin_m``
    around it. meshcat's own grid (20 m) is hidden: its far lines pass behind the camera, which some
    software renderers drop, and a walk needs the floor where it walks, not 10 m of it."""
    origins = np.concatenate([body.ground_p for body in scene.bodies])
    low = np.floor((origins.min(axis=0) - margin_m) / spacing_m) * spacing_m
    high = np.ceil((origins.max(axis=0) + margin_m) / spacing_m) * spacing_m
    points: list[float] = []
    for x in np.arange(low[0], high[0] + 0.5 * spacing_m, spacing_m):
        points += [float(x), 0.0, float(low[2]), float(x), 0.0, float(high[2])]
    for z in np.arange(low[2], high[2] + 0.5 * spacing_m, spacing_m):
        points += [float(low[0]), 0.0, float(z), float(high[0]), 0.0, float(z)]
    geometry = {"uuid": objects.uid("geometry"), "type": "BufferGeometry",
                "data": {"attributes": {"position": {"itemSize": 3, "type": "Float32Array", "normalized": False,
                                                     "array": [round(v, 4) for v in points]}}}}
    material = {"uuid": objects.uid("material"), "type": "LineBasicMaterial", "color": 0x9A9A9A, "linewidth": 1}
    return {"path": f"{ROOT}/floor", "object": {
        "metadata": {"version": 4.5, "type": "Object"}, "geometries": [geometry], "materials": [material],
        "object": {"uuid": objects.uid("object"), "type": "LineSegments", "geometry": geometry["uuid"],
                   "material": material["uuid"], "matrix": _column_major(np.eye(3), (0, 0, 0))}}}


def _view(scene: Scene) -> dict:
    """Where the cameras look: the middle of the segments' path (m, ISB), and from how far."""
    origins = np.concatenate([body.ground_p for body in scene.bodies])
    low, high = origins.min(axis=0), origins.max(axis=0)
    centre = 0.5 * (low + high)
    # the middle of the body: the upper body's frame is at the pelvis, the lower body's highest origin too
    upper = any(body.name == UPPER_BODY_LINK for body in scene.bodies)
    centre[1] = (0.9 if upper else 0.5) * high[1]
    extent = float(max(high[0] - low[0], high[2] - low[2]) + high[1])
    return {"centre": _flat(centre, 4), "distance": round(max(2.0, 1.25 * extent), 3)}


def scene_document(scene: Scene) -> dict:
    """The JSON the page's script reads: times (s from the first frame), the shapes, the animated
    nodes, the camera's centre and distance, the gait cycle per frame, and the legend."""
    objects = _Objects()
    shapes, nodes = _body_nodes(objects, scene.bodies, "body", BONE, 1.0)
    legend = [("skeleton", BONE)]
    if scene.reference_bodies:
        # a translucent shell a little thicker than the skeleton: where the two agree it wraps it (no
        # coincident surfaces flickering in the depth test), where they differ it stands apart
        more, more_nodes = _body_nodes(objects, scene.reference_bodies, "reference", REFERENCE, 0.4, scene.reference_shown,
                                       REFERENCE_THICKNESS)
        shapes += more
        nodes += more_nodes
        legend.append((f"reference {scene.reference_name}".strip(), REFERENCE))
    if scene.markers is not None:
        sphere = {"type": "SphereGeometry", "radius": MARKER_RADIUS_M, "widthSegments": 12, "heightSegments": 8}
        more, more_nodes = _point_nodes(objects, scene.markers.labels, scene.markers.ground_p, "markers", MEASURED_MARKER,
                                        sphere)
        shapes += more
        nodes += more_nodes
        legend.append((f"measured markers ({len(more_nodes)}, spheres)", MEASURED_MARKER))
    if scene.model_markers is not None:
        cube = {"type": "BoxGeometry", "width": MODEL_MARKER_SIZE_M, "height": MODEL_MARKER_SIZE_M, "depth": MODEL_MARKER_SIZE_M}
        more, more_nodes = _point_nodes(objects, scene.model_markers.labels, scene.model_markers.ground_p, "model_markers",
                                        MODEL_MARKER, cube)
        shapes += more
        nodes += more_nodes
        legend.append((f"their places on the model ({len(more_nodes)}, cubes)", MODEL_MARKER))
    if scene.forces:
        more, more_nodes = _force_nodes(objects, scene)
        shapes += more
        nodes += more_nodes
        legend.append((f"ground reactions at the centre of pressure ({1 / ARROW_M_PER_N:g} N per m)", FORCE))
    shapes += _axes(objects) + [_floor(objects, scene)]
    pelvis = next(body for body in scene.bodies if body.name == "pelvis")
    cycle = {side: [None if not np.isfinite(p) else round(float(p), 1) for p in percent]
             for side, percent in scene.cycle_percent.items()}
    return {"title": scene.title, "subtitle": scene.subtitle, "t0": float(scene.time[0]), "times": _flat(scene.time - scene.time[0], 6),
            "objects": shapes, "nodes": nodes, "view": _view(scene), "follow": _flat(pelvis.ground_p, 4),
            "cycle": cycle, "legend": [[text, f"#{colour:06x}"] for text, colour in legend], "notes": list(scene.notes)}


_STYLE = """
body{margin:0;overflow:hidden;font-family:sans-serif}
#meshcat-pane{width:100vw;height:100vh;overflow:hidden}
#lbmsk-bar{position:absolute;left:0;right:0;bottom:0;padding:6px 10px;background:rgba(255,255,255,.88);
 display:flex;gap:8px;align-items:center;font-size:13px;border-top:1px solid #ccc}
#lbmsk-bar input[type=range]{flex:1}
#lbmsk-bar button{font-size:13px;padding:2px 8px}
#lbmsk-info{position:absolute;left:10px;top:8px;background:rgba(255,255,255,.85);padding:6px 10px;font-size:13px;
 border-radius:4px;max-width:45vw}
#lbmsk-info h1{font-size:15px;margin:0 0 4px 0}
#lbmsk-subtitle{color:#555;margin-bottom:4px}
#lbmsk-info details{max-height:30vh;overflow:auto;color:#555}
#lbmsk-clock{font-size:16px;font-weight:bold;font-variant-numeric:tabular-nums}
.lbmsk-swatch{display:inline-block;width:10px;height:10px;margin-right:5px;border:1px solid #888}
"""

_CONTROLS = """
<div id="lbmsk-info"><h1 id="lbmsk-title"></h1><div id="lbmsk-subtitle"></div><div id="lbmsk-clock"></div><div id="lbmsk-cycle"></div>
<div id="lbmsk-legend"></div></div>
<div id="lbmsk-bar">
<button id="lbmsk-play" title="play / pause (space)">pause</button>
<input id="lbmsk-scrub" type="range" min="0" value="0" step="1" title="frame">
<label>speed <select id="lbmsk-speed"><option>0.1</option><option>0.25</option><option>0.5</option>
<option selected>1</option><option>2</option></select></label>
<button data-view="front">front</button><button data-view="side">side</button><button data-view="top">top</button>
<button data-view="oblique">3/4</button>
<label><input id="lbmsk-follow" type="checkbox"> follow pelvis</label>
</div>
"""

# The page's own script: the scene into meshcat's command interface, then the controls around it.
_SCRIPT = r"""
(function () {
const S = JSON.parse(document.getElementById("lbmsk-scene").textContent);
const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
window.lbmskViewer = viewer;
const ROOT = "%(root)s";
viewer.handle_command({type: "set_transform", path: ROOT, matrix: %(isb)s});
viewer.handle_command({type: "set_property", path: "/Axes", property: "visible", value: false});
viewer.handle_command({type: "set_property", path: "/Grid", property: "visible", value: false});
viewer.handle_command({type: "set_property", path: "/Background", property: "top_color", value: [0.97, 0.97, 0.97]});
viewer.handle_command({type: "set_property", path: "/Background", property: "bottom_color", value: [0.97, 0.97, 0.97]});
for (const item of S.objects) viewer.handle_command({type: "set_object", path: item.path, object: item.object});
const times = S.times, n = times.length, duration = n > 1 ? times[n - 1] : 0;
const animations = S.nodes.map(node => {
  const tracks = [{name: ".position", type: "vector3", times: times, values: node.position}];
  if (node.quaternion) tracks.push({name: ".quaternion", type: "quaternion", times: times, values: node.quaternion});
  if (node.scale) tracks.push({name: ".scale", type: "vector3", times: times, values: node.scale});
  if (node.visible) tracks.push({name: ".visible", type: "bool", times: times, values: node.visible});
  return {path: node.path, clip: {fps: 1, name: "default", tracks: tracks}};  // fps 1: the track times are s
});
viewer.handle_command({type: "set_animation", animations: animations, options: {play: true, repetitions: Infinity}});
const animator = viewer.animator;
function now() { return animator.actions.reduce((t, a) => Math.max(t, a.time), 0); }
function frameAt(t) {  // the last frame at or before t
  let lo = 0, hi = n - 1;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (times[mid] <= t + 1e-9) lo = mid; else hi = mid - 1; }
  return lo;
}
const $ = id => document.getElementById(id);
$("lbmsk-title").textContent = S.title;
$("lbmsk-subtitle").textContent = S.subtitle;
$("lbmsk-legend").innerHTML = S.legend.map(([text, colour]) =>
  '<div><span class="lbmsk-swatch" style="background:' + colour + '"></span>' + text.replace(/</g, "&lt;") + "</div>").join("")
  + (S.notes.length ? "<details><summary>notes (" + S.notes.length + ")</summary>"
     + S.notes.map(note => "<div>" + note.replace(/</g, "&lt;") + "</div>").join("") + "</details>" : "");
const scrub = $("lbmsk-scrub"), play = $("lbmsk-play"), speed = $("lbmsk-speed"), follow = $("lbmsk-follow");
scrub.max = String(n - 1);
function setPlaying(on) { if (on) animator.play(); else animator.pause(); play.textContent = on ? "pause" : "play"; }
function seekFrame(k) { animator.seek(times[k]); }
play.onclick = () => setPlaying(!animator.playing);
scrub.oninput = () => { setPlaying(false); seekFrame(Number(scrub.value)); };
speed.onchange = () => { animator.mixer.timeScale = Number(speed.value); };
window.addEventListener("keydown", e => { if (e.code === "Space" && e.target.tagName !== "INPUT") { e.preventDefault(); play.onclick(); } });
const centre = S.view.centre, distance = S.view.distance;
const directions = {front: [1, 0, 0], side: [0, 0, 1], top: [-0.001, 1, 0], oblique: [0.55, 0.3, 0.78]};
let anchor = S.follow.slice(0, 3);
function look(name) {
  const d = directions[name], size = Math.hypot(d[0], d[1], d[2]);
  let c = centre.slice();
  if (follow.checked) { const k = frameAt(now()); c = [S.follow[3 * k], centre[1], S.follow[3 * k + 2]]; anchor = S.follow.slice(3 * k, 3 * k + 3); }
  viewer.camera.position.set(c[0] + distance * d[0] / size, c[1] + distance * d[1] / size, c[2] + distance * d[2] / size);
  viewer.controls.target.set(c[0], c[1], c[2]);
  viewer.controls.update();
  viewer.set_dirty();
}
document.querySelectorAll("#lbmsk-bar [data-view]").forEach(b => { b.onclick = () => look(b.dataset.view); });
follow.onchange = () => { const k = frameAt(now()); anchor = S.follow.slice(3 * k, 3 * k + 3); };
look("oblique");
function percent(side, k) { const v = S.cycle[side] ? S.cycle[side][k] : null; return v === null || v === undefined ? "-" : v.toFixed(0) + " %%"; }
function tick() {
  const k = frameAt(now());
  $("lbmsk-clock").textContent = "t = " + (S.t0 + times[k]).toFixed(3) + " s   frame " + (k + 1) + " / " + n;
  const sides = Object.keys(S.cycle);
  $("lbmsk-cycle").textContent = sides.length ? "gait cycle: " + sides.map(s => (s === "r" ? "right " : "left ") + percent(s, k)).join(", ")
                                               : "gait cycle: no ground reactions given";
  if (document.activeElement !== scrub) scrub.value = String(k);
  if (follow.checked) {
    const p = S.follow.slice(3 * k, 3 * k + 3), dx = p[0] - anchor[0], dz = p[2] - anchor[2];
    if (dx !== 0 || dz !== 0) {
      viewer.camera.position.x += dx; viewer.camera.position.z += dz;
      viewer.controls.target.x += dx; viewer.controls.target.z += dz;
      viewer.set_dirty();
    }
    anchor = p;
  }
  requestAnimationFrame(tick);
}
tick();
})();
"""


def _json_script(document: dict) -> str:
    # "</" cannot close the script element when escaped; JSON reads "<\/" as "</"
    return json.dumps(document, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def _provenance_comment(items: Mapping[str, object]) -> str:
    """The provenance header (lbmsk.outputs.provenance) as an HTML comment, one key=value a line."""
    lines = [f"{key}={' '.join(str(value).split())}".replace("--", "- -") for key, value in items.items()]
    return "<!-- lbmsk provenance\n" + "\n".join(lines) + "\n-->"


def viewer_page(scene: Scene, viewer_js: str | None = None, provenance: Mapping[str, object] | None = None) -> str:
    """The self-contained page of a scene; ``viewer_js`` is :func:`require_viewer`'s text (read here
    when not given); ``provenance`` (lbmsk version, subject, inputs and their SHA-256) is written as
    a comment in the page's head."""
    bundle = require_viewer() if viewer_js is None else viewer_js
    script = _SCRIPT % {"root": ROOT, "isb": json.dumps(_ISB_IN_MESHCAT)}
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f'<meta name="generator" content="{GENERATOR} {html.escape(__version__)}">',
        _provenance_comment(provenance or {"lbmsk_version": __version__}),
        f"<title>{html.escape(scene.title)}</title><style>{_STYLE}</style></head><body>",
        '<div id="meshcat-pane"></div>',
        _CONTROLS,
        f'<script type="application/json" id="lbmsk-scene">{_json_script(scene_document(scene))}</script>',
        "<!-- 3D viewer: meshcat (MIT licence, github.com/meshcat-dev/meshcat), inlined from the installed meshcat package -->",
        f"<script>{bundle}</script>",
        f"<script>{script}</script>",
        "</body></html>",
    ]) + "\n"


def viewer_iframe(page: str, height_px: int = 620) -> str:
    """The page as an ``<iframe srcdoc>`` for another page (``lbmsk plot``'s report.html): its
    script and key handlers stay inside the frame."""
    return (f'<iframe title="3D viewer" style="width:100%;height:{int(height_px)}px;border:1px solid #ccc" '
            f'srcdoc="{html.escape(page, quote=True)}"></iframe>')


def write_viewer(path: str | os.PathLike[str], page: str) -> Path:
    """Write the page atomically (all or nothing: a full disk or Ctrl-C leaves no partial file)."""
    # deferred for start-up: lbmsk.io.atomic 3 ms
    from lbmsk.io.atomic import atomic_write_text

    atomic_write_text(path, page)
    return Path(path)


__all__ = ["INSTALL_HINT", "meshcat_bundle_path", "require_viewer", "scene_document", "viewer_iframe", "viewer_page",
           "write_viewer"]
