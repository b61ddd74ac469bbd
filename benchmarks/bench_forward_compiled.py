#!/usr/bin/env python3
"""The excitation-driven model under RK4 at 1 kHz, alternating, best of --repeats: lbmsk's
simulate() path (Pinocchio's ABA through Python + the numba MTG kernels; and with the numpy
kernels), and the whole run as one call of generated C (lbmsk.codegen.compiled_forward: the
local-frame symbolic ABA + Eq. 12 + Eq. 9 from the one definitions, RK4 and the step loop in C).
Then the same in a child interpreter with numba hidden (as if not installed: simulate()'s "auto"
kernel falls back to numpy; the C path does not use numba). Scenario as bench_simulation.py: male
25 y, 1.80 m, 80 kg, excitations 0.06 + 0.04 sin(2 pi f t + phi) at 1 kHz, 1 s from rest, free
flight. The C is compiled once into --cache-dir (default: a temporary folder, so every run
compiles); the first call (generate + compile) and a second call (generate + cache hit) are timed
apart from the runs.

    python benchmarks/bench_forward_compiled.py [--repeats 7] [--cache-dir DIR] [--native] [--json OUT.json]

The C is built with lbmsk's default flags (``DEFAULT_FLAGS`` and this machine's instruction-set
level, ``-march=x86-64-v3`` where the CPU has it: lbmsk.codegen.cpu_level); the row "portable"
is the same run built without the level, as the baseline of that choice. --native builds the
main row with -march=native instead of the level (same values: -std=c89 turns off FMA contraction).

Needs casadi and a C compiler. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

if "--numba-hidden" in sys.argv:
    sys.modules["numba"] = None  # type: ignore[assignment]  # import numba -> ImportError, as when not installed

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _quick import add_quick, apply_quick, exit_code  # noqa: E402
from bench_simulation import excitations  # noqa: E402

from lbmsk.codegen.compiled_forward import DEFAULT_FLAGS, compiled_excitation_rk4, excitation_rhs, with_host_level  # noqa: E402
from lbmsk.dynamics.forward import ForwardDynamics  # noqa: E402
from lbmsk.dynamics.integrators import integrate_rk4  # noqa: E402
from lbmsk.model.multibody import build_model  # noqa: E402
from lbmsk.model.subject import Subject  # noqa: E402
from lbmsk.muscle.mtg_kernels import numba_available  # noqa: E402
from lbmsk.muscle.parameters import mtg_parameters  # noqa: E402

T, DT = 1.0, 1e-3
LABELS = {"numba": "simulate path: Pinocchio ABA (Python) + numba kernels",
          "numpy": "simulate path, numpy kernels",
          "auto": "simulate path, kernel 'auto' (numba hidden -> numpy)",
          "C run": "generated C, one call: run(x0, u3)",
          "C run portable": "generated C, portable flags (no -march)",
          "C simulate": "generated C + stage-time interpolation: simulate(t, u, x0)"}


def measure(cache_dir: Path, repeats: int, kernels: list[str], flags: tuple[str, ...]) -> dict:
    subject = Subject("male", 25, 1.80, 80.0, dominant="right")
    model, params = build_model(subject), mtg_parameters(subject)
    t, u = excitations(T)
    x0 = np.zeros(68)
    n = int(round(T / DT))
    start = time.perf_counter()
    compiled = compiled_excitation_rk4(model.skeleton, params, DT, n, cache_dir=cache_dir, flags=flags)
    first = time.perf_counter() - start
    start = time.perf_counter()
    compiled = compiled_excitation_rk4(model.skeleton, params, DT, n, cache_dir=cache_dir, flags=flags)
    cached = time.perf_counter() - start
    portable = compiled_excitation_rk4(model.skeleton, params, DT, n, cache_dir=cache_dir, flags=DEFAULT_FLAGS)
    systems = {k: ForwardDynamics(model, "excitation", (t, u), params, kernel=k) for k in kernels}
    for system in systems.values():
        integrate_rk4(system, 0.0, 0.01, x0, DT)  # warm-up (numba cache load)
    stage = np.stack([compiled.dt * np.arange(n), compiled.dt * (np.arange(n) + 0.5), compiled.dt * np.arange(1, n + 1)], 1)
    flat = u.transpose(1, 0, 2).reshape(len(t), 28)
    u3 = np.stack([np.interp(stage.ravel(), t, flat[:, i]) for i in range(28)], 1).reshape(n, 84)
    best: dict[str, float] = {}
    results = {}
    load = os.getloadavg()
    for _ in range(repeats):
        for name, system in systems.items():
            start = time.perf_counter()
            results[name] = integrate_rk4(system, 0.0, T, x0, DT)[1]
            best[name] = min(best.get(name, np.inf), time.perf_counter() - start)
        start = time.perf_counter()
        results["C simulate"] = compiled.simulate(t, u, x0)[1]
        best["C simulate"] = min(best.get("C simulate", np.inf), time.perf_counter() - start)
        start = time.perf_counter()
        results["C run"] = np.vstack([x0[None], compiled.run(x0, u3)])
        best["C run"] = min(best.get("C run", np.inf), time.perf_counter() - start)
        start = time.perf_counter()
        results["C run portable"] = np.vstack([x0[None], portable.run(x0, u3)])
        best["C run portable"] = min(best.get("C run portable", np.inf), time.perf_counter() - start)
    reference = results[kernels[0]]
    rows = {name: {"wall_s": wall, "real_time_x": T / wall,
                   "max_abs_x_diff_vs_" + kernels[0]: float(np.abs(results[name] - reference).max())}
            for name, wall in best.items()}
    return {"numba_installed": numba_available(), "load_before": load, "load_after": os.getloadavg(), "first_call_s": first,
            "cached_call_s": cached, "library": compiled.library.name, "flags": list(flags), "rows": rows}


def report(result: dict, title: str) -> None:
    print(f"\n{title}: numba {'installed' if result['numba_installed'] else 'NOT installed'}; load average "
          f"{result['load_before'][0]:.2f} -> {result['load_after'][0]:.2f} ({os.cpu_count()} CPUs); "
          f"first call (generate + compile unless cached) {result['first_call_s']:.1f} s, cached call {result['cached_call_s']:.1f} s; "
          f"C flags {' '.join(result['flags'])}")
    for name, row in result["rows"].items():
        diff = next(v for k, v in row.items() if k.startswith("max_abs"))
        print(f"  {LABELS[name]:60s} {1e3 * row['wall_s']:8.2f} ms  {row['real_time_x']:7.1f}x real time  max|x - first row| {diff:.1e}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--cache-dir", type=Path)
    parser.add_argument("--native", action="store_true", help="compile with -march=native as well")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--numba-hidden", action="store_true", help=argparse.SUPPRESS)  # the child run
    add_quick(parser, repeats=1)
    args = apply_quick(parser.parse_args())
    warnings.simplefilter("ignore")
    flags = DEFAULT_FLAGS + ("-march=native",) if args.native else with_host_level(None, DEFAULT_FLAGS)
    if args.numba_hidden:
        print(json.dumps(measure(args.cache_dir, args.repeats, ["auto"], flags)))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache_dir or Path(tmp)
        subject = Subject("male", 25, 1.80, 80.0, dominant="right")
        rhs = excitation_rhs(build_model(subject).skeleton, mtg_parameters(subject))
        main_run = measure(cache, args.repeats, ["numba", "numpy"] if numba_available() else ["numpy"], flags)
        child = subprocess.run([sys.executable, __file__, "--numba-hidden", "--repeats", str(args.repeats), "--cache-dir", str(cache)]
                               + (["--native"] if args.native else []),
                               capture_output=True, text=True, check=True)
        hidden = json.loads(child.stdout.strip().splitlines()[-1])
    print(f"1 s simulated, RK4 1 kHz, best of {args.repeats}; right-hand side: {rhs.n_instructions()} CasADi instructions")
    report(main_run, "this interpreter")
    report(hidden, "child interpreter, numba hidden")
    if args.json:
        args.json.write_text(json.dumps({"instructions": rhs.n_instructions(), "main": main_run, "numba_hidden": hidden}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
