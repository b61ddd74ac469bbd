"""Are the ground reactions physically those of this body and this motion? Checked before any
inverse dynamics, so that swapped feet, a centre of pressure in mm, forces in kN or with the wrong
sign, or a wrong subject mass are refused instead of giving plausible-looking wrong moments.

Two checks, each overruled by its own name in ``accept`` (the CLI's ``--allow-*`` options):

- ``"cop_off_foot"``: while a load on a foot exceeds ``CONTACT_FORCE_N`` (50 N), its centre of
  pressure lies within ``MAX_COP_FOOT_DISTANCE_M`` (0.3 m), horizontally in ground (X, Z), of that
  foot's heel-toe segment (landmarks CAL and TTII of Table 2, placed by forward kinematics of the
  motion). Swapped feet put the COP a step length (~0.6 m) away; a COP in mm, metres away.
- ``"grf_vs_weight"``: the vertical force of every loaded foot points up (+Y, ground); the feet's
  summed vertical force reaches 10 % of body weight somewhere and stays under 10 body weights
  (forces in kN or mN); and where the plates carry both feet (each foot loaded somewhere, the sum
  above 50 N in 90 % of the frames) its mean over the trial is body weight (subject mass x g) within
  25 %, whether or not the model carries the upper body (measured loads carry the whole body; loads
  made for the lower-body model alone are refused too). A single-plate trial, or a window with
  flight phases, is not judged by its mean.

The figures (worst COP-foot distance, mean vertical force over body weight) are returned as a
:class:`LoadPlausibility`, whose ``notes`` say what was overruled."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Sequence

import numpy as np
import pinocchio as pin

from lbmsk.errors import ArgumentError, ImplausibleLoadsError
from lbmsk.model.loads import ExternalForce
from lbmsk.model.multibody import Model

__all__ = ["LOAD_CHECKS", "LoadPlausibility", "check_load_plausibility"]

LOAD_CHECKS = {"cop_off_foot": "--allow-cop-off-foot", "grf_vs_weight": "--allow-grf-vs-weight"}
CONTACT_FORCE_N = 50.0  # |F| above which a load is a foot contact with a meaningful COP
MAX_COP_FOOT_DISTANCE_M = 0.3
BODY_WEIGHT_TOLERANCE = 0.25
BOTH_FEET_FRAME_SHARE = 0.9  # share of frames with the summed vertical force above CONTACT_FORCE_N
MIN_PEAK_BODY_WEIGHTS = 0.1  # no standing or walking body is carried by less, anywhere in a trial
MAX_PEAK_BODY_WEIGHTS = 10.0  # nor pushed by more (drop landings reach ~6)
HEEL, TOE = "CAL", "TTII"


@dataclasses.dataclass(frozen=True)
class LoadPlausibility:
    """The figures of the checks: ``max_cop_foot_distance_m`` (worst loaded sample over the foot
    loads with a point, None if none), ``mean_vertical_over_weight`` (None where the plates do not
    carry both feet), ``peak_vertical_over_weight``; ``overruled``: the checks ``accept`` silenced
    that would have refused; ``notes``: one line each."""

    max_cop_foot_distance_m: float | None
    mean_vertical_over_weight: float | None
    peak_vertical_over_weight: float | None
    overruled: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()


def _accepted(accept: Collection[str]) -> frozenset[str]:
    if isinstance(accept, str):
        accept = (accept,)
    unknown = sorted(set(accept) - set(LOAD_CHECKS))
    if unknown:
        raise ArgumentError("accept_loads", f"unknown check(s) {', '.join(unknown)} (expected {', '.join(LOAD_CHECKS)})")
    return frozenset(accept)


def _label(load: ExternalForce, what: str) -> str:
    source = f"{load.source}: " if getattr(load, "source", None) else ""
    return f"{source}load '{load.name}' on {load.body} ({what})"


def foot_segments(model: Model, time: np.ndarray, q: np.ndarray, bodies: Sequence[str],
                  at: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Ground positions (m) of each foot's heel (CAL) and toe (TTII) at times ``at`` (s), each (k, 3):
    forward kinematics at the motion's frames (``time`` (n,), ``q`` (n, 20)), interpolated linearly."""
    # Pinocchio's forward kinematics, frame by frame (the tree lbmsk.dynamics.inverse.joint_placements
    # walks vectorised; that module imports this one): the foot's joint frame is the foot's frame.
    pm, data = model.pin_model, model.pin_model.createData()
    joints = {body: model.body_joint[body] for body in bodies}
    rotations = {body: np.empty((time.size, 3, 3)) for body in bodies}
    origins = {body: np.empty((time.size, 3)) for body in bodies}
    for k in range(time.size):
        pin.forwardKinematics(pm, data, q[k])
        for body, jid in joints.items():
            rotations[body][k] = data.oMi[jid].rotation
            origins[body][k] = data.oMi[jid].translation
    out = {}
    for body in bodies:
        rotation, origin = rotations[body], origins[body]
        landmarks = model.anthropometry.segments[body].landmarks
        ends = []
        for name in (HEEL, TOE):
            point = origin + rotation @ np.asarray(landmarks[name], dtype=float)
            ends.append(np.column_stack([np.interp(at, time, point[:, axis]) for axis in range(3)]))
        out[body] = (ends[0], ends[1])
    return out


def horizontal_distance_to_segment(point: np.ndarray, heel: np.ndarray, toe: np.ndarray) -> np.ndarray:
    """(k,) m: distance in the ground's horizontal plane (X, Z) from each point (k, 3) to the
    segment heel-toe (each (k, 3)) projected onto that plane."""
    p, a, b = point[:, [0, 2]], heel[:, [0, 2]], toe[:, [0, 2]]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    s = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def _in_window(load: ExternalForce, time: np.ndarray) -> np.ndarray:
    t = np.asarray(load.time, dtype=float)
    step = 0.5 * (time[-1] - time[0]) / max(time.size - 1, 1)
    return (t >= time[0] - step) & (t <= time[-1] + step)


def check_load_plausibility(model: Model, time: np.ndarray, q: np.ndarray, loads: Sequence[ExternalForce],
                            accept: Collection[str] = ()) -> LoadPlausibility:
    """Check ``loads`` (ExternalForce, at their own sample times) against the body and the motion
    (``time`` (n,) s and ``q`` (n, 20) m/rad in model order, the frames inverse dynamics uses): see
    the module doc. Raises :class:`~lbmsk.errors.ImplausibleLoadsError` (one line naming the file,
    load, foot, column and figure, and the option that overrules it) unless the check is in ``accept``."""
    accepted = _accepted(accept)
    time, q = np.asarray(time, dtype=float), np.asarray(q, dtype=float)
    loads = [load for load in loads if isinstance(load, ExternalForce)]
    overruled: list[str] = []
    notes: list[str] = []

    def refuse(check: str, message: str) -> None:
        option = LOAD_CHECKS[check]
        if check not in accepted:
            raise ImplausibleLoadsError(f"{message} ({option} overrules)")
        if check not in overruled:
            overruled.append(check)
        notes.append(f"check overruled, {option}: {message}")

    on_feet = [load for load in loads if load.body.startswith("foot_")]
    if not on_feet or time.size == 0:
        return LoadPlausibility(None, None, None)
    masks = [_in_window(load, time) for load in on_feet]

    # -- the centre of pressure against the foot it is applied to
    worst: float | None = None
    with_point = [(load, mask) for load, mask in zip(on_feet, masks) if load.point is not None]
    if with_point:
        at = np.concatenate([np.asarray(load.time, dtype=float)[mask] for load, mask in with_point])
        segments = foot_segments(model, time, q, sorted({load.body for load, _ in with_point}), at)
        start = 0
        for load, mask in with_point:
            k = int(mask.sum())
            heel, toe = (end[start:start + k] for end in segments[load.body])
            start += k
            force, point = np.asarray(load.force, dtype=float)[mask], np.asarray(load.point, dtype=float)[mask]
            loaded = np.linalg.norm(force, axis=1) > CONTACT_FORCE_N
            if not loaded.any():
                continue
            distance = horizontal_distance_to_segment(point[loaded], heel[loaded], toe[loaded])
            i = int(np.argmax(distance))
            worst = max(worst or 0.0, float(distance[i]))
            if distance[i] > MAX_COP_FOOT_DISTANCE_M:
                t = np.asarray(load.time, dtype=float)[mask][loaded][i]
                other = "l" if load.body.endswith("_r") else "r"
                label = _label(load, f"point {load.point_identifier or 'point'}x/z")
                refuse("cop_off_foot", f"{label}: the centre of "
                       f"pressure is {distance[i]:.3g} m from {load.body}'s heel-toe line at t = {t:g} s "
                       f"({int((distance > MAX_COP_FOOT_DISTANCE_M).sum())} of {distance.size} samples above "
                       f"{CONTACT_FORCE_N:g} N beyond {MAX_COP_FOOT_DISTANCE_M:g} m): is it the load of foot_{other}, "
                       "or is the point not in m?")

    # -- the vertical force against the body's weight
    weight = float(model.subject.mass) * float(np.linalg.norm(model.pin_model.gravity.linear))
    vertical = np.zeros(time.size)
    loaded_bodies: set[str] = set()
    for load, mask in zip(on_feet, masks):
        t = np.asarray(load.time, dtype=float)
        force = np.asarray(load.force, dtype=float)
        if mask.any():
            vertical += np.interp(time, t[mask], force[mask, 1])
        loaded = mask & (np.linalg.norm(force, axis=1) > CONTACT_FORCE_N)
        if not loaded.any():
            continue
        loaded_bodies.add(load.body)
        median = float(np.median(force[loaded, 1]))
        if median < 0.0:
            label = _label(load, f"column {load.force_identifier or 'force'}y")
            refuse("grf_vs_weight", f"{label}: the vertical force "
                   f"points down (median {median:.4g} N over {int(loaded.sum())} loaded samples; ground Y is up): "
                   "is its sign flipped?")
    peak = float(np.max(np.abs(vertical)))
    files = sorted({str(load.source) for load in on_feet if getattr(load, "source", None)})
    where = f"{', '.join(files)}: " if files else ""
    columns = ", ".join(f"{load.force_identifier or load.name}y" for load in on_feet)
    mass = f"{model.subject.mass:g} kg"
    if peak < MIN_PEAK_BODY_WEIGHTS * weight:
        refuse("grf_vs_weight", f"{where}the feet's vertical force ({columns}) never exceeds {peak:.4g} N, "
               f"{peak / weight:.3g} body weights of {mass}: are the forces in kN, or the subject's mass wrong?")
    elif peak > MAX_PEAK_BODY_WEIGHTS * weight:
        refuse("grf_vs_weight", f"{where}the feet's vertical force ({columns}) reaches {peak:.4g} N, "
               f"{peak / weight:.3g} body weights of {mass}: are the forces not in N, or the subject's mass wrong?")
    ratio = None
    both = {"foot_r", "foot_l"} <= loaded_bodies
    if both and np.mean(vertical > CONTACT_FORCE_N) >= BOTH_FEET_FRAME_SHARE:
        ratio = float(np.mean(vertical)) / weight
        # Measured ground reactions carry the whole body, whether or not the model has its upper body
        # (the paper's lower-body model weighs 50.8 % / 54.8 % of it): a mass entered in lb instead of
        # kg (x2.2) puts the loads near that share, so they are refused like any other mismatch.
        if abs(ratio - 1.0) > BODY_WEIGHT_TOLERANCE:
            refuse("grf_vs_weight", f"{where}the feet's mean vertical force ({columns}) is {ratio * weight:.4g} N over "
                   f"{time[0]:g} to {time[-1]:g} s, {ratio:.3g} times the body weight of {mass} "
                   f"(expected within {BODY_WEIGHT_TOLERANCE:.0%}): forces not in N, a flipped sign, or the wrong mass?")
    return LoadPlausibility(worst, ratio, peak / weight, tuple(overruled), tuple(notes))
