"""Real-time factor of forward simulation (lbmsk.dynamics.forward) against an ABA-only baseline.

Scenario: the excitation-driven model (20 free coordinates, 28 MTGs with Eq. 9 activation states,
passive torques on) of a male subject (25 y, 1.80 m, 80 kg), no contact (free flight), excitations
u = 0.06 + 0.04 sin(2π f t + φ) sampled at 1 kHz (f 1-3 Hz, a phase per MTG), from the neutral
posture at rest, for ``--seconds`` of simulated time (default 1).

Timed (best of ``--repeats``, time.perf_counter, one process, on one core):

* baseline: a bare Python loop of ``pin.aba`` calls, as many as RK4 at 1 kHz makes (4 per step);
* ABA-only model: the torque-driven level with zero torques, RK4 at 1 kHz -- the integrator and the
  right-hand side with nothing but ABA in it;
* the excitation-driven level with RK4 at 1 kHz: the integration alone (``integrate_rk4``) and the
  whole ``simulate()`` call (which also records qdd and the torques at every sample), with the
  compiled (numba) kernels and with the numpy reference kernels;
* the excitation-driven level with solve_ivp: RK45 and DOP853 at rtol 1e-6 / atol 1e-8, LSODA;
* accuracy of each against a DOP853 run at rtol = atol = 1e-11 (max |q| difference over the run);
* RK4-at-1-kHz stability vs activation level (the force-velocity slope of the MTGs on the light
  foot segments is a stiff damper: its eigenvalue grows with a).

The real-time factor is simulated time / wall time. Nothing is asserted about timings.

    python benchmarks/bench_simulation.py [--seconds 1] [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _quick import add_quick, apply_quick, exit_code  # noqa: E402

from lbmsk import Subject
from lbmsk._version import __version__
from lbmsk.dynamics.forward import ForwardDynamics, simulate
from lbmsk.dynamics.integrators import Integrator, integrate_rk4
from lbmsk.errors import SimulationError
from lbmsk.model.multibody import build_model
from lbmsk.muscle.mtg_kernels import numba_available
from lbmsk.muscle.parameters import mtg_parameters


def best(func, repeats: int) -> tuple[float, object]:
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = func()
        times.append(time.perf_counter() - start)
    return min(times), value


def excitations(seconds: float, rate_hz: float = 1000.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, seconds, int(round(seconds * rate_hz)) + 1)
    rng = np.random.default_rng(0)
    freq = rng.uniform(1.0, 3.0, size=(2, 1, 14))
    phase = rng.uniform(0.0, 2 * np.pi, size=(2, 1, 14))
    return t, 0.06 + 0.04 * np.sin(2 * np.pi * freq * t[None, :, None] + phase)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated time (default 1 s)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path, help="write the figures as JSON")
    add_quick(parser, seconds=0.05, repeats=1)
    args = apply_quick(parser.parse_args(argv))
    warnings.simplefilter("ignore")

    subject = Subject("male", 25, 1.80, 80.0, dominant="right")
    model = build_model(subject)
    params = mtg_parameters(subject)
    T = args.seconds
    dt = 1e-3
    n_steps = int(round(T / dt))
    t, u = excitations(T)
    zero_tau = (t, np.zeros((t.size, 20)))
    rows: list[tuple[str, float, float | None, int | None, float | None]] = []  # label, wall, rtf, nfev, error

    # Compile (or load from numba's cache) before timing; report the cost once.
    start = time.perf_counter()
    ForwardDynamics(model, "excitation", (t, u), params)
    if numba_available():
        integrate_rk4(ForwardDynamics(model, "excitation", (t, u), params), 0.0, 0.01, np.zeros(68), dt)
    warmup = time.perf_counter() - start

    pm, pd = model.pin_model, model.pin_model.createData()
    zq = np.zeros(20)

    def bare():
        for _ in range(4 * n_steps):
            pin.aba(pm, pd, zq, zq, zq)

    wall, _ = best(bare, args.repeats)
    rows.append((f"baseline: bare pin.aba loop, {4 * n_steps} calls", wall, T / wall, 4 * n_steps, None))
    baseline = wall

    reference = simulate(model, "excitation", (t, u), T, params=params,
                           integrator=Integrator(method="DOP853", rtol=1e-11, atol=1e-11, output_dt=1e-2))

    def error(result) -> float:
        step = max(1, int(round(1e-2 / (result.time[1] - result.time[0]))))
        q = result.q[::step]
        return float(np.abs(q - reference.q[: q.shape[0]]).max())

    torque_system = ForwardDynamics(model, "torque", zero_tau)
    x0 = torque_system.pack(zq, zq)
    wall, _ = best(lambda: integrate_rk4(torque_system, 0.0, T, x0, dt), args.repeats)
    rows.append(("ABA-only model (torque level, tau = 0), rk4 1 kHz, integration", wall, T / wall, 4 * n_steps, None))
    aba_only = wall

    kernels = ["numba", "numpy"] if numba_available() else ["numpy"]
    rk4_wall = {}
    for kernel in kernels:
        system = ForwardDynamics(model, "excitation", (t, u), params, kernel=kernel)
        xe = system.pack(zq, zq)
        wall, _ = best(lambda system=system, xe=xe: integrate_rk4(system, 0.0, T, xe, dt), args.repeats)
        rk4_wall[kernel] = wall
        rows.append((f"excitation, rk4 1 kHz, integration ({kernel} kernels)", wall, T / wall, 4 * n_steps, None))
        wall, result = best(lambda kernel=kernel: simulate(model, "excitation", (t, u), T, params=params, kernel=kernel,
                                               integrator=Integrator(method="rk4", dt=dt)), args.repeats)
        rows.append((f"excitation, rk4 1 kHz, whole simulate() ({kernel})", wall, T / wall, result.nfev, error(result)))

    for method, tol in (("RK45", (1e-6, 1e-8)), ("DOP853", (1e-6, 1e-8)), ("LSODA", (1e-6, 1e-8))):
        integrator = Integrator(method=method, rtol=tol[0], atol=tol[1], output_dt=1e-3)
        wall, result = best(lambda integrator=integrator: simulate(model, "excitation", (t, u), T, params=params,
                                                                            integrator=integrator),
                            max(1, args.repeats // 2))
        rows.append((f"excitation, solve_ivp {method} rtol {tol[0]:g} atol {tol[1]:g}, whole simulate()", wall, T / wall,
                     result.nfev, error(result)))

    # RK4 at 1 kHz against the activation level: where does it stop being usable?
    stability = []
    for level in (0.05, 0.2, 0.5, 1.0):
        const = np.full((2, 14), level)
        try:
            r = simulate(model, "excitation", lambda tt, const=const: const, 0.3, params=params, a0=const,
                           integrator=Integrator(method="rk4", dt=dt))
            ref = simulate(model, "excitation", lambda tt, const=const: const, 0.3, params=params, a0=const,
                             integrator=Integrator(method="LSODA", rtol=1e-9, atol=1e-10, output_dt=dt))
            stability.append((level, "finite", float(np.abs(r.q - ref.q).max())))
        except SimulationError as exc:
            stability.append((level, f"diverged ({str(exc)[:60]}...)", None))

    print(f"lbmsk {__version__}, Python {platform.python_version()}, Pinocchio {pin.__version__}, NumPy {np.__version__}, "
          f"numba {'yes' if numba_available() else 'no'}; {platform.machine()}; {T:g} s simulated, best of {args.repeats}")
    print(f"numba compile / cache load before timing: {warmup:.2f} s")
    print()
    print(f"| {'case':<78} | {'wall [ms]':>9} | {'real-time x':>11} | {'evals':>6} | {'µs/eval':>7} | {'max |q - ref|':>13} |")
    print(f"|{'-' * 80}|{'-' * 11}:|{'-' * 12}:|{'-' * 7}:|{'-' * 8}:|{'-' * 14}:|")
    for label, wall, rtf, nfev, err in rows:
        per = f"{1e6 * wall / nfev:.2f}" if nfev else ""
        print(f"| {label:<78} | {1e3 * wall:9.1f} | {rtf:11.1f} | {nfev or '':>6} | {per:>7} | "
              f"{'' if err is None else f'{err:.2e}':>13} |")
    print()
    print("excitation rk4 1 kHz (integration) / ABA-only model: "
          + ", ".join(f"{k} {rk4_wall[k] / aba_only:.2f}x" for k in kernels)
          + "; / bare ABA loop: " + ", ".join(f"{k} {rk4_wall[k] / baseline:.2f}x" for k in kernels))
    print("rk4 at 1 kHz vs constant activation (0.3 s, a0 = u): "
          + "; ".join(f"a = {lvl:g}: {state}" + ("" if e is None else f", max |q - LSODA| {e:.1e}") for lvl, state, e in stability))
    if args.json:
        args.json.write_text(json.dumps({
            "seconds": T, "repeats": args.repeats, "warmup_s": warmup,
            "rows": [{"case": r[0], "wall_s": r[1], "real_time_factor": r[2], "evaluations": r[3], "max_q_error": r[4]}
                     for r in rows],
            "rk4_stability": [{"activation": s[0], "state": s[1], "max_q_error": s[2]} for s in stability],
        }, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
