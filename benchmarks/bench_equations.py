"""Benchmark: evaluation time of the exported M(q) and F(q, q̇) (and the Eq. 12 MTG torque) as
CasADi functions and as compiled C, against Pinocchio's ``crba`` and ``nonLinearEffects``.

Run as ``python benchmarks/bench_equations.py [--frames N] [--repeats R] [--json OUT]``. For each
function it prints µs per evaluation (best of R repeats over N random states, ``time.perf_counter``):

* Pinocchio from Python: a loop of ``pin.crba`` / ``pin.nonLinearEffects`` (C++ behind a Boost.Python
  call; the M timing includes nothing else, crba fills the upper triangle only);
* the CasADi ``Function`` called from Python once per state (numeric DM in and out), and the same
  function ``.map(N)`` over all states in one call (the per-call overhead amortised);
* the generated C, compiled here with ``cc -O2``: called through ctypes once per state
  (preallocated buffers, :meth:`lbmsk.codegen.export.CompiledFunction.call_into`), and in a C loop over
  the same states (a small harness timed with ``clock_gettime``: the cost of the code itself).

Needs casadi (``pip install 'lbmsk[symbolic]'``) and a C compiler. Asserts nothing about timings.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

try:
    import lbmsk  # noqa: F401
except ImportError:  # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import pinocchio as pin
from _quick import add_quick, apply_quick, exit_code  # noqa: E402

from lbmsk import Subject
from lbmsk._version import __version__
from lbmsk.codegen.export import C_BASENAME, CompiledEquations, export_equations, find_compiler
from lbmsk.codegen.symbolic import require_casadi, symbolic_model
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import joint_torque

HARNESS = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "lbmsk_equations.h"

static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }

int main(int argc, char **argv) {
    long n = atol(argv[1]), repeats = atol(argv[2]), i, r;
    double *q = malloc(sizeof(double) * LBMSK_NQ * n), *qd = malloc(sizeof(double) * LBMSK_NQ * n);
    double M[LBMSK_NQ * LBMSK_NQ], F[LBMSK_NQ], sink = 0.0, best_m = 1e30, best_f = 1e30, t0;
    double w[lbmsk_mass_matrix_SZ_W + lbmsk_bias_force_SZ_W + 1];
    casadi_int iw[1];
    const double *arg[2]; double *res[1];
    FILE *in = fopen(argv[3], "rb");
    if (!in || fread(q, sizeof(double), LBMSK_NQ * n, in) != (size_t)(LBMSK_NQ * n)
            || fread(qd, sizeof(double), LBMSK_NQ * n, in) != (size_t)(LBMSK_NQ * n)) return 2;
    fclose(in);
    for (r = 0; r < repeats; ++r) {
        t0 = now();
        for (i = 0; i < n; ++i) { arg[0] = q + LBMSK_NQ * i; res[0] = M; lbmsk_mass_matrix(arg, res, iw, w, 0); sink += M[9 * LBMSK_NQ + 9]; }
        t0 = now() - t0; if (t0 < best_m) best_m = t0;
        t0 = now();
        for (i = 0; i < n; ++i) { arg[0] = q + LBMSK_NQ * i; arg[1] = qd + LBMSK_NQ * i; res[0] = F; lbmsk_bias_force(arg, res, iw, w, 0); sink += F[9]; }
        t0 = now() - t0; if (t0 < best_f) best_f = t0;
    }
    printf("%.6f %.6f %g\n", 1e6 * best_m / n, 1e6 * best_f / n, sink);
    return 0;
}
"""


def best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=2000, help="random states per repeat (default 2000)")
    parser.add_argument("--repeats", type=int, default=7, help="best of (default 7)")
    parser.add_argument("--json", type=Path, help="also write the figures as JSON")
    add_quick(parser, frames=20, repeats=1)
    args = apply_quick(parser.parse_args(argv))
    cs = require_casadi()
    n, repeats = args.frames, args.repeats
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 25, 1.80, 80.0, dominant="right")
    model = build_model(subject)
    params = mtg_parameters(subject)
    t0 = time.perf_counter()
    sym = symbolic_model(model, params)
    t_build = time.perf_counter() - t0
    pm, pd = model.pin_model, model.pin_data
    rng = np.random.default_rng(0)
    q = np.ascontiguousarray(np.concatenate([rng.uniform(-1, 1, (n, 3)), rng.uniform(-1.5, 1.5, (n, 17))], axis=1))
    qd = np.ascontiguousarray(rng.uniform(-5, 5, (n, 20)))
    theta, omega = np.ascontiguousarray(q[:, 6:]), np.ascontiguousarray(qd[:, 6:])
    a_pos, a_neg = rng.random((n, 14)), rng.random((n, 14))

    results: dict[str, float] = {}
    us = 1e6 / n

    def loop(fn):
        return best_of(lambda: [fn(k) for k in range(n)], repeats) * us

    results["pinocchio_crba"] = loop(lambda k: pin.crba(pm, pd, q[k]))
    results["pinocchio_nonLinearEffects"] = loop(lambda k: pin.nonLinearEffects(pm, pd, q[k], qd[k]))
    results["mtg_joint_torque_numpy_per_call"] = loop(lambda k: joint_torque(params, a_pos[k], a_neg[k], theta[k], omega[k]))
    results["mtg_joint_torque_numpy_batched"] = best_of(lambda: joint_torque(params, a_pos, a_neg, theta, omega), repeats) * us

    results["casadi_M_per_call"] = loop(lambda k: sym.mass_matrix(q[k]))
    results["casadi_F_per_call"] = loop(lambda k: sym.bias_force(q[k], qd[k]))
    results["casadi_mtg_per_call"] = loop(lambda k: sym.mtg_torque(theta[k], omega[k], a_pos[k], a_neg[k]))
    m_map, f_map, t_map = sym.mass_matrix.map(n), sym.bias_force.map(n), sym.mtg_torque.map(n)
    qT, qdT = q.T.copy(), qd.T.copy()
    results["casadi_M_map"] = best_of(lambda: m_map(qT), repeats) * us
    results["casadi_F_map"] = best_of(lambda: f_map(qT, qdT), repeats) * us
    results["casadi_mtg_map"] = best_of(lambda: t_map(theta.T, omega.T, a_pos.T, a_neg.T), repeats) * us

    compiler = find_compiler()
    with tempfile.TemporaryDirectory(prefix="lbmsk-bench-") as tmp_name:
        tmp = Path(tmp_name)
        t0 = time.perf_counter()
        export = export_equations(sym, tmp / "eq", compile=True)
        t_export = time.perf_counter() - t0
        eq = CompiledEquations(export.library)
        # ctypes: inputs copied into bound buffers, then one foreign call
        q_in, qd_in, M_out, F_out = np.empty(20), np.empty(20), np.empty(400), np.empty(20)
        mtg_in, T_out = [np.empty(14) for _ in range(4)], np.empty(14)
        fm, ff, ft = eq.mass_matrix, eq.bias_force, eq.mtg_torque
        fm.bind([q_in], [M_out])
        ff.bind([q_in, qd_in], [F_out])
        ft.bind(mtg_in, [T_out])

        def c_m(k):
            q_in[:] = q[k]
            fm.evaluate()

        def c_f(k):
            q_in[:] = q[k]
            qd_in[:] = qd[k]
            ff.evaluate()

        mtg_src = (theta, omega, a_pos, a_neg)

        def c_t(k):
            for buf, src in zip(mtg_in, mtg_src):
                buf[:] = src[k]
            ft.evaluate()

        results["c_ctypes_M_per_call"] = loop(c_m)
        results["c_ctypes_F_per_call"] = loop(c_f)
        results["c_ctypes_mtg_per_call"] = loop(c_t)
        results["c_ctypes_call_only_M"] = loop(lambda k: fm.evaluate())
        # accuracy of what was timed
        k = n // 2
        M_pin = pin.crba(pm, pd, q[k])
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        acc = {
            "M_casadi_vs_pinocchio": float(np.abs(sym.mass_matrix(q[k]).full() - M_pin).max()),
            "M_c_vs_pinocchio": float(np.abs(eq.mass_matrix(q[k]) - M_pin).max()),
            "F_c_vs_pinocchio": float(np.abs(eq.bias_force(q[k], qd[k]) + pin.nonLinearEffects(pm, pd, q[k], qd[k])).max()),
        }
        (tmp / "states.bin").write_bytes(q.tobytes() + qd.tobytes())
        (tmp / "harness.c").write_text(HARNESS)
        exe = tmp / "harness"
        subprocess.run([*compiler, "-O2", "-std=c99", "-I", str(export.directory), str(tmp / "harness.c"),
                        str(export.directory / f"{C_BASENAME}.c"), "-o", str(exe), "-lm"], check=True)
        out = subprocess.run([str(exe), str(n), str(repeats), str(tmp / "states.bin")], capture_output=True, text=True, check=True)
        c_m, c_f, _ = out.stdout.split()
        results["c_loop_M"], results["c_loop_F"] = float(c_m), float(c_f)
    cc_version = subprocess.run([*compiler, "--version"], capture_output=True, text=True, check=False).stdout.splitlines()[0]

    print(f"machine: {platform.machine()}, Python {platform.python_version()}, Pinocchio {pin.__version__}, "
          f"CasADi {cs.__version__}, lbmsk {__version__}, {cc_version}")
    print(f"{n} random states, best of {repeats}; symbolic model built in {t_build * 1e3:.0f} ms, "
          f"export + compile in {t_export:.2f} s")
    print(f"instructions (SX): M {sym.mass_matrix.n_instructions()}, F {sym.bias_force.n_instructions()}, "
          f"MTG {sym.mtg_torque.n_instructions()}")
    rows = [
        ("M(q)", "pinocchio_crba", "casadi_M_per_call", "casadi_M_map", "c_ctypes_M_per_call", "c_loop_M"),
        ("F(q, qd)", "pinocchio_nonLinearEffects", "casadi_F_per_call", "casadi_F_map", "c_ctypes_F_per_call", "c_loop_F"),
    ]
    print(f"{'µs per evaluation':<20s} {'Pinocchio':>10s} {'CasADi call':>12s} {'CasADi map':>11s} {'C ctypes':>9s} {'C loop':>8s}")
    for label, *keys in rows:
        print(f"{label:<20s} " + " ".join(f"{results[k]:{w}.3f}" for k, w in zip(keys, (10, 12, 11, 9, 8))))
    print(f"{'MTG torque (Eq. 12)':<20s} {'numpy':>10s} {results['casadi_mtg_per_call']:12.3f} {results['casadi_mtg_map']:11.3f} "
          f"{results['c_ctypes_mtg_per_call']:9.3f}")
    print(f"  (numpy lbmsk.muscle.torques.joint_torque: {results['mtg_joint_torque_numpy_per_call']:.3f} µs per call, "
          f"{results['mtg_joint_torque_numpy_batched']:.3f} µs per frame batched)")
    print(f"  (C through ctypes without the input copies: M {results['c_ctypes_call_only_M']:.3f} µs per call)")
    print("max abs differences at one state: " + ", ".join(f"{k} {v:.1e}" for k, v in acc.items()))
    report = {"frames": n, "repeats": repeats, "us_per_eval": results, "accuracy": acc, "build_ms": t_build * 1e3,
              "export_compile_s": t_export}
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    main()
    sys.exit(exit_code())
