"""Gait events from the vertical ground reaction force of each foot: heel strike (the foot's
first contact) and toe off (its last), and the gait cycles between them.

Rule (documented so that results can be reproduced by hand):

* a foot is **in contact** at every sample where its vertical force (ground Y, up, N) is at least
  ``threshold_n`` (default :data:`DEFAULT_THRESHOLD_N` = 20 N, above a force plate's noise floor and
  far below body weight);
* a contact or a flight phase shorter than ``min_duration_s`` (default
  :data:`DEFAULT_MIN_DURATION_S` = 0.05 s) between two phases of the other state is noise (a spike
  in swing, a dip in stance) and joins its neighbours: a crossing counts only if the new state
  lasts that long -- this minimum duration is the hysteresis of the detector;
* a **heel strike** is the first sample of a contact phase, a **toe off** the first sample of a
  flight phase after one; a phase that is already under way at the first sample is no event;
* a **gait cycle** of a foot runs from one of its heel strikes to the next, with exactly one toe off
  between them; stance is the share of the cycle before that toe off.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from lbmsk.conventions import GAIT_EVENT_MIN_DURATION_S, GAIT_EVENT_THRESHOLD_N
from lbmsk.errors import ArgumentError

DEFAULT_THRESHOLD_N = GAIT_EVENT_THRESHOLD_N
DEFAULT_MIN_DURATION_S = GAIT_EVENT_MIN_DURATION_S
SIDES = ("r", "l")


@dataclasses.dataclass(frozen=True)
class GaitCycle:
    """One gait cycle of one foot (times in s): heel strike ``start``, toe off, next heel strike ``end``."""

    side: str
    start: float
    toe_off: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def stance_percent(self) -> float:
        return 100.0 * (self.toe_off - self.start) / self.duration


@dataclasses.dataclass(frozen=True)
class GaitEvents:
    """Heel strikes and toe offs of one foot: sample indices into the force's time base and times (s)."""

    side: str
    heel_strike_index: tuple[int, ...]
    toe_off_index: tuple[int, ...]
    heel_strikes: tuple[float, ...]
    toe_offs: tuple[float, ...]
    threshold_n: float
    min_duration_s: float

    def cycles(self) -> list[GaitCycle]:
        """The complete cycles: consecutive heel strikes with exactly one toe off between them."""
        toe_offs = np.asarray(self.toe_offs)
        out = []
        for start, end in zip(self.heel_strikes[:-1], self.heel_strikes[1:]):
            between = toe_offs[(toe_offs > start) & (toe_offs < end)]
            if between.size == 1:
                out.append(GaitCycle(self.side, float(start), float(between[0]), float(end)))
        return out


def _runs(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(start indices, lengths) of the runs of equal values of a boolean array."""
    change = np.flatnonzero(np.diff(state.astype(np.int8))) + 1
    starts = np.concatenate(([0], change))
    lengths = np.diff(np.concatenate((starts, [state.size])))
    return starts, lengths


def contact_phases(time: np.ndarray, vertical_force_n: np.ndarray, threshold_n: float = DEFAULT_THRESHOLD_N,
                   min_duration_s: float = DEFAULT_MIN_DURATION_S) -> np.ndarray:
    """Boolean (n,): the foot in contact at each sample, after the minimum-duration rule (module doc)."""
    time = np.asarray(time, dtype=float)
    force = np.asarray(vertical_force_n, dtype=float)
    if time.ndim != 1 or force.shape != time.shape or time.size < 2:
        raise ArgumentError("vertical_force_n", f"must be 1-D and match time (got {force.shape} and {time.shape}, >= 2 samples)")
    if not (np.all(np.isfinite(force)) and np.all(np.diff(time) > 0)):
        raise ArgumentError("vertical_force_n", "needs finite forces and strictly increasing times")
    if not threshold_n > 0 or not min_duration_s >= 0:
        raise ArgumentError("threshold_n", f"must be > 0 N (got {threshold_n}), min_duration_s >= 0 (got {min_duration_s})")
    state = force >= threshold_n
    while True:  # flip the shortest interior phase that is too short, until none is
        starts, lengths = _runs(state)
        if starts.size <= 2:
            return state
        ends = starts + lengths  # exclusive
        durations = time[np.minimum(ends, time.size - 1)] - time[starts]
        interior = np.arange(1, starts.size - 1)
        short = interior[durations[interior] < min_duration_s]
        if short.size == 0:
            return state
        k = short[np.argmin(durations[short])]
        state[starts[k]:ends[k]] = ~state[starts[k]]


def detect_gait_events(time: np.ndarray, vertical_force_n: np.ndarray, side: str,
                       threshold_n: float = DEFAULT_THRESHOLD_N,
                       min_duration_s: float = DEFAULT_MIN_DURATION_S) -> GaitEvents:
    """Heel strikes and toe offs of one foot from its vertical force (N) at ``time`` (s)."""
    time = np.asarray(time, dtype=float)
    state = contact_phases(time, vertical_force_n, threshold_n, min_duration_s)
    change = np.flatnonzero(np.diff(state.astype(np.int8))) + 1
    strikes = tuple(int(i) for i in change if state[i])
    offs = tuple(int(i) for i in change if not state[i])
    return GaitEvents(side, strikes, offs, tuple(float(time[i]) for i in strikes), tuple(float(time[i]) for i in offs),
                      float(threshold_n), float(min_duration_s))


def gait_events_from_loads(forces: Sequence | None, threshold_n: float = DEFAULT_THRESHOLD_N,
                           min_duration_s: float = DEFAULT_MIN_DURATION_S) -> dict[str, GaitEvents]:
    """Events of each foot that carries a load (:class:`lbmsk.model.loads.ExternalForce` list,
    ``foot_r`` / ``foot_l``; several loads on one foot are summed). Keys: "r", "l"."""
    events: dict[str, GaitEvents] = {}
    for side in SIDES:
        mine = [f for f in forces or () if f.body == f"foot_{side}"]
        if not mine:
            continue
        time = mine[0].time
        vertical = sum((np.interp(time, f.time, f.force[:, 1]) for f in mine), np.zeros(np.shape(time)))
        events[side] = detect_gait_events(time, vertical, side, threshold_n, min_duration_s)
    return events


__all__ = ["DEFAULT_MIN_DURATION_S", "DEFAULT_THRESHOLD_N", "GaitCycle", "GaitEvents", "contact_phases",
           "detect_gait_events", "gait_events_from_loads"]
