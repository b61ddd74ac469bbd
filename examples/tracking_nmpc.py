"""A short activation-driven tracking problem in the form of the paper's NMPC (Eqs. 15-16), solved
with CasADi's IPOPT on lbmsk's symbolic equations (:mod:`lbmsk.dynamics.symbolic`).

Setting: the model hangs from a fixed pelvis (the 6 pelvis coordinates held at 0: the pelvis
rows of Eq. 10 are the fixture's reaction and drop out); the 14 joints are driven by the 28 MTGs
of Eq. 12. Over ``duration`` seconds the right hip, knee and ankle follow a smooth swing
(θd = A (1 - cos(π t / T)) / 2) while every other joint is asked to stay at 0.

Transcription: N intervals of h = T / N, backward Euler, Eq. 10 kept implicit through the
inverse dynamics (no matrix inverse in the NLP)::

    θ[k+1] = θ[k] + h ω[k+1]                      a[k+1] = a[k] + h ȧ[k]
    ID(q[k+1], q̇[k+1], (ω[k+1] - ω[k]) / h)[6:] = τ_MTG(θ[k+1], ω[k+1], a[k+1])     (Eqs. 10, 12)
    J = Σ_k h [ W1ᵀ(θ - θd)² + W2ᵀ(ω - ωd)² + W3ᵀ a² + W4ᵀ ȧ² ]                      (Eq. 15)
    θmin <= θ <= θmax,  |ω| <= ωmax,  0 <= a <= 1,  -2/t_deact <= ȧ <= 2/t_act       (Eq. 16)

(the rate bounds are Eq. 9's extreme rates: u = 1 at a = 0 and u = 0 at a = 1).
θ[0], ω[0] are the reference's; a[0] is free.

    python examples/tracking_nmpc.py                        # 0.3 s, 30 nodes
    python examples/tracking_nmpc.py --duration 0.2 --nodes 20 --sex female --age 30 --height 1.65 --mass 60
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import warnings
from pathlib import Path

try:
    import lbmsk  # noqa: F401
except ImportError:  # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from lbmsk import Subject
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.dynamics.symbolic import require_casadi, symbolic_model

# Joint -> swing amplitude A (rad) of the reference; the other joints track 0.
DEFAULT_TRACKED = {"hip_flexion_r": 0.5, "knee_angle_r": -0.8, "ankle_angle_r": 0.2}
# Eq. 15 weights (per joint or per MTG; the paper gives no numbers)
W_THETA, W_OMEGA, W_ACT, W_ACT_RATE = 1e3, 1.0, 1.0, 1e-3


@dataclasses.dataclass
class TrackingResult:
    time: np.ndarray  # (N+1,) s
    theta: np.ndarray  # (N+1, 14) rad
    omega: np.ndarray  # (N+1, 14) rad/s
    activations: np.ndarray  # (2, N+1, 14): "+" and "-" MTGs
    activation_rate: np.ndarray  # (2, N, 14) 1/s
    reference: np.ndarray  # (N+1, 14) rad
    tracked: tuple[str, ...]
    status: str
    success: bool
    iterations: int
    cost: float
    solve_seconds: float

    def rms_error_deg(self) -> dict[str, float]:
        """RMS tracking error of the tracked joints, degrees."""
        err = np.degrees(self.theta - self.reference)
        return {name: float(np.sqrt(np.mean(err[:, JOINT_NAMES.index(name)] ** 2))) for name in self.tracked}


def reference(t: np.ndarray, duration: float, tracked: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """θd and ωd (N+1, 14) for the swing."""
    theta = np.zeros((t.size, 14))
    omega = np.zeros((t.size, 14))
    for name, amplitude in tracked.items():
        j = JOINT_NAMES.index(name)
        theta[:, j] = amplitude * (1.0 - np.cos(np.pi * t / duration)) / 2.0
        omega[:, j] = amplitude * np.pi / (2.0 * duration) * np.sin(np.pi * t / duration)
    return theta, omega


def solve_tracking(subject: Subject | None = None, duration: float = 0.3, nodes: int = 30,
                   tracked: dict[str, float] | None = None, max_iter: int = 300, print_level: int = 0) -> TrackingResult:
    """Build and solve the Eq. 15-16 problem (see the module docstring)."""
    cs = require_casadi()
    if subject is None:
        subject = Subject("male", 25, 1.80, 80.0, dominant="right")
    tracked = dict(DEFAULT_TRACKED if tracked is None else tracked)
    model = build_model(subject)
    params = mtg_parameters(subject)
    sym = symbolic_model(model, params)
    n, h = nodes, duration / nodes
    t = np.linspace(0.0, duration, n + 1)
    theta_ref, omega_ref = reference(t, duration, tracked)

    # One implicit step of Eq. 10 (joint rows, pelvis fixed) with Eq. 12 on the right-hand side.
    th0, om0, th1, om1, a1 = (cs.SX.sym(s, k) for s, k in (("th0", 14), ("om0", 14), ("th1", 14), ("om1", 14), ("a1", 28)))
    zeros6 = cs.SX.zeros(6)
    tau_id = sym.inverse_dynamics(cs.vertcat(zeros6, th1), cs.vertcat(zeros6, om1), cs.vertcat(zeros6, (om1 - om0) / h))[6:]
    tau_mtg = sym.mtg_torque(th1, om1, a1[:14], a1[14:])
    step = cs.Function("implicit_step", [th0, om0, th1, om1, a1], [tau_id - tau_mtg]).map(n)

    theta = cs.MX.sym("theta", 14, n + 1)
    omega = cs.MX.sym("omega", 14, n + 1)
    act = cs.MX.sym("act", 28, n + 1)
    rate = cs.MX.sym("act_rate", 28, n)
    w = cs.vertcat(cs.vec(theta), cs.vec(omega), cs.vec(act), cs.vec(rate))
    g = cs.vertcat(
        cs.vec(theta[:, 1:] - theta[:, :-1] - h * omega[:, 1:]),
        cs.vec(act[:, 1:] - act[:, :-1] - h * rate),
        cs.vec(step(theta[:, :-1], omega[:, :-1], theta[:, 1:], omega[:, 1:], act[:, 1:])) / 100.0,  # N·m / 100
    )
    cost = h * (W_THETA * cs.sumsqr(theta[:, 1:] - theta_ref[1:].T) + W_OMEGA * cs.sumsqr(omega[:, 1:] - omega_ref[1:].T)
                + W_ACT * cs.sumsqr(act[:, 1:]) + W_ACT_RATE * cs.sumsqr(rate))

    w_max = np.array([j.velocity for j in model.skeleton.joints[6:]])  # |ωmax| (Table 4)
    rate_lo, rate_hi = -2.0 / params.t_deact, 2.0 / params.t_act
    lb_theta = np.tile(params.theta_min[:, None], (1, n + 1))
    ub_theta = np.tile(params.theta_max[:, None], (1, n + 1))
    lb_omega, ub_omega = np.tile(-w_max[:, None], (1, n + 1)), np.tile(w_max[:, None], (1, n + 1))
    lb_theta[:, 0] = ub_theta[:, 0] = theta_ref[0]
    lb_omega[:, 0] = ub_omega[:, 0] = omega_ref[0]
    lbw = np.concatenate([lb_theta.ravel("F"), lb_omega.ravel("F"), np.zeros(28 * (n + 1)), np.full(28 * n, rate_lo)])
    ubw = np.concatenate([ub_theta.ravel("F"), ub_omega.ravel("F"), np.ones(28 * (n + 1)), np.full(28 * n, rate_hi)])
    w0 = np.concatenate([theta_ref.T.ravel("F"), omega_ref.T.ravel("F"), np.full(28 * (n + 1), 0.05), np.zeros(28 * n)])
    w0 = np.clip(w0, lbw, ubw)

    options = {"ipopt.print_level": print_level, "print_time": False, "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8,
               "ipopt.sb": "yes"}
    solver = cs.nlpsol("tracking", "ipopt", {"x": w, "f": cost, "g": g}, options)
    start = time.perf_counter()
    solution = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
    seconds = time.perf_counter() - start
    stats = solver.stats()
    x = solution["x"].full().ravel()
    sizes = [14 * (n + 1), 14 * (n + 1), 28 * (n + 1), 28 * n]
    parts = np.split(x, np.cumsum(sizes)[:-1])
    theta_v, omega_v = parts[0].reshape(n + 1, 14), parts[1].reshape(n + 1, 14)
    act_v, rate_v = parts[2].reshape(n + 1, 28), parts[3].reshape(n, 28)
    return TrackingResult(
        time=t, theta=theta_v, omega=omega_v,
        activations=np.stack([act_v[:, :14], act_v[:, 14:]]), activation_rate=np.stack([rate_v[:, :14], rate_v[:, 14:]]),
        reference=theta_ref, tracked=tuple(tracked), status=str(stats["return_status"]), success=bool(stats["success"]),
        iterations=int(stats["iter_count"]), cost=float(solution["f"]), solve_seconds=seconds,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=0.3, help="s (default 0.3)")
    parser.add_argument("--nodes", type=int, default=30, help="intervals (default 30)")
    parser.add_argument("--sex", default="male")
    parser.add_argument("--age", type=float, default=25.0)
    parser.add_argument("--height", type=float, default=1.80)
    parser.add_argument("--mass", type=float, default=80.0)
    parser.add_argument("--verbose", action="store_true", help="IPOPT's iteration log")
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject(args.sex, args.age, args.height, args.mass, dominant="right")
    start = time.perf_counter()
    result = solve_tracking(subject, args.duration, args.nodes, print_level=5 if args.verbose else 0)
    total = time.perf_counter() - start
    print(f"IPOPT: {result.status} after {result.iterations} iterations, cost {result.cost:.4g}; "
          f"solve {result.solve_seconds:.2f} s, total {total:.2f} s (model, symbols, NLP)")
    for name, rms in result.rms_error_deg().items():
        j = JOINT_NAMES.index(name)
        print(f"  {name:<16s} reference {np.degrees(result.reference[-1, j]):6.1f} deg at {args.duration:g} s, "
              f"reached {np.degrees(result.theta[-1, j]):6.1f} deg, RMS error {rms:.2f} deg")
    peak = result.activations.max(axis=(1, 2))
    print(f"  peak activation: '+' MTGs {peak[0]:.3f}, '-' MTGs {peak[1]:.3f}")
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main())
