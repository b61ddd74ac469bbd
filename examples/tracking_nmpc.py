"""The paper's NMPC (Eqs. 15-16, Fig. 7) on a suspended-leg swing, through lbmsk.control.nmpc.

Setting: the model hangs from a fixed pelvis; over ``duration`` seconds the right hip, knee and
ankle follow a smooth swing (θd = A (1 - cos(π t / T)) / 2). Two uses of the library:

* :func:`solve_tracking`: one horizon problem (:class:`lbmsk.control.nmpc_ocp.HorizonProblem`)
  over the whole swing, every joint free, the others asked to stay at 0 -- Eq. 15 under Eq. 16
  with backward-Euler dynamics, solved to convergence by Gauss-Newton SQP on HPIPM;
* :func:`main`: the closed loop (:func:`lbmsk.control.nmpc.solve_nmpc`): the excitation-level
  plant, re-planned every 10 ms over a 0.2 s horizon, the tracked joints free and the others held;
  ``--plant-strength 0.8`` makes the plant weaker than the controller's model.

    python examples/tracking_nmpc.py                          # closed loop, 0.4 s swing
    python examples/tracking_nmpc.py --plant-strength 0.8 --duration 0.3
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

# Joint -> swing amplitude A (rad) of the reference; the other joints track 0.
DEFAULT_TRACKED = {"hip_flexion_r": 0.5, "knee_angle_r": -0.8, "ankle_angle_r": 0.2}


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


def _subject(subject: Subject | None) -> Subject:
    if subject is not None:
        return subject
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Subject("male", 25, 1.80, 80.0, dominant="right")


def solve_tracking(subject: Subject | None = None, duration: float = 0.3, nodes: int = 30,
                   tracked: dict[str, float] | None = None, max_iter: int = 30) -> TrackingResult:
    """One Eq. 15-16 horizon over the whole swing, all 14 joints free (see the module docstring)."""
    from lbmsk.control.bounds import bounds
    from lbmsk.control.nmpc_ocp import HorizonProblem
    from lbmsk.control.weights import TrackingWeights
    from lbmsk.model.multibody import build_model
    from lbmsk.muscle.parameters import mtg_parameters

    subject = _subject(subject)
    tracked = dict(DEFAULT_TRACKED if tracked is None else tracked)
    model, params = build_model(subject), mtg_parameters(subject)
    t = np.linspace(0.0, duration, nodes + 1)
    theta_ref, omega_ref = reference(t, duration, tracked)
    ocp = HorizonProblem(model, params, JOINT_NAMES, np.zeros(20), nodes, duration / nodes, TrackingWeights(),
                         bounds(model, params), qp_tolerance=1e-10)
    x0 = np.concatenate([theta_ref[0], omega_ref[0], np.zeros(28)])
    guess = ocp.join(np.concatenate([theta_ref, omega_ref, np.zeros((nodes + 1, 28))], axis=1), np.zeros((nodes, ocp.nu)))
    start = time.perf_counter()
    step = ocp.solve(x0, guess, ocp.target(theta_ref, omega_ref), max_iter, tol=1e-9)
    seconds = time.perf_counter() - start
    states, inputs = ocp.split(step.w)
    act = states[:, 28:]
    rate = inputs[:, :28]
    converged = step.success and step.violation < 1e-7
    return TrackingResult(
        time=t, theta=states[:, :14], omega=states[:, 14:28],
        activations=np.stack([act[:, :14], act[:, 14:]]), activation_rate=np.stack([rate[:, :14], rate[:, 14:]]),
        reference=theta_ref, tracked=tuple(tracked), status=step.status, success=converged,
        iterations=step.iterations, cost=step.cost, solve_seconds=seconds,
    )


def main(argv: list[str] | None = None) -> int:
    from lbmsk.control.nmpc import NMPCProblem, Reference, solve_nmpc
    from lbmsk.model.multibody import build_model
    from lbmsk.muscle.parameters import mtg_parameters

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=0.4, help="s, the swing (default 0.4)")
    parser.add_argument("--horizon", type=float, default=0.2, help="s (default 0.2)")
    parser.add_argument("--period", type=float, default=0.01, help="s (default 0.01)")
    parser.add_argument("--plant-strength", type=float, default=1.0)
    parser.add_argument("--compile", action="store_true", help="compile the constraint Jacobian to C")
    args = parser.parse_args(argv)
    subject = _subject(None)
    model, params = build_model(subject), mtg_parameters(subject)
    t = np.linspace(0.0, args.duration, 201)
    theta, omega = reference(t, args.duration, DEFAULT_TRACKED)
    q, qd = np.zeros((t.size, 20)), np.zeros((t.size, 20))
    q[:, 6:], qd[:, 6:] = theta, omega
    problem = NMPCProblem(model, params, Reference(t, q, qd), horizon=args.horizon, period=args.period,
                          nodes=int(round(args.horizon / args.period)), coordinates=tuple(DEFAULT_TRACKED),
                          plant_strength=args.plant_strength, compile=args.compile)
    result = solve_nmpc(problem)
    summary = result.summary()
    print(f"{summary['steps']} steps of {args.period * 1e3:g} ms, horizon {args.horizon:g} s ({problem.nodes} nodes), "
          f"plant strength {args.plant_strength:g}: solve {summary['solve_time_s']['median'] * 1e3:.2f} ms median, "
          f"{summary['solve_time_s']['max'] * 1e3:.2f} ms max; real-time factor {summary['real_time_factor']['median']:.2f}; "
          f"{summary['failed_steps']} failed steps")
    for name, rms in summary["rms_error_deg"].items():
        print(f"  {name:<16s} RMS error {rms:.3f} deg (max {summary['max_abs_error_deg'][name]:.3f} deg)")
    return 0 if summary["failed_steps"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
