"""The MTG torques of one parameter set, vectorised over frames (numpy arrays in, numpy arrays out).

Shapes as in :mod:`lbmsk.muscle.parameters`: θ (rad), ω (rad/s) and activations (..., 14) joint
arrays, per-MTG results (2, ..., 14) with index 0 the "+" MTG. Every value comes from
:mod:`lbmsk.muscle.equations` (Eqs. 5, 7, 8; Eq. 12 is its :func:`~lbmsk.muscle.equations.mtg_joint_torque`
on both paths); this module only broadcasts the constants of
:attr:`~lbmsk.muscle.parameters.MTGParameters.coefficients` against the frames.

Speed: :func:`mtg_terms` and :func:`capacities` run the equations compiled by numba, one loop over
frames and joints, when numba is installed (``kernel="auto"``), and as numpy array expressions
otherwise (``kernel="numpy"``, also the reference in the tests). See benchmarks/bench_mtg.py.
"""

from __future__ import annotations

import sys
from typing import Any, NamedTuple

import numpy as np

from lbmsk.conventions import KERNELS
from lbmsk.errors import ArgumentError
from lbmsk.muscle import equations as E
from lbmsk.muscle.compiled import kernels, numba_available
from lbmsk.muscle.parameters import N_JOINTS, MTGParameters


def joint_array(x: Any, name: str) -> np.ndarray:
    """``x`` as a float array of joint quantities (..., 14), or an ArgumentError naming ``name``."""
    try:
        array = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(name, f"must be an array of numbers, got {type(x).__name__}") from None
    if array.ndim == 0 or array.shape[-1] != N_JOINTS:
        raise ArgumentError(name, f"must have shape (..., {N_JOINTS}), got {array.shape}")
    return array


def per_mtg(p: np.ndarray, ndim: int) -> np.ndarray:
    """A (2, 14) constant reshaped to (2, 1, ..., 1, 14) to broadcast against (..., 14) frames."""
    return p.reshape((2,) + (1,) * (ndim - 1) + (N_JOINTS,))


def _compiled(kernel: str) -> bool:
    if kernel not in KERNELS:
        raise ArgumentError("kernel", f"unknown kernel '{kernel}' (expected one of {', '.join(KERNELS)})")
    if kernel == "numba" and not numba_available():
        raise ArgumentError("kernel", "'numba' asked for but numba is not installed (pip install numba)")
    # "auto" compiles only where numba is loaded already (forward simulation): importing it costs
    # about 1 s, more than the numpy path needs for a million frames of static optimisation.
    return kernel == "numba" or (kernel == "auto" and "numba" in sys.modules and numba_available())


def torque_angle(params: MTGParameters, theta: Any) -> np.ndarray:
    """τθ± of Eq. 7, max(0, p1 + p2 θ + p3 θ²), dimensionless; θ (..., 14) rad -> (2, ..., 14)."""
    theta = joint_array(theta, "theta")
    return E.torque_angle(theta, *(per_mtg(p, theta.ndim) for p in params.coefficients.angle))


def torque_velocity(params: MTGParameters, omega: Any) -> np.ndarray:
    """τω± of Eq. 8 (intended form) in each MTG's shortening velocity v = ±ω, dimensionless;
    ω (..., 14) rad/s -> (2, ..., 14). 1 at ω = 0, 0 for v >= |ωmax|, -> R for fast eccentric v."""
    omega = joint_array(omega, "omega")
    return E.torque_velocity(omega, *(per_mtg(p, omega.ndim) for p in params.coefficients.velocity))


def passive_torque(params: MTGParameters, theta: Any, omega: Any) -> np.ndarray:
    """τp of Eq. 5 in N·m: k1 exp(-k2 (θ - θmax-)) - k3 exp(k4 (θ - θmax+)) - c ω; (..., 14) -> (..., 14)."""
    theta = joint_array(theta, "theta")
    omega = joint_array(omega, "omega")
    return E.passive_torque(theta, omega, *params.coefficients.passive)


def capacities(params: MTGParameters, theta: Any, omega: Any, kernel: str = "auto") -> np.ndarray:
    """C± = τω±(ω) τθ±(θ) τ0± in N·m at full activation, (2, ..., 14): C+ >= 0, C- <= 0.
    The joint torque for activations a± in [0, 1] is a+ C+ + a- C- + τp (static optimisation)."""
    theta = joint_array(theta, "theta")
    omega = joint_array(omega, "omega")
    shape = np.broadcast_shapes(theta.shape, omega.shape)
    theta, omega = np.broadcast_to(theta, shape), np.broadcast_to(omega, shape)
    return mtg_terms(params, theta, omega, kernel=kernel).capacity


def joint_torque(params: MTGParameters, a_pos: Any, a_neg: Any, theta: Any, omega: Any) -> np.ndarray:
    """Eq. 4/12 joint torque a+ C+ + a- C- + τp in N·m, all arrays (..., 14) (activations in [0, 1]):
    :func:`lbmsk.muscle.equations.mtg_joint_torque` on numpy arrays."""
    theta, omega, a_pos, a_neg = np.broadcast_arrays(joint_array(theta, "theta"), joint_array(omega, "omega"),
                                                     np.asarray(a_pos, float), np.asarray(a_neg, float))
    return eq12_terms(params.coefficients, theta, omega, (a_pos, a_neg))[3]


class MTGTerms(NamedTuple):
    """One evaluation over frames (...): per-MTG arrays (2, ..., 14), joint arrays (..., 14)."""

    tau_theta: np.ndarray  # τθ±, 1
    tau_omega: np.ndarray  # τω±, 1
    capacity: np.ndarray  # C± = τω± τθ± τ0±, N·m (signed)
    passive: np.ndarray  # τp, N·m
    mtg_torque: np.ndarray | None  # a± C±, N·m (when activations are given)
    joint_torque: np.ndarray | None  # a+ C+ + a- C- + τp, N·m (when activations are given)


class MTGBuffers:
    """Preallocated arrays for :func:`mtg_terms` over frames of shape ``frame_shape`` (θ and ω of
    shape frame_shape + (14,)). A call with ``out=buffers`` writes its results into these arrays and
    returns views of them, overwritten by the next such call: no allocation per call."""

    def __init__(self, frame_shape: tuple[int, ...]):
        self.frame_shape = tuple(frame_shape)
        mtg, joint = (2,) + self.frame_shape + (N_JOINTS,), self.frame_shape + (N_JOINTS,)
        self.tau_theta, self.tau_omega, self.capacity, self.mtg_torque = (np.empty(mtg) for _ in range(4))
        self.passive, self.joint_torque = np.empty(joint), np.empty(joint)


_NO_ACTIVATIONS = np.empty((0, 0, 0))


def mtg_terms(params: MTGParameters, theta: Any, omega: Any, activations: Any = None,
              out: MTGBuffers | None = None, kernel: str = "auto") -> MTGTerms:
    """τθ, τω, capacities C±, passive torques and -- given activations (2, ..., 14) -- the 28 MTG
    torques a± C± and the joint torques, in one pass. θ (rad) and ω (rad/s) have the same shape
    (..., 14). With ``out`` (an :class:`MTGBuffers` of that frame shape) nothing is allocated and
    the results are views of the buffers. ``kernel`` as :data:`lbmsk.conventions.KERNELS`."""
    theta = joint_array(theta, "theta")
    omega = joint_array(omega, "omega")
    if theta.shape != omega.shape:
        raise ValueError(f"theta and omega must have the same shape, got {theta.shape} and {omega.shape}")
    frames = theta.shape[:-1]
    if out is None and not _compiled(kernel):
        return _fresh_terms(params, theta, omega, activations)  # no buffers to fill: no copies
    if out is None:
        out = MTGBuffers(frames)
    elif out.frame_shape != frames:
        raise ValueError(f"MTGBuffers for frames {out.frame_shape} cannot hold frames {frames}")
    act = None if activations is None else np.asarray(activations, dtype=float)
    if act is not None and act.shape != (2,) + theta.shape:
        act = np.broadcast_to(act, (2,) + theta.shape)
    c = params.coefficients
    if _compiled(kernel):
        n = int(np.prod(frames, dtype=int))
        flat = (lambda x: np.ascontiguousarray(x).reshape(n, N_JOINTS))
        frames_by_mtg = (lambda x: x.reshape(2, n, N_JOINTS))
        kernels().terms_frames(flat(theta), flat(omega),
                               _NO_ACTIVATIONS if act is None else np.ascontiguousarray(act).reshape(2, n, N_JOINTS),
                               c.per_mtg, c.per_joint, frames_by_mtg(out.tau_theta), frames_by_mtg(out.tau_omega),
                               frames_by_mtg(out.capacity), frames_by_mtg(out.mtg_torque), flat(out.passive), flat(out.joint_torque))
    else:
        pos, neg, passive, torque = eq12_terms(c, theta, omega, act)
        for d, terms in enumerate((pos, neg)):
            out.tau_theta[d], out.tau_omega[d], out.capacity[d] = terms[0], terms[1], terms[2]
            if act is not None:
                out.mtg_torque[d] = terms[3]
        out.passive[...] = passive
        if act is not None:
            out.joint_torque[...] = torque
    if act is None:
        return MTGTerms(out.tau_theta, out.tau_omega, out.capacity, out.passive, None, None)
    return MTGTerms(out.tau_theta, out.tau_omega, out.capacity, out.passive, out.mtg_torque, out.joint_torque)


def eq12_terms(c: Any, theta: np.ndarray, omega: np.ndarray, act: Any) -> tuple:
    """:func:`lbmsk.muscle.equations.mtg_joint_torque` (Eq. 12) on numpy arrays over frames (..., 14):
    the packed constants broadcast against the frames (j = Ellipsis); activations (a+, a-), each
    (..., 14), or None (then the a C and τ returned are those of a = 0, unused)."""
    cm = c.per_mtg.reshape(c.per_mtg.shape[:2] + (1,) * (theta.ndim - 1) + (N_JOINTS,))
    a_pos, a_neg = (0.0, 0.0) if act is None else (act[0], act[1])
    return E.mtg_joint_torque(theta, omega, a_pos, a_neg, cm, c.per_joint, Ellipsis)


def _fresh_terms(params: MTGParameters, theta: np.ndarray, omega: np.ndarray, activations: Any) -> MTGTerms:
    """:func:`mtg_terms` on the numpy path into new arrays (the same equation, Eq. 12)."""
    act = None if activations is None else np.broadcast_to(np.asarray(activations, dtype=float), (2,) + theta.shape)
    pos, neg, passive, torque = eq12_terms(params.coefficients, theta, omega, act)
    tau_theta, tau_omega, capacity = (np.stack([pos[i], neg[i]]) for i in range(3))
    if act is None:
        return MTGTerms(tau_theta, tau_omega, capacity, passive, None, None)
    return MTGTerms(tau_theta, tau_omega, capacity, passive, np.stack([pos[3], neg[3]]), torque)


def optimum_angle(params: MTGParameters) -> np.ndarray:
    """The angle (rad) of maximum τθ within each joint's ROM [θmax-, θmax+], shape (2, 14)."""
    p1, p2, p3 = params.coefficients.angle
    lo = np.broadcast_to(params.theta_min, p1.shape)
    hi = np.broadcast_to(params.theta_max, p1.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(p3 < 0, -p2 / (2.0 * np.where(p3 < 0, p3, -1.0)), lo)  # the parabola's vertex
    candidates = np.stack([lo, np.clip(vertex, lo, hi), hi])  # (3, 2, 14)
    value = E.torque_angle(candidates, p1, p2, p3)
    return np.take_along_axis(candidates, np.argmax(value, axis=0)[None], axis=0)[0]
