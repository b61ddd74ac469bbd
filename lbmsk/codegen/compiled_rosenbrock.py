"""The excitation-driven model by the two-stage Rosenbrock method ROS2 at a fixed step, in
generated C: a linearly implicit (L-stable, second-order) integrator for strong activations,
where RK4 at 1 kHz is off by up to 0.8 rad (benchmarks/bench_forward_stiff.py), with the whole
run in one call as :func:`lbmsk.codegen.compiled_forward.compiled_excitation_rk4`.

ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999, SIAM J. Sci. Comput. 20: 1456), γ = 1 + 1/√2,
W = 1 - γ h J with J = ∂f/∂x the exact Jacobian (CasADi's AD of the one right-hand side)::

    W k1 = f(t, x),   W k2 = f(t + h, x + h k1) - 2 k1,   x' = x + h (3 k1 + k2) / 2

J has the block structure of x = [q, q', a]: rows q are [0, 1, 0], rows a are diag(∂ȧ/∂a) (Eq. 9
is per MTG), so W k = r reduces to one 20 x 20 solve with N = 1 - γh B - (γh)² A
(A = ∂q''/∂q, B = ∂q''/∂q', C = ∂q''/∂a)::

    k_a = r_a / (1 - γh ∂ȧ/∂a),   N k_q' = r_q' + γh (A r_q + C k_a),   k_q = r_q + γh k_q'

N⁻¹ by CasADi's QR (codegen-able) once per Jacobian. The excitations are taken at t and t + h.
The Jacobian costs about 30 right-hand sides and is most of a step: ``jacobian_every`` = m keeps
it for m steps (a W-method; ROS2 stays second order).

Measured (benchmarks/bench_forward_stiff.py --compiled, 0.3 s at constant u = a(0) = 0.2 / 0.5 /
1.0, load 2.5, against Radau at 1e-10): at 1 kHz with J every step 7.3-7.5x real time, max |Δq|
1.2e-3 / 1.8e-3 / 2.1e-3 rad; J every 10 steps 39x, 5.1e-3 / 6.5e-3 / 7.0e-3 rad; RK4 at 1 kHz
is off by 4.5e-2 / 0.47 / 0.79 rad, scipy's Radau with this right-hand side and Jacobian in C
(5e-8 rad) runs at 1.4-1.8x. The Jacobian (164,000 instructions) makes the C slow to compile at -O2;
it is built at -O1 (about 1 min, cached).
"""

from __future__ import annotations

import os
from typing import Any

from lbmsk.codegen.compiled_forward import N_MTG, STIFF_FLAGS, CompiledExcitationRun, _compiled, excitation_rhs, with_host_level
from lbmsk.errors import InputError
from lbmsk.model.coordinates import N_COORDINATES

GAMMA = 1.0 + 2.0 ** -0.5


def ros2_block(rhs: Any, dt: float, steps: int):
    """CasADi Function ``(x_last, X) = block(x, U)``: ``steps`` ROS2 steps with J taken at the
    block's first state (a W-method: ROS2 keeps order 2 with any W; a fresh J each step is the
    Rosenbrock method); U (56, steps) holds [u(t), u(t + dt)] of each step, X (68, steps) the
    states after each step."""
    # deferred for start-up: lbmsk.codegen.symbolic 43 ms
    from lbmsk.codegen.symbolic import require_casadi

    cs = require_casadi()
    n, nx = N_COORDINATES, rhs.size1_in(0)
    xs, us = cs.SX.sym("x", nx), cs.SX.sym("u", N_MTG)
    jac = cs.Function("lbmsk_excitation_jacobian", [xs, us], [cs.densify(cs.jacobian(rhs(xs, us), xs))])
    x, U = cs.MX.sym("x", nx), cs.MX.sym("U", 2 * N_MTG, steps)
    J = jac(x, U[:N_MTG, 0])
    gh = GAMMA * dt
    A, C = J[n:2 * n, :n], J[n:2 * n, 2 * n:]
    w_a = 1.0 - gh * cs.diag(J[2 * n:, 2 * n:])
    n_inv = cs.solve(cs.DM.eye(n) - gh * J[n:2 * n, n:2 * n] - gh * gh * A, cs.DM.eye(n), "qr")  # once a block

    def w_solve(r):
        r_q, r_v, r_a = r[:n], r[n:2 * n], r[2 * n:]
        k_a = r_a / w_a
        k_v = cs.mtimes(n_inv, r_v + gh * (cs.mtimes(A, r_q) + cs.mtimes(C, k_a)))
        return cs.vertcat(r_q + gh * k_v, k_v, k_a)

    states = []
    state = x
    for k in range(steps):
        k1 = w_solve(rhs(state, U[:N_MTG, k]))
        k2 = w_solve(rhs(state + dt * k1, U[N_MTG:, k]) - 2.0 * k1)
        state = state + dt * (1.5 * k1 + 0.5 * k2)
        states.append(state)
    return cs.Function("lbmsk_ros2_block", [x, U], [state, cs.horzcat(*states)], ["x", "U"], ["x_last", "X"])


def compiled_excitation_ros2(skeleton: Any, params: Any, dt: float, n_steps: int, *, jacobian_every: int = 1,
                             cache_dir: str | os.PathLike[str] | None = None,
                             flags: tuple[str, ...] | None = None) -> CompiledExcitationRun:
    """Generate, compile (or reuse from the cache) and load the ROS2 run of ``n_steps`` steps of
    ``dt`` s, the Jacobian evaluated every ``jacobian_every`` steps (which must divide
    ``n_steps``); ``run(x0, u2)`` with u2 (n_steps, 56) = the excitations at t and t + dt of each
    step, or ``simulate(time, u, x0)`` as for RK4."""

    if jacobian_every < 1 or n_steps % jacobian_every:
        raise InputError(f"jacobian_every ({jacobian_every}) must be a positive divisor of n_steps ({n_steps})")
    block = ros2_block(excitation_rhs(skeleton, params), dt, jacobian_every)
    run = block.mapaccum("lbmsk_ros2_run", n_steps // jacobian_every)
    library, (function,) = _compiled([run], "lbmsk_ros2", with_host_level(flags, STIFF_FLAGS), cache_dir)
    return CompiledExcitationRun(dt, n_steps, library, function, stage_offsets=(0.0, 1.0), output=1)
