"""The summary of a tracking result (:class:`lbmsk.control.track.TrackingResult`, ``lbmsk track``'s
summary.json): tracking RMS per coordinate (degrees, or m for translations), residual RMS and peaks
(forces in N and % body weight, moments in N*m and % body weight x height:
:mod:`lbmsk.dynamics.residual_report`), solver status, iterations, wall time, weights and notes."""

from __future__ import annotations

from typing import Any

import numpy as np

from lbmsk._version import __version__
from lbmsk.dynamics.residual_report import residual_figures
from lbmsk.model.coordinates import PELVIS_NAMES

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
        "weights": problem.weights.to_dict(),
        "notes": list(problem.notes) + ([ACCEPTABLE_NOTE] if result.status == "Solved_To_Acceptable_Level" else []),
    }
