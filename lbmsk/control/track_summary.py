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
        **({} if result.ground_reactions is None else {"ground_reactions": ground_reaction_figures(result)}),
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


def ground_reaction_figures(result: Any) -> dict[str, Any]:
    """With contact: per foot the peak vertical contact force (N, % body weight) and, when loads were
    measured, the vertical force's correlation r with them and the RMS of the difference (vertical and
    all three components, % body weight) over the nodes; the pelvis shift applied to the reference."""
    problem = result.problem
    bw = problem.body_weight_n
    grf = result.ground_reactions
    measured = problem.wrenches.reshape(grf.shape[0], -1, 6)
    out: dict[str, Any] = {"pelvis_shift_m": problem.pelvis_shift_m, "unit": "N, % body weight", "feet": {}}
    for b, body in enumerate(problem.contact.bodies):
        fy = grf[:, b, 1]
        foot: dict[str, Any] = {"peak_vertical_N": float(fy.max()), "peak_vertical_percent_bw": float(100.0 * fy.max() / bw)}
        if np.any(problem.wrenches):
            my = measured[:, b, 1]
            foot["vertical_r"] = float(np.corrcoef(fy, my)[0, 1]) if fy.std() > 0 and my.std() > 0 else float("nan")
            foot["vertical_rms_percent_bw"] = float(100.0 * np.sqrt(np.mean((fy - my) ** 2)) / bw)
            foot["force_rms_percent_bw"] = float(100.0 * np.sqrt(np.mean(np.sum((grf[:, b, :3] - measured[:, b, :3]) ** 2, axis=1))) / bw)
        out["feet"][body] = foot
    return out
