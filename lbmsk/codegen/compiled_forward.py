"""The excitation-driven model (Eqs. 9, 10, 12-14) integrated by RK4 in generated C: the whole
fixed-step run is one call, with no Python between steps.

Pinocchio's ABA through its Python binding costs about 7 us a call, so any integrator that calls
it from Python four times a step stays below about 40x real time at 1 kHz
(benchmarks/bench_forward_compiled.py). Here the right-hand side is built once as CasADi
expressions from the one definition of each equation -- the articulated-body algorithm of
:mod:`lbmsk.codegen.symbolic_aba` (each joint's own frame, over the same skeleton as the
Pinocchio model), the MTG torques of :func:`lbmsk.codegen.symbolic.mtg_torque_expr` and Eq. 9
from :mod:`lbmsk.muscle.equations` bound to CasADi. One RK4 step is a CasADi function;
``mapaccum`` chains ``n_steps`` of them; CasADi writes C for it, the system compiler builds a
shared library (:func:`lbmsk.codegen.export.compile_shared_library`), cached per subject, step
and length under the hash of the code and flags, and ctypes calls it on the numpy buffers.

Measured (benchmarks/README.md; 2 cores shared with other jobs): the same trajectory as
:func:`lbmsk.dynamics.forward.simulate`'s RK4 to 1e-13 (tests/unit/codegen/test_compiled_forward.py: 1e-11
over 40 steps from a random state); 1 s at 1 kHz in 7.6-9.2 ms with the default flags
(``-march=x86-64-v3`` where the CPU has it, :mod:`lbmsk.codegen.cpu_level`), 108-132x real
time depending on the machine's state (portable flags 8.5-10.1 ms, 99-118x) (simulate() 12x with numba, 2.2x with the numpy kernels or without
numba; at load 4.5 all halve: 57x). The right-hand side is 5,469 CasADi instructions (the ABA 4,163 of them; 9,391 and 8,083
with the former ground-frame ABA); the libm calls (28 exp, 17 sin/cos pairs) are about a quarter
of the run. The first call builds the library in about 10 s (gcc -O2; the CasADi expressions and
code generation, 0.5 s, are repeated on each call to find the cached library). An RK4 step that
calls the right-hand side as a C function (an MX step) builds in 4 s instead of 19 s but runs
about 5 % slower, so the step is one flat SX function.

State x = [q (20), qd (20), a (28)] as in :mod:`lbmsk.dynamics.forward` ("excitation" level,
nothing locked, no loads, passive torques on); the excitations are linearly interpolated between
their samples at each RK4 stage time (t, t + dt/2, t + dt), as :class:`~lbmsk.dynamics.signals.Signal`
does. :class:`StiffExcitationSolver` is scipy's Radau / BDF with the exact Jacobian, by CasADi's
virtual machine or (``compiled=True``) as generated C (1.4-2.2x real time at strong activations,
scipy's Python step logic being the cost); :mod:`lbmsk.codegen.compiled_rosenbrock` is a
fixed-step stiff integrator entirely in C (7-39x). Needs casadi (``lbmsk[symbolic]``) and a C
compiler.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk.errors import InputError, SimulationError
from lbmsk.model.coordinates import JOINT_SLICE, N_COORDINATES

N_MTG = 28


def excitation_rhs(skeleton: Any, params: Any):
    """CasADi Function ``xdot = f(x (68), u (28))`` of the excitation-driven model."""
    # deferred for start-up: lbmsk.codegen.symbolic 45 ms, lbmsk.codegen.symbolic_aba 44 ms, lbmsk.muscle.equations 4 ms
    from lbmsk.codegen.symbolic import mtg_torque_expr, require_casadi
    from lbmsk.codegen.symbolic_aba import aba_expr
    from lbmsk.muscle.equations import bind, casadi_primitives

    cs = require_casadi()
    eq = bind(casadi_primitives())
    n = N_COORDINATES
    x = cs.SX.sym("x", 2 * n + N_MTG)
    u = cs.SX.sym("u", N_MTG)
    q, qd, a = x[:n], x[n:2 * n], x[2 * n:]
    theta, omega = q[JOINT_SLICE.start:JOINT_SLICE.stop], qd[JOINT_SLICE.start:JOINT_SLICE.stop]
    m = n - JOINT_SLICE.start
    tau_joints = mtg_torque_expr(params, theta, omega, a[:m], a[m:])
    tau = cs.vertcat(cs.SX.zeros(JOINT_SLICE.start), tau_joints)
    qdd = aba_expr(skeleton, q, qd, tau)
    adot = cs.vertcat(*[eq.activation_rate(u[i], a[i], float(params.t_act), float(params.t_deact)) for i in range(N_MTG)])
    return cs.Function("lbmsk_excitation_rhs", [x, u], [cs.vertcat(qd, qdd, adot)], ["x", "u"], ["xdot"])


def rk4_step(rhs, dt: float):
    """CasADi Function ``x_next = step(x, u3)``, u3 = [u(t), u(t + dt/2), u(t + dt)] (84)."""
    # deferred for start-up: lbmsk.codegen.symbolic 45 ms
    from lbmsk.codegen.symbolic import require_casadi

    cs = require_casadi()
    x = cs.SX.sym("x", rhs.size1_in(0))
    u3 = cs.SX.sym("u3", 3 * N_MTG)
    u0, uh, u1 = u3[:N_MTG], u3[N_MTG:2 * N_MTG], u3[2 * N_MTG:]
    k1 = rhs(x, u0)
    k2 = rhs(x + 0.5 * dt * k1, uh)
    k3 = rhs(x + 0.5 * dt * k2, uh)
    k4 = rhs(x + dt * k3, u1)
    return cs.Function("lbmsk_rk4_step", [x, u3], [x + dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)], ["x", "u3"], ["x_next"])


def _address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]  # ten times quicker than array.ctypes.data


class _CFunction:
    """A dense CasADi-generated C function called through ctypes on numpy buffers. (CasADi's own
    Python call converts every input and output element by element: about 20 ms each way for the
    (84, 1000) excitations and (68, 1000) states, more than the whole run.)"""

    def __init__(self, library: Path, name: str, file_stem: str):
        import ctypes

        lib = ctypes.CDLL(str(library))
        if lib[f"{file_stem}_casadi_int_size"]() != 8:
            raise SimulationError(f"{library}: the generated C does not use 64-bit casadi_int")
        self._int = ctypes.c_int64
        sparsity = lib[f"{name}_sparsity_in"], lib[f"{name}_sparsity_out"]
        for f in sparsity:
            f.restype = ctypes.POINTER(self._int)
        counts = [lib[f"{name}_n_in"], lib[f"{name}_n_out"]]
        for f in counts:
            f.restype = self._int
        self.shapes = tuple(tuple((int(sp(i)[0]), int(sp(i)[1])) for i in range(int(n())))
                            for sp, n in zip(sparsity, counts))
        if any(sp(i)[2] != 1 for sp, n in zip(sparsity, counts) for i in range(int(n()))):  # CasADi's dense marker
            raise SimulationError(f"{library}: {name} has a sparse input or output; only dense ones are supported")
        sizes = [self._int() for _ in range(4)]
        lib[f"{name}_work"](*(ctypes.byref(s) for s in sizes))
        n_arg, n_res, n_iw, n_w = (int(s.value) for s in sizes)
        self._arg = (ctypes.c_void_p * n_arg)()
        self._res = (ctypes.c_void_p * n_res)()
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1))
        self._eval = lib[name]
        self._eval.restype = ctypes.c_int
        self._eval.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        self._work = (self._iw.ctypes.data, self._w.ctypes.data)
        self._sizes = tuple(rows * cols for rows, cols in self.shapes[0])
        self._lib = lib  # keep the library loaded
        self.name = str(name)

    def __call__(self, *inputs: np.ndarray) -> list[np.ndarray]:
        """Inputs and outputs as (cols, rows) C-ordered arrays (= CasADi's column-major (rows, cols)).
        Not thread-safe: one work buffer per function."""
        if len(inputs) != len(self._sizes):
            raise InputError(f"{self.name} takes {len(self._sizes)} inputs, got {len(inputs)}")
        keep = []
        for k, (size, x) in enumerate(zip(self._sizes, inputs)):
            buf = np.ascontiguousarray(x, dtype=float)
            if buf.size != size:
                raise InputError(f"{self.name}: input {k} has {buf.size} values, expected {size}")
            keep.append(buf)
            self._arg[k] = _address(buf)
        outputs = [np.empty((cols, rows)) for rows, cols in self.shapes[1]]
        for k, out in enumerate(outputs):
            self._res[k] = _address(out)
        status = self._eval(self._arg, self._res, *self._work, 0)
        if status != 0:
            raise SimulationError(f"{self.name} returned {status}")
        return outputs


@dataclasses.dataclass
class CompiledExcitationRun:
    """``run(x0, us)`` -> states after each step (n_steps, 68); ``us`` (n_steps, 28 k): the
    excitations at each step's k stage times t + offset dt (RK4: offsets 0, 1/2, 1). Built by
    :func:`compiled_excitation_rk4` (or :func:`lbmsk.codegen.compiled_rosenbrock.compiled_excitation_ros2`)."""

    dt: float
    n_steps: int
    library: Path
    function: _CFunction
    stage_offsets: tuple[float, ...] = (0.0, 0.5, 1.0)
    output: int = 0  # which output of the function holds the states

    def run(self, x0: np.ndarray, us: np.ndarray) -> np.ndarray:
        return self.function(np.asarray(x0, dtype=float), np.asarray(us, dtype=float))[self.output]

    def simulate(self, time: np.ndarray, u: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(times (n_steps + 1,), states (n_steps + 1, 68)) from t = time[0], with excitations
        ``u`` (2, len(time), 14) sampled at ``time`` and linearly interpolated (held at the ends)."""
        time = np.asarray(time, dtype=float)
        t = time[0] + self.dt * np.arange(self.n_steps + 1)
        flat = np.asarray(u, dtype=float).transpose(1, 0, 2).reshape(len(time), N_MTG)
        stage = (t[:-1, None] + self.dt * np.asarray(self.stage_offsets)[None, :]).ravel()
        us = _interp_rows(stage, time, flat).reshape(self.n_steps, len(self.stage_offsets) * N_MTG)
        states = self.run(x0, us)
        return t, np.vstack([np.asarray(x0, dtype=float)[None], states])


CompiledExcitationRK4 = CompiledExcitationRun


def _interp_rows(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """np.interp of every column of ``fp`` (len(xp), k) at ``x``, held at the ends, in one pass
    (28 separate np.interp calls cost about 1 ms, a tenth of the compiled run)."""
    if len(xp) == 1:
        return np.repeat(fp[:1], len(x), axis=0)
    j = np.clip(np.searchsorted(xp, x, side="right") - 1, 0, len(xp) - 2)
    s = np.clip(x, xp[0], xp[-1])[:, None]
    slopes = np.diff(fp, axis=0) / np.diff(xp)[:, None]
    return fp[j] + (s - xp[j, None]) * slopes[j]


# -std=c89 selects CasADi's own pre-C99 ``x > y ? x : y`` for casadi_fmax (the same value: the MTG
# ramps' second argument is the constant 0), which -fno-semantic-interposition lets gcc inline, instead
# of 112 calls a right-hand side through the PLT to libm's fmax: about 8 % of the run.
DEFAULT_FLAGS = ("-O2", "-std=c89", "-fno-semantic-interposition")
# The Jacobian is 164,000 instructions: gcc -O2 takes about 5 min on it, -O1 under 1 min.
STIFF_FLAGS = ("-O1", "-std=c89", "-fno-semantic-interposition")


def with_host_level(flags: tuple[str, ...] | None, base: tuple[str, ...]) -> tuple[str, ...]:
    """``flags`` if given, else ``base`` and this machine's instruction-set level
    (:func:`lbmsk.codegen.cpu_level.host_level_flags`: the same values, about 12 % faster)."""
    if flags is not None:
        return tuple(flags)
    # deferred for start-up: lbmsk.codegen.cpu_level 8 ms, lbmsk.codegen.export 71 ms
    from lbmsk.codegen.cpu_level import host_level_flags
    from lbmsk.codegen.export import find_compiler

    try:
        compiler = tuple(find_compiler())
    except InputError:  # no compiler: only a library cached with the base flags can serve
        return tuple(base)
    return tuple(base) + host_level_flags(compiler)


def _compiled(functions: list[Any], stem: str, flags: tuple[str, ...],
              cache_dir: str | os.PathLike[str] | None) -> tuple[Path, list[_CFunction]]:
    """Generate C for CasADi ``functions`` into one file, compile it (or reuse the library cached
    under the hash of the code and flags) and load each function."""
    # deferred for start-up: lbmsk.codegen.export 71 ms
    from lbmsk.codegen.export import cache_dir as default_cache_dir
    from lbmsk.codegen.export import cached_library

    library = cached_library(functions, stem, flags, cache_dir if cache_dir is not None else default_cache_dir("compiled_forward"))
    return library, [_CFunction(library, f.name(), stem) for f in functions]


def compiled_excitation_rk4(skeleton: Any, params: Any, dt: float, n_steps: int, *,
                            cache_dir: str | os.PathLike[str] | None = None,
                            flags: tuple[str, ...] | None = None) -> CompiledExcitationRK4:
    """Generate, compile (or reuse from the cache) and load the RK4 run of ``n_steps`` steps of
    ``dt`` s for one subject's ``skeleton`` and MTG ``params``. ``flags``: the C compiler's, by
    default :data:`DEFAULT_FLAGS` and this machine's instruction-set level (:func:`with_host_level`)."""
    run = rk4_step(excitation_rhs(skeleton, params), dt).mapaccum("lbmsk_rk4_run", n_steps)
    library, (function,) = _compiled([run], "lbmsk_rk4", with_host_level(flags, DEFAULT_FLAGS), cache_dir)
    return CompiledExcitationRK4(dt, n_steps, library, function)


@dataclasses.dataclass
class StiffRun:
    """A :func:`simulate_excitation_stiff` result: ``time`` (n,), ``x`` (n, 68), solver counts."""

    time: np.ndarray
    x: np.ndarray
    nfev: int
    njev: int
    nlu: int


class StiffExcitationSolver:
    """The excitation-driven model by scipy's implicit ``Radau`` (or ``BDF``) with the exact
    Jacobian of the right-hand side by CasADi's algorithmic differentiation (a finite-difference
    Jacobian costs 68 evaluations; LSODA spends most of its time on them). For strong activations,
    where fixed-step RK4 at 1 kHz is inaccurate (benchmarks/bench_forward_stiff.py). Building the
    functions (once per subject) takes a few seconds; ``run`` then integrates.

    ``compiled=True``: the right-hand side and its Jacobian as generated C (compiled once and
    cached as :func:`compiled_excitation_rk4`'s run) instead of CasADi's SX virtual machine."""

    def __init__(self, skeleton: Any, params: Any, *, compiled: bool = False,
                 cache_dir: str | os.PathLike[str] | None = None, flags: tuple[str, ...] | None = None):
        # deferred for start-up: lbmsk.codegen.symbolic 45 ms
        from lbmsk.codegen.symbolic import require_casadi

        cs = require_casadi()
        self.rhs = excitation_rhs(skeleton, params)
        x, u = cs.SX.sym("x", self.rhs.size1_in(0)), cs.SX.sym("u", N_MTG)
        self.jacobian = cs.Function("lbmsk_excitation_jacobian", [x, u], [cs.densify(cs.jacobian(self.rhs(x, u), x))])
        if compiled:
            _, (f, jac) = _compiled([self.rhs, self.jacobian], "lbmsk_excitation", with_host_level(flags, STIFF_FLAGS), cache_dir)
            self._f = lambda s, v: f(s, v)[0].ravel()
            self._jac = lambda s, v: jac(s, v)[0].T  # column-major (68, 68)
        else:
            self._f = lambda s, v: np.asarray(self.rhs(s, v)).ravel()
            self._jac = lambda s, v: np.asarray(self.jacobian(s, v))

    def run(self, excitation: Any, t_end: float, x0: np.ndarray, *, method: str = "Radau", rtol: float = 1e-6,
            atol: float = 1e-8, output_dt: float = 1e-3) -> StiffRun:
        """``excitation``: a callable t -> (2, 14) or a constant (2, 14) array; state as module doc."""
        from scipy.integrate import solve_ivp

        constant = None if callable(excitation) else np.asarray(excitation, dtype=float).reshape(N_MTG)

        def inputs(t: float) -> np.ndarray:
            return constant if constant is not None else np.asarray(excitation(t), dtype=float).reshape(N_MTG)

        f, jac = self._f, self._jac
        solution = solve_ivp(lambda t, s: f(s, inputs(t)), (0.0, t_end), np.asarray(x0, dtype=float), method=method,
                             rtol=rtol, atol=atol, jac=lambda t, s: jac(s, inputs(t)),
                             t_eval=np.linspace(0.0, t_end, int(round(t_end / output_dt)) + 1))
        if not solution.success:
            raise SimulationError(f"solve_ivp ({method}) stopped at t = {solution.t[-1]:.6g} s: {solution.message}")
        return StiffRun(solution.t, solution.y.T, int(solution.nfev), int(solution.njev), int(solution.nlu))
