"""Marker trajectories in metres, in lbmsk's ground frame: what the TRC and C3D readers return
and what inverse kinematics and calibration take. A missing sample is NaN in all three components.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from lbmsk.errors import ArgumentError

__all__ = ["MarkerTrajectories"]


@dataclasses.dataclass(eq=False)
class MarkerTrajectories:
    """Positions of named markers over time.

    ``time`` in s, shape (n,), increasing. ``labels`` the marker names, m of them, unique.
    ``ground_p_markers`` in m, shape (n, m, 3), in lbmsk's ground frame; NaN where a marker is
    missing. ``residual`` (m, shape (n, m)) is the reconstruction residual when the file has one
    (C3D), else None. ``source`` is the file the data came from (for messages).
    """

    time: np.ndarray
    labels: tuple[str, ...]
    ground_p_markers: np.ndarray
    residual: np.ndarray | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        self.ground_p_markers = np.asarray(self.ground_p_markers, dtype=float)
        n, m = self.time.shape[0], len(self.labels)
        if self.ground_p_markers.shape != (n, m, 3):
            raise ArgumentError(
                "ground_p_markers",
                f"shape {self.ground_p_markers.shape} does not match {n} frames x {m} markers x 3",
            )
        if len(set(self.labels)) != m:
            raise ArgumentError("labels", "marker labels must be unique")

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    def index(self, label: str) -> int:
        """Column of ``label``; ArgumentError naming the marker and the file when it is absent."""
        try:
            return self.labels.index(label)
        except ValueError:
            where = f"{self.source}: " if self.source is not None else ""
            raise ArgumentError("marker", f"{where}no marker '{label}' (the file has {', '.join(self.labels)})") from None

    def marker(self, label: str) -> np.ndarray:
        """(n, 3) positions of one marker, m, in ground."""
        return self.ground_p_markers[:, self.index(label), :]

    def between(self, start: float | None = None, stop: float | None = None) -> MarkerTrajectories:
        """The frames with start <= time <= stop (either bound may be None)."""
        keep = np.ones(self.n_frames, dtype=bool)
        if start is not None:
            keep &= self.time >= start - 1e-12
        if stop is not None:
            keep &= self.time <= stop + 1e-12
        residual = None if self.residual is None else self.residual[keep]
        return MarkerTrajectories(self.time[keep], self.labels, self.ground_p_markers[keep], residual, self.source)
