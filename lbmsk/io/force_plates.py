"""Force-plate equations (C3D FORCE_PLATFORM types 2 and 4) and assigning plates to feet.

Pure numpy, no file access: :mod:`lbmsk.io.c3d` reads the parameters and analog channels and
calls :func:`plate_loads`. Conventions (the C3D specification's, as Vicon, Qualisys, BTS, btk and
ezc3d use them):

- The plate frame comes from ``FORCE_PLATFORM:CORNERS`` (lab coordinates of the four corners, in
  the plate's own order: corner 1 at (+x, +y), 2 at (-x, +y), 3 at (-x, -y), 4 at (+x, -y)): plate
  x along corner 2 -> 1, y along corner 4 -> 1 (orthogonalised), z = x cross y, which points into
  the plate for the usual corner order. The working surface's centre is the corners' mean.
- ``FORCE_PLATFORM:ORIGIN`` is the transducer origin relative to the surface centre, in plate
  coordinates; it lies below the surface, so its z is made positive (z points down), as ezc3d and
  btk do for files that store it with either sign.
- The six channels (type 2: Fx Fy Fz Mx My Mz; type 4: the same after the 6x6 calibration matrix
  ``CAL_MATRIX``) are the force and moment about the transducer origin in the plate frame; rotated
  into the lab they are the ground reaction on the subject (vertical component positive in stance).
- Moment about the surface centre ``M_c = M_o + ORIGIN x F``; centre of pressure on the surface
  ``COP = (-M_c,y / F_z, M_c,x / F_z, 0)``; free moment ``T_z = M_c,z - (COP_x F_y - COP_y F_x)``,
  about the plate's normal.

Below ``threshold`` N of normal force the centre of pressure is undefined (division by a vanishing
F_z): there force and free moment are set to 0 and the point to the plate's centre, as OpenSim's
GRF files hold swing (zero force and torque, a finite point), so ``point x force`` stays finite.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from lbmsk.errors import MarkerFileError

DEFAULT_COP_THRESHOLD_N = 20.0  # N of normal force below which the COP is undefined (a common 10-20 N)


@dataclasses.dataclass(eq=False)
class PlateLoads:
    """One force plate's loads over time, in the lab frame (or ground, after :meth:`rotated`).

    ``time`` s (n,); ``force`` N (n, 3): ground reaction on the subject; ``cop`` m (n, 3): centre
    of pressure on the surface; ``free_moment`` N*m (n, 3): about the plate normal through the COP;
    ``contact`` (n,) bool: normal force >= threshold (force, free moment zero and COP at the
    centre elsewhere); ``corners`` m (4, 3) and ``centre`` m (3,) of the surface; ``number`` is the
    plate's 1-based number in the file.
    """

    number: int
    plate_type: int
    time: np.ndarray
    force: np.ndarray
    cop: np.ndarray
    free_moment: np.ndarray
    contact: np.ndarray
    corners: np.ndarray
    centre: np.ndarray

    def rotated(self, out_R_in: np.ndarray) -> PlateLoads:
        """The same loads with every vector and point expressed through ``out_R_in`` (e.g. ground_R_lab)."""
        def rot(v: np.ndarray) -> np.ndarray:
            return v @ out_R_in.T
        return dataclasses.replace(self, force=rot(self.force), cop=rot(self.cop), free_moment=rot(self.free_moment),
                                   corners=rot(self.corners), centre=out_R_in @ self.centre)


def plate_frame(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lab_R_plate, lab_p_centre) from the (4, 3) corners in lab coordinates (see the module docstring)."""
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    norms = [np.linalg.norm(v) for v in (x, y, z)]
    if min(norms) < 1e-12:
        raise ValueError("degenerate corners")
    return np.column_stack([x / norms[0], y / norms[1], z / norms[2]]), corners.mean(axis=0)


def plate_loads(number: int, plate_type: int, time: np.ndarray, channels: np.ndarray, corners: np.ndarray,
                origin: np.ndarray, cal_matrix: np.ndarray | None = None,
                threshold: float = DEFAULT_COP_THRESHOLD_N, moment_scale: float = 1.0) -> PlateLoads:
    """Lab-frame loads of one plate from its six channels.

    ``channels`` (n, 6): type 2: Fx Fy Fz (N) Mx My Mz (N*m) about the transducer origin in the
    plate frame; type 4: the raw channels, multiplied by ``cal_matrix`` (6, 6) into those.
    ``corners`` (4, 3) m in the lab; ``origin`` (3,) m, ORIGIN in plate coordinates;
    ``moment_scale`` N*m per moment unit of the (calibrated) channels, e.g. 1e-3 for N*mm.
    """
    channels = np.asarray(channels, dtype=float)
    if plate_type == 4:
        if cal_matrix is None:
            raise ValueError("a type 4 plate needs its calibration matrix")
        channels = channels @ np.asarray(cal_matrix, dtype=float).T
    elif plate_type != 2:
        raise ValueError(f"plate type {plate_type}: types 2 and 4 are supported")
    lab_R_plate, centre = plate_frame(np.asarray(corners, dtype=float))
    origin = np.asarray(origin, dtype=float)
    if origin[2] < 0:  # the transducer is below the surface: z (pointing down) positive
        origin = -origin
    force, moment_o = channels[:, :3], channels[:, 3:] * moment_scale
    moment_c = moment_o + np.cross(origin, force)
    fz = force[:, 2]
    contact = np.abs(fz) >= threshold
    safe_fz = np.where(contact, fz, 1.0)
    cop = np.zeros_like(force)
    cop[:, 0] = -moment_c[:, 1] / safe_fz
    cop[:, 1] = moment_c[:, 0] / safe_fz
    free = np.zeros_like(force)
    free[:, 2] = moment_c[:, 2] - (cop[:, 0] * force[:, 1] - cop[:, 1] * force[:, 0])
    off = ~contact
    force = force.copy()
    force[off], cop[off], free[off] = 0.0, 0.0, 0.0
    return PlateLoads(number, plate_type, np.asarray(time, dtype=float), force @ lab_R_plate.T,
                      cop @ lab_R_plate.T + centre, free @ lab_R_plate.T, contact,
                      np.asarray(corners, dtype=float), centre)


# ---------------------------------------------------------------------------- plates -> feet

FOOT_BODIES = ("foot_r", "foot_l")
# Marker names on the foot in the common sets (Plug-in Gait, OpenSim Gait2354, ISB-like names).
_FOOT_WORDS = ("hee", "heel", "toe", "ank", "mal", "mt", "met", "calc", "cal", "foot", "fcc", "fm", "midfoot")
_SIDE_WORDS = {"r": ("right", "r"), "l": ("left", "l")}
_SEPARATORS = "_.- "


def _foot_side(label: str) -> str | None:
    """'r' or 'l' when a marker name reads as a foot marker of that side (``RHEE``, ``L.Heel``, ``heel_r``)."""
    name = label.rsplit(":", 1)[-1].strip().lower()  # Vicon's 'Subject:RHEE'
    sides = set()
    for side, words in _SIDE_WORDS.items():
        for word in words:
            rests = []
            if name.startswith(word):
                rests.append(name[len(word):].lstrip(_SEPARATORS))
            if len(name) > len(word) + 1 and name.endswith(word) and name[-len(word) - 1] in _SEPARATORS:
                rests.append(name[:-len(word) - 1])
            if any(rest.startswith(_FOOT_WORDS) for rest in rests):
                sides.add(side)
    return sides.pop() if len(sides) == 1 else None


def foot_marker_labels(labels: Sequence[str]) -> dict[str, list[str]]:
    """Markers whose names say foot and side (``RHEE``, ``L.Heel``, ``r_toe``, ``R_FM1``...), by foot body."""
    feet: dict[str, list[str]] = {body: [] for body in FOOT_BODIES}
    for label in labels:
        side = _foot_side(label)
        if side is not None:
            feet[f"foot_{side}"].append(label)
    return feet


def contact_intervals(contact: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``contact`` is True."""
    edges = np.diff(np.concatenate([[0], contact.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def assign_by_markers(plates: Sequence[PlateLoads], marker_time: np.ndarray, foot_positions: Mapping[str, np.ndarray],
                      source: object, max_distance: float = 0.25) -> dict[tuple[int, int, int], str]:
    """Which foot stands on each contact interval of each plate: the foot whose markers' mean
    horizontal position (ground X, Z; the plates already in ground) is nearest the centre of pressure,
    median over the interval, and within ``max_distance`` m of it. ``foot_positions``: body -> (n, 3)
    mean foot-marker position in ground at ``marker_time``. Returns {(plate, start, stop): body};
    an interval no foot is near raises MarkerFileError (give the map explicitly)."""
    assignment = {}
    for plate in plates:
        for start, stop in contact_intervals(plate.contact):
            t = plate.time[start:stop]
            cop = np.median(plate.cop[start:stop][:, [0, 2]], axis=0)
            distances = {}
            for body, positions in foot_positions.items():
                frames = (marker_time >= t[0] - 1e-9) & (marker_time <= t[-1] + 1e-9)
                if not frames.any():
                    frames = np.argmin(np.abs(marker_time - 0.5 * (t[0] + t[-1]))) == np.arange(marker_time.size)
                xz = positions[frames][:, [0, 2]]
                xz = xz[np.isfinite(xz).all(axis=1)]
                if xz.size:
                    distances[body] = float(np.linalg.norm(np.median(xz, axis=0) - cop))
            near = sorted((d, body) for body, d in distances.items() if d <= max_distance)
            if not near:
                closest = ", ".join(f"{body} {d:.2f} m" for body, d in sorted(distances.items())) or "no foot markers"
                raise MarkerFileError(
                    source, f"plate {plate.number} contact {t[0]:.3f}-{t[-1]:.3f} s: no foot within "
                    f"{max_distance} m of the centre of pressure ({closest}); give the plate map (--grf-map foot_r=1;foot_l=2)")
            assignment[(plate.number, int(start), int(stop))] = near[0][1]
    return assignment
