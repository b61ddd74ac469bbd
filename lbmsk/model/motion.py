"""A motion in the model's coordinates: q(t) for the 20 coordinates in model order, SI units.

Optionally the lumbar angles (``Motion.lumbar``, (n, 3) rad, columns
:data:`lbmsk.model.lumbar.LUMBAR_COORDINATE_NAMES`): a prescribed joint, not model coordinates. They
pose the upper body (``Subject(upper_body=True)``) relative to the pelvis; None means no lumbar data
(the upper body stays welded in neutral standing).

The central data type of the pipeline: the file readers (:mod:`lbmsk.io.motion`) and inverse
kinematics (:mod:`lbmsk.kinematics.ik`) produce it; inverse dynamics, static optimisation and
tracking take it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from lbmsk.errors import ArgumentError
from lbmsk.model.coordinates import COORDINATE_NAMES, N_COORDINATES
from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES

__all__ = ["Motion"]


def _numbers(value, argument: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(argument, f"must be an array of numbers, got {type(value).__name__}") from None


@dataclasses.dataclass
class Motion:
    """q(t) in model order: ``time`` (s, (n,)), ``q`` ((n, 20); m for pelvis_t*, rad otherwise)."""

    time: np.ndarray
    q: np.ndarray
    source: Path | None = None
    notes: list[str] = dataclasses.field(default_factory=list)  # what the mapping did, for headers and logs
    coordinate_names: tuple[str, ...] = COORDINATE_NAMES
    # Coordinates the file does not determine (the mapping set them to 0, e.g. ankle_adduction_r/_l
    # under the opensim profile): their joint torque is a constraint torque, not muscle work.
    unmeasured: tuple[str, ...] = ()
    # Mapped through a source model (lbmsk.model.source_mapping): lbmsk coordinate -> (source
    # coordinate, gain dq_lbmsk/dq_source at the reference pose), so that the source model's stored
    # generalized forces map too (tau_lbmsk = tau_source / gain, by virtual power).
    counterparts: dict[str, tuple[str, float]] = dataclasses.field(default_factory=dict)
    # The lumbar joint's angles (n, 3) rad, columns LUMBAR_COORDINATE_NAMES (extension, bending,
    # rotation; lbmsk.model.lumbar's convention), or None: no lumbar data (upper body welded, neutral).
    lumbar: np.ndarray | None = None
    # Where the lumbar angles came from, for headers: "motion columns", "source model", or "" (None).
    lumbar_origin: str = ""

    def __post_init__(self) -> None:
        self.time = _numbers(self.time, "motion time")
        self.q = _numbers(self.q, "motion q")
        if self.time.ndim != 1 or self.time.size < 1:
            raise ArgumentError("motion time", f"must be a non-empty 1-D array (s), got shape {self.time.shape}")
        if self.q.shape != (self.time.size, N_COORDINATES):
            raise ArgumentError("motion q", f"has shape {self.q.shape}, expected ({self.time.size}, {N_COORDINATES})")
        bad = np.flatnonzero(~np.isfinite(self.time))
        if bad.size:
            raise ArgumentError("motion time", f"{self.time[bad[0]]} at frame {bad[0]} (times must be finite)")
        back = np.flatnonzero(np.diff(self.time) <= 0.0)
        if back.size:
            k = int(back[0]) + 1
            raise ArgumentError("motion time", f"{float(self.time[k])!r} s at frame {k} is not after {float(self.time[k - 1])!r} s "
                                "(time must increase strictly)")
        bad_q = np.argwhere(~np.isfinite(self.q))
        if bad_q.size:
            frame, column = (int(i) for i in bad_q[0])
            raise ArgumentError("motion q", f"{self.q[frame, column]} for {self.coordinate_names[column]} at frame {frame} "
                                f"(t = {self.time[frame]:g} s): values must be finite")
        if self.lumbar is not None:
            self.lumbar = _numbers(self.lumbar, "motion lumbar")
            if self.lumbar.shape != (self.time.size, len(LUMBAR_COORDINATE_NAMES)):
                raise ArgumentError("motion lumbar", f"has shape {self.lumbar.shape}, expected ({self.time.size}, "
                                    f"{len(LUMBAR_COORDINATE_NAMES)}) (rad; columns {', '.join(LUMBAR_COORDINATE_NAMES)})")
            bad_l = np.argwhere(~np.isfinite(self.lumbar))
            if bad_l.size:
                frame, column = (int(i) for i in bad_l[0])
                raise ArgumentError("motion lumbar", f"{self.lumbar[frame, column]} for {LUMBAR_COORDINATE_NAMES[column]} at "
                                    f"frame {frame} (t = {self.time[frame]:g} s): values must be finite")

    @property
    def n_frames(self) -> int:
        return self.time.size
