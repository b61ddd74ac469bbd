"""The summary of a tracking result (:class:`lbmsk.control.track.TrackingResult`, ``lbmsk track``'s
summary.json): tracking RMS per coordinate (degrees, or m for translations), residual RMS and peaks
(forces in N and % body weight, moments in N*m and % body weight x height:
:mod:`lbmsk.dynamics.residual_report`), solver status, iterations, wall time, weights and notes; with the upper body, the prescribed lumbar
joint: where its angles came from, their range, and the torque it needs (RMS and peak, N*m)."""

from __future__ import annotations

from typing import Any

import numpy as np

from lbmsk._version import __version__
from lbmsk.dynamics.residual_report import residual_figures
from lbmsk.model.coordinates import PELVIS_NAMES

LUMBAR_NOTE = ("prescribed: the upper body follows the lumbar angles as given (no MTG acts at the lumbar joint); "
               "the moments are the torque an ideal actuator there needs, not a residual")
ACCEPTABLE_NOTE = ("IPOPT stopped at its acceptable level (lbmsk.control.track.ACCEPTABLE): the dynamics and "
                   "defects hold to 1e-6 and the cost had stopped moving, but the dual infeasibility stayed above "
                   "1e-6, as when a joint rests on Eq. 8's kink at zero velocity")


def summary(result: Any) -> dict[str, Any]:
    """The summary.json contents of a :class:`lbmsk.control.track.TrackingResult`."""
    problem = result.problem
    bw = problem.body_weight_n
    res = result.residuals
    # forces in % body weight, moments in % body weight x height (lbmsk.dynamics.residual_report)
    residual = residual_figures(res, problem.model)
    tracking = result.tracking_rms()
    stats = {k: v for k, v in result.timing.items() if k != "ipopt_stats"}
    return {
        "lbmsk_version": __version__,
        "status": "converged" if result.success else "not converged",
        "solver": "ipopt (mumps)",
        "solver_status": result.status,
        "iterations": result.iterations,
        "cost": result.cost,
        "wall_time_s": result.wall_time_s,
        "timing_s": stats,
        "nodes": problem.nodes,
        "time_range_s": [float(result.time[0]), float(result.time[-1])],
        "transcription": "trapezoidal collocation, implicit dynamics, activation rates as controls (Eq. 9 exact)",
        "body_weight_N": bw,
        "tracking_rms": {"unit": "deg (rotations), m (pelvis translations)", **tracking},
        "tracking_rms_max_deg": max(v for k, v in tracking.items() if k not in PELVIS_NAMES[:3]),
        "residuals": residual,
        "max_residual_force_percent_body_weight": float(100.0 * np.abs(res[:, :3]).max()
                                                        / residual["reference"]["body_weight_N"]),
        "activation_range": [float(result.activations.min()), float(result.activations.max())],
        "excitation_outside_0_1_before_clipping": result.excitation_clip,
        "locked": list(problem.locked),
        "max_locked_torque_Nm": result.max_locked_torques(),
        "lumbar": lumbar_summary(result),
        "weights": problem.weights.to_dict(),
        "notes": list(problem.notes) + ([ACCEPTABLE_NOTE] if result.status == "Solved_To_Acceptable_Level" else []),
    }


def lumbar_summary(result: Any) -> dict[str, Any] | None:
    """The prescribed lumbar joint of a result (None without the upper body): the angles' source
    ("motion", "neutral" or "constant") and range (deg), and per rotation the RMS and peak |moment| (N*m)."""
    # deferred for start-up: lbmsk.model.lumbar 1 ms
    from lbmsk.model.lumbar import LUMBAR_COORDINATE_NAMES

    problem = result.problem
    if problem.lumbar is None or result.lumbar_moments is None:
        return None
    angles = np.degrees(problem.lumbar[:, :3])
    moments = result.lumbar_moments
    return {
        "joint": LUMBAR_NOTE,
        "source": problem.lumbar_source,
        "angles_deg": {name: {"min": float(angles[:, i].min()), "max": float(angles[:, i].max())}
                       for i, name in enumerate(LUMBAR_COORDINATE_NAMES)},
        "moments_Nm": {name: {"rms": float(np.sqrt(np.mean(moments[:, i] ** 2))), "peak": float(np.abs(moments[:, i]).max())}
                       for i, name in enumerate(LUMBAR_COORDINATE_NAMES)},
    }
