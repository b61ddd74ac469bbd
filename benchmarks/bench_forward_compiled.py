#!/usr/bin/env python3
"""The excitation-driven model under RK4 at 1 kHz, three ways, alternating, best of --repeats:
lbmsk's simulate() path (Pinocchio's ABA through Python + the numba MTG kernels; and with the
numpy kernels, i.e. without numba), and the whole run as one call of generated C
(lbmsk.dynamics.compiled_forward: symbolic ABA + Eq. 12 + Eq. 9 from the one definitions, RK4 and
the step loop in C). Scenario as bench_simulation.py: male 25 y, 1.80 m, 80 kg, excitations
0.06 + 0.04 sin(2 pi f t + phi) at 1 kHz, 1 s from rest, free flight. The C is compiled once
(gcc -O2; minutes for this size) into --cache-dir (default: a temporary folder).

    python benchmarks/bench_forward_compiled.py [--repeats 5] [--cache-dir DIR] [--json OUT.json]

Needs casadi and a C compiler. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_simulation import excitations  # noqa: E402
from lbmsk.dynamics.compiled_forward import compiled_excitation_rk4, excitation_rhs  # noqa: E402
from lbmsk.dynamics.forward import ForwardDynamics  # noqa: E402
from lbmsk.dynamics.integrators import integrate_rk4  # noqa: E402
from lbmsk.dynamics.mtg_kernels import numba_available  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.model.subject import Subject  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cache-dir", type=Path)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    subject = Subject("male", 25, 1.80, 80.0, dominant="right")
    model, params = build_model(subject), mtg_parameters(subject)
    T, dt = 1.0, 1e-3
    t, u = excitations(T)
    x0 = np.zeros(68)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        compiled = compiled_excitation_rk4(model.skeleton, params, dt, int(round(T / dt)), cache_dir=args.cache_dir or tmp)
        build = time.perf_counter() - start
        instructions = excitation_rhs(model.skeleton, params).n_instructions()
        kernels = ["numba", "numpy"] if numba_available() else ["numpy"]
        systems = {k: ForwardDynamics(model, "excitation", (t, u), params, kernel=k) for k in kernels}
        for system in systems.values():
            integrate_rk4(system, 0.0, 0.01, x0, dt)  # warm-up (numba cache load)
        best: dict[str, float] = {}
        results = {}
        load = os.getloadavg()[0]
        for _ in range(args.repeats):
            for name, system in systems.items():
                start = time.perf_counter()
                results[name] = integrate_rk4(system, 0.0, T, x0, dt)[1]
                best[name] = min(best.get(name, np.inf), time.perf_counter() - start)
            start = time.perf_counter()
            results["C"] = compiled.simulate(t, u, x0)[1]
            best["C"] = min(best.get("C", np.inf), time.perf_counter() - start)
    labels = {"numba": "simulate path: Pinocchio ABA (Python) + numba kernels", "numpy": "simulate path, numpy kernels (no numba)",
              "C": "generated C: symbolic ABA + MTGs + RK4 loop, one call"}
    print(f"load average {load:.2f} -> {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs); 1 s simulated, RK4 1 kHz, best of "
          f"{args.repeats}; C: {instructions} instructions per right-hand side, built in {build:.0f} s")
    reference = results[kernels[0]]
    rows = {}
    for name, wall in best.items():
        diff = float(np.abs(results[name][:, :20] - reference[:, :20]).max())
        rows[name] = {"wall_s": wall, "real_time_x": T / wall, "max_abs_q_diff_vs_numba": diff}
        print(f"  {labels[name]:60s} {1e3 * wall:8.1f} ms  {T / wall:6.1f}x real time  max|q - simulate path| {diff:.1e}")
    if args.json:
        args.json.write_text(json.dumps({"load": load, "build_s": build, "instructions": instructions, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
