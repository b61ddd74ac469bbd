"""Prescribed external loads for forward simulation (there is no contact model: ground reaction
forces enter only as loads given over time, as in inverse dynamics)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lbmsk import _validate
from lbmsk.dynamics.signals import Signal
from lbmsk.errors import InputError, refuse_path


class PrescribedLoads:
    """External wrenches given over time: per body, force (N) and moment about the ground origin
    (N·m), both in ground, ``(n, 3)`` on ``time`` (s, (n,)); linearly interpolated, held outside.

    Build from :class:`lbmsk.dynamics.inverse.ExternalWrench` lists (their own time base) with
    ``PrescribedLoads(time, wrenches)``, or from ExternalLoads data (:class:`lbmsk.model.loads.ExternalForce`) with
    :meth:`from_external_forces`."""

    def __init__(self, time: np.ndarray, wrenches: Sequence[Any]):
        self.time = _validate.finite_array(time, "time", ndim=1, min_rows=1, unit="s")
        if np.any(np.diff(self.time) <= 0.0):
            raise InputError("prescribed loads: time must increase strictly")
        per_body: dict[str, np.ndarray] = {}
        for w in wrenches:
            data = np.hstack([np.asarray(w.force, float), np.asarray(w.moment, float)])
            _validate.finite_array(data, f"external wrench on {w.body}")
            if data.shape != (self.time.size, 6):
                raise InputError(f"external wrench on {w.body}: force and moment must be ({self.time.size}, 3) each")
            per_body[w.body] = per_body.get(w.body, 0.0) + data
        self.bodies = tuple(per_body)
        # One Signal of 6 values per body: the wrench about the ground origin (f, n0).
        self.signals = {body: Signal(self.time, values) for body, values in per_body.items()}

    @classmethod
    def from_external_forces(cls, forces: Sequence[Any], time: np.ndarray | None = None,
                             lowpass_hz: float | None = None) -> PrescribedLoads:
        """From :class:`lbmsk.model.loads.ExternalForce` objects (an ExternalLoads file's),
        resampled onto ``time`` (default: the first force's own times); ``lowpass_hz`` as in ID."""
        # deferred for start-up: lbmsk.dynamics.inverse 192 ms
        from lbmsk.dynamics.inverse import wrenches_from_external_forces

        forces = list(forces)
        if not forces:
            raise InputError("no external forces given")
        base = np.asarray(forces[0].time if time is None else time, dtype=float)
        return cls(base, wrenches_from_external_forces(forces, base, lowpass_hz))

    @property
    def span(self) -> tuple[float, float]:
        return float(self.time[0]), float(self.time[-1])


def as_loads(loads: Any) -> PrescribedLoads | None:
    """``loads`` as PrescribedLoads: None, PrescribedLoads or an ExternalForce list (an ExternalLoads
    file is read by :func:`lbmsk.io.external_loads.read_external_loads`; a path is an ArgumentError)."""
    if loads is None or isinstance(loads, PrescribedLoads):
        return loads
    refuse_path(loads, "loads", "simulate", "lbmsk.io.external_loads.read_external_loads(path)")
    return PrescribedLoads.from_external_forces(loads)

