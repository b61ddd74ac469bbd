"""Where a motion leaves the model's range of motion (Table 4's joint limits, as the Pinocchio
model holds them): for each joint coordinate the first sample outside its range, its value and how
far it went. Forward simulation reports these (there is no joint-limit torque in the paper's model,
so a simulation can drive a joint past its range without any force stopping it)."""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence

import numpy as np

from lbmsk.errors import RangeOfMotionWarning
from lbmsk.model.coordinates import BY_NAME, JOINT_NAMES


@dataclasses.dataclass(frozen=True)
class RangeExit:
    """A coordinate's first sample outside its range of motion: ``time`` (s), ``value`` (rad) and
    the range ``lower``..``upper`` (rad); ``extreme`` (rad) is its farthest value outside."""

    coordinate: str
    time: float
    value: float
    lower: float
    upper: float
    extreme: float

    def describe(self) -> str:
        deg = math.degrees
        return (f"{self.coordinate} left its range of motion [{deg(self.lower):.0f}, {deg(self.upper):.0f}] deg "
                f"at t = {self.time:.6g} s ({deg(self.value):.1f} deg; farthest {deg(self.extreme):.1f} deg)")


def range_of_motion_exits(model, time: np.ndarray, q: np.ndarray, skip: Sequence[str] = ()) -> list[RangeExit]:
    """The joint coordinates of ``q`` ((n, 20), rad, on ``time``) that leave their range of motion,
    in the order they first leave it; coordinates in ``skip`` (e.g. locked ones) are not checked."""
    lower, upper = model.pin_model.lowerPositionLimit, model.pin_model.upperPositionLimit
    exits = []
    for name in JOINT_NAMES:
        if name in skip:
            continue
        i = BY_NAME[name].index
        lo, hi = float(lower[i]), float(upper[i])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            continue
        values = q[:, i]
        outside = np.flatnonzero((values < lo - 1e-9) | (values > hi + 1e-9))
        if outside.size:
            k = int(outside[0])
            far = values[outside]
            extreme = float(far[np.argmax(np.maximum(lo - far, far - hi))])
            exits.append(RangeExit(name, float(time[k]), float(values[k]), lo, hi, extreme))
    return sorted(exits, key=lambda e: e.time)


def warn_range_exits(exits: Sequence[RangeExit], where: str = "simulation") -> None:
    """One :class:`~lbmsk.errors.RangeOfMotionWarning` naming the first exit and how many coordinates left."""
    if not exits:
        return
    more = f"; {len(exits)} coordinates in all ({', '.join(e.coordinate for e in exits)})" if len(exits) > 1 else ""
    warnings.warn(f"{where}: {exits[0].describe()}{more}", RangeOfMotionWarning, stacklevel=2)
