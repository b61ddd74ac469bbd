"""Inverse kinematics of a long trial in lanes: the trial cut into L contiguous pieces, each solved
frame after frame with the same damped Gauss-Newton as :mod:`lbmsk.kinematics.solver` (warm start
from the previous frame, extrapolated), all L lanes advanced together with numpy.

Why: per frame the work is a 20-joint chain and a 20x20 solve, so one Pinocchio call per evaluation
is dominated by Python overhead (~100 us); evaluated for L lanes at once, the overhead is shared.
The chain is Pinocchio's model (joint placements, axes, parents and supports read from
``model.pin_model``); tests check positions and Jacobians against Pinocchio's. A lane that finishes
a frame moves to its next one at once (lanes need not converge together). Each lane's first frame
starts cold (pelvis on its markers, joints at 0), as the first frame of a sequential solve does.
Bounds: coordinates at a bound whose step points outward are held; the others' step is projected
into the box and kept only if it lowers the cost.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lbmsk.kinematics.solver import COST_TOLERANCE, MAX_ITERATIONS, STEP_TOLERANCE
from lbmsk.model.coordinates import COORDINATES
from lbmsk.model.multibody import Model


class LaneKinematics:
    """Marker positions (L, m, 3) and Jacobians (L, m, 3, nv) for L configurations at once."""

    def __init__(self, model: Model, segments: list[str] | tuple[str, ...], segment_p_markers: np.ndarray):
        pm = model.pin_model
        self.nv = pm.nv
        self.parent = np.array([pm.parents[j] - 1 for j in range(1, pm.njoints)])  # -1: ground
        self.origin = np.array([pm.jointPlacements[j].translation for j in range(1, pm.njoints)])
        self.axis = np.array([c.axis for c in COORDINATES], dtype=float)
        self.prismatic = np.array([c.translational for c in COORDINATES])
        body_joint = model.body_joint
        self.marker_joint = np.array([body_joint[s] - 1 for s in segments])
        self.local = np.asarray(segment_p_markers, dtype=float)
        self.support = np.zeros((len(segments), self.nv))
        for k, name in enumerate(segments):
            for joint_id in pm.supports[body_joint[name]]:
                if joint_id > 0:
                    self.support[k, joint_id - 1] = 1.0
        skew = np.zeros((self.nv, 3, 3))
        x, y, z = self.axis.T
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -z, y, -x
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = z, -y, x
        self.skew, self.skew2 = skew, skew @ skew

    def placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(L, nv, 3, 3) rotations and (L, nv, 3) origins of every joint frame in ground."""
        lanes = q.shape[0]
        R = np.empty((lanes, self.nv, 3, 3))
        t = np.empty((lanes, self.nv, 3))
        eye = np.broadcast_to(np.eye(3), (lanes, 3, 3))
        zero = np.zeros((lanes, 3))
        s, c = np.sin(q), np.cos(q)
        for j in range(self.nv):
            p = self.parent[j]
            Rp, tp = (eye, zero) if p < 0 else (R[:, p], t[:, p])
            tj = tp + Rp @ self.origin[j]
            if self.prismatic[j]:
                t[:, j] = tj + (Rp @ self.axis[j]) * q[:, j, None]
                R[:, j] = Rp
            else:
                t[:, j] = tj
                # Rodrigues about the joint's fixed axis
                R[:, j] = Rp @ (np.eye(3) + s[:, j, None, None] * self.skew[j] + (1.0 - c[:, j, None, None]) * self.skew2[j])
        return R, t

    def positions_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R, t = self.placements(q)
        Rm, tm = R[:, self.marker_joint], t[:, self.marker_joint]
        p = np.matmul(Rm, self.local[:, :, None])[..., 0] + tm  # (L, m, 3); matmul: einsum is slow here
        axes = np.matmul(R, self.axis[:, :, None])[..., 0]  # (L, nv, 3) joint axes in ground
        arm = p[:, :, None, :] - t[:, None, :, :]  # (L, m, nv, 3)
        a = np.broadcast_to(axes[:, None, :, :], arm.shape)
        cols = np.empty_like(arm)
        cols[..., 0] = a[..., 1] * arm[..., 2] - a[..., 2] * arm[..., 1]
        cols[..., 1] = a[..., 2] * arm[..., 0] - a[..., 0] * arm[..., 2]
        cols[..., 2] = a[..., 0] * arm[..., 1] - a[..., 1] * arm[..., 0]
        cols[:, :, self.prismatic, :] = a[:, :, self.prismatic, :]
        cols *= self.support[None, :, :, None]
        return p, cols.transpose(0, 1, 3, 2)


def solve_in_lanes(kin: LaneKinematics, measured: np.ndarray, weights: np.ndarray, lower: np.ndarray,
                   upper: np.ndarray, cold_start: Callable[[int], np.ndarray], lanes: int,
                   progress: Callable[[int, int], None] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q (n, nv), model markers (n, m, 3) and iterations (n,) for ``measured`` (n, m, 3; NaN missing)
    with ``weights`` (m,); ``cold_start(frame)`` gives the start of a lane's first frame."""
    n, m, _ = measured.shape
    nv = kin.nv
    lanes = max(1, min(lanes, n))
    bounds = np.linspace(0, n, lanes + 1).astype(int)
    frame, end = bounds[:-1].copy(), bounds[1:].copy()
    visible = ~np.isnan(measured).any(axis=2)
    target_all = np.where(visible[:, :, None], measured, 0.0)
    sqrt_w_all = np.sqrt(np.where(visible, weights[None, :], 0.0))
    q_out = np.zeros((n, nv))
    p_out = np.zeros((n, m, 3))
    iterations_out = np.zeros(n, dtype=int)
    active = np.ones(lanes, dtype=bool)
    q = np.array([cold_start(int(f)) for f in frame])
    previous = np.full((lanes, nv), np.nan)
    fresh = np.ones(lanes, dtype=bool)  # q is a new frame's start: evaluate it, no step taken yet
    x = q.copy()  # where the next evaluation happens
    cost = np.zeros(lanes)
    r = np.zeros((lanes, 3 * m))
    p_cur = np.zeros((lanes, m, 3))
    jac = np.zeros((lanes, m, 3, nv))
    H = np.zeros((lanes, nv, nv))
    g = np.zeros((lanes, nv))
    mu = np.zeros(lanes)
    nu = np.full(lanes, 2.0)
    count = np.zeros(lanes, dtype=int)
    done_frames = 0
    eye = np.eye(nv)
    while active.any():
        idx = np.flatnonzero(active)
        f = frame[idx]
        sw = sqrt_w_all[f]
        p_new, jac_new = kin.positions_and_jacobian(x[idx])
        r_new = (sw[:, :, None] * (p_new - target_all[f])).reshape(len(idx), -1)
        cost_new = 0.5 * np.sum(r_new * r_new, axis=1)
        is_fresh = fresh[idx]
        trial = ~is_fresh
        accept = is_fresh | (cost_new < cost[idx])
        step_size = np.max(np.abs(x[idx] - q[idx]), axis=1)
        gain = cost[idx] - cost_new
        # damping update (Nielsen) for the trial lanes
        d = x[idx] - q[idx]
        Hd = np.matmul(H[idx], d[:, :, None])[..., 0]
        predicted = np.where(trial, -np.sum(d * (g[idx] + 0.5 * Hd), axis=1), 1.0)
        rho = np.where(predicted > 0.0, gain / np.where(predicted > 0.0, predicted, 1.0), 1.0)
        ok = trial & accept
        bad = trial & ~accept
        mu[idx[ok]] *= np.maximum(1.0 / 3.0, 1.0 - (2.0 * rho[ok] - 1.0) ** 3)
        nu[idx[ok]] = 2.0
        mu[idx[bad]] *= nu[idx[bad]]
        nu[idx[bad]] *= 2.0
        converged = (ok & ((step_size < STEP_TOLERANCE) | (gain <= COST_TOLERANCE * np.maximum(cost[idx], 1e-30))))
        converged |= bad & (step_size < STEP_TOLERANCE)
        keep = idx[accept]
        q[keep], p_cur[keep], jac[keep], r[keep], cost[keep] = (x[keep], p_new[accept], jac_new[accept],
                                                               r_new[accept], cost_new[accept])
        count[idx[trial]] += 1
        converged |= trial & (count[idx] >= MAX_ITERATIONS)
        fresh[idx] = False
        # lanes whose frame is solved: record, move on
        for lane in idx[converged]:
            k = frame[lane]
            q_out[k], p_out[k], iterations_out[k] = q[lane], p_cur[lane], count[lane]
            done_frames += 1
            frame[lane] += 1
            if frame[lane] >= end[lane]:
                active[lane] = False
                continue
            start = q[lane] if np.isnan(previous[lane, 0]) else np.clip(2.0 * q[lane] - previous[lane], lower, upper)
            previous[lane] = q[lane]
            x[lane] = start
            fresh[lane] = True
            count[lane] = 0
            mu[lane] = 0.0
            nu[lane] = 2.0
        if progress is not None and converged.any():
            progress(done_frames, n)
        # the next trial point for the lanes still on their frame (fresh lanes are evaluated first)
        step_lanes = np.flatnonzero(active & ~fresh)
        if step_lanes.size == 0:
            continue
        sw = sqrt_w_all[frame[step_lanes]]
        J = (sw[:, :, None, None] * jac[step_lanes]).reshape(step_lanes.size, -1, nv)
        Jt = J.transpose(0, 2, 1)
        Hs = np.matmul(Jt, J)
        gs = np.matmul(Jt, r[step_lanes][:, :, None])[..., 0]
        H[step_lanes], g[step_lanes] = Hs, gs
        diag = np.diagonal(Hs, axis1=1, axis2=2)
        first = mu[step_lanes] == 0.0
        mu[step_lanes[first]] = 1e-6 * np.maximum(diag[first].max(axis=1), 1e-12)
        qs = q[step_lanes]
        held = ((qs <= lower + 1e-12) & (gs > 0.0)) | ((qs >= upper - 1e-12) & (gs < 0.0))
        A = Hs + (mu[step_lanes, None] * (diag + 1e-9))[:, :, None] * eye
        free = (~held).astype(float)
        A = A * free[:, :, None] * free[:, None, :] + held[:, :, None] * eye  # held: a zero step
        step = np.linalg.solve(A, (-gs * free)[:, :, None])[:, :, 0]
        x[step_lanes] = np.clip(qs + step, lower, upper)
    return q_out, p_out, iterations_out
