"""A collocation NLP whose nonlinear parts are per-node functions, with exact derivatives derived
once per node.

Direct collocation on a mesh of n nodes has a decision matrix Z (nz, n), one column per node, and
an NLP of the form

    min  sum_k c_k L(z_k, p_k)
    s.t. C(z_k, p_k) in [lower, upper]   for every node k   (the path rows: dynamics, Eq. 9's rates)
         D vec(Z) = 0                                        (the collocation defects, linear)

with p_k the node's data (reference, measured loads) and c_k the quadrature weights. Its
constraint Jacobian is block diagonal over the nodes stacked on the constant D, and its Lagrangian
Hessian is block diagonal. CasADi's default derivatives of the mapped MX graph do not see that:
they colour the whole matrix and sweep every node once per colour (about one colour per variable
of a node), measured 280 ms per Hessian and 70 ms per Jacobian at 51 nodes of ``lbmsk track``. Here
the node's Jacobian and Hessian are SX functions differentiated once and evaluated node by node
(``map``), then placed on the block diagonal: :func:`node_nlp` returns the NLP and the ``jac_g`` and
``hess_lag`` functions for :func:`casadi.nlpsol`'s options of those names.

Rows of g: vec(C) (m per node, node after node), then the rows of D. Columns: vec(Z), column-major.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from lbmsk.errors import ArgumentError


@dataclasses.dataclass
class NodeNLP:
    """``nlp`` ({"x", "f", "g"} MX) and ``options`` ({"jac_g", "hess_lag"} Functions) for
    :func:`casadi.nlpsol`; ``n_path`` path rows per node and ``n_linear`` rows of D."""

    nlp: dict[str, Any]
    options: dict[str, Any]
    n_path: int
    n_linear: int


def node_nlp(node_cost: Any, node_constraints: Any, node_data: np.ndarray, cost_weights: np.ndarray,
             linear_constraints: Callable[[Any], Any], *, parallel: bool = False, compile: bool = False,
             cache_dir: str | os.PathLike[str] | None = None,
             progress: Callable[[str], None] | None = None) -> NodeNLP:
    """The NLP of the module doc. ``node_cost`` and ``node_constraints`` are CasADi SX Functions
    ``(z (nz,), p (np,)) -> L`` (scalar) and ``-> C`` (m,); ``node_data`` (np, n) the p_k as columns;
    ``cost_weights`` (n,) the c_k; ``linear_constraints(Z)`` the rows D vec(Z) of the MX matrix Z
    (nz, n), which must be linear in Z (its Jacobian is evaluated once, at Z = 0). ``parallel``
    evaluates the nodes on two threads. ``compile`` generates C for the node's constraints, Jacobian
    and Hessian and compiles it with the system compiler at -O1 (:data:`COMPILE_FLAGS`), cached in
    ``cache_dir`` (default :func:`lbmsk.codegen.export.cache_dir` ``("nlp")``) under the hash of the
    code: the same values, 3x faster to evaluate than CasADi's virtual machine. ``progress`` hears
    which it is: compiling (before the compiler runs) or loaded from the cache."""
    # deferred for start-up: lbmsk.codegen.symbolic 62 ms
    from lbmsk.codegen.symbolic import require_casadi

    cs = require_casadi()
    nz, n = node_cost.size1_in(0), node_data.shape[1]
    if node_data.shape[0] != node_cost.size1_in(1):
        raise ArgumentError("node_data", f"must have {node_cost.size1_in(1)} rows, got {node_data.shape[0]}")
    if cost_weights.shape != (n,):
        raise ArgumentError("cost_weights", f"must have shape ({n},), got {cost_weights.shape}")
    z, p = cs.SX.sym("z", nz), cs.SX.sym("p", node_data.shape[0])
    path = node_constraints(z, p)
    m = path.numel()
    weight, lam = cs.SX.sym("weight"), cs.SX.sym("lam", m)
    jacobian = cs.Function("node_jac", [z, p], [cs.jacobian(path, z)])
    lagrangian = weight * node_cost(z, p) + cs.dot(lam, path)
    hessian = cs.Function("node_hess", [z, p, weight, lam], [cs.triu(cs.hessian(lagrangian, z)[0])])
    if compile:
        # (g itself stays in the virtual machine: CasADi differentiates it for the final multipliers)
        jacobian, hessian = _compiled([jacobian, hessian], cache_dir, progress or (lambda message: None))

    mapping = ("thread", 2) if parallel else ("serial",)
    x = cs.MX.sym("x", nz * n)
    Z = cs.reshape(x, nz, n)
    data, weights = cs.DM(node_data), cs.DM(cost_weights)
    f = cs.mtimes(node_cost.map(n, *mapping)(Z, data), weights)
    linear = linear_constraints(Z)
    g = cs.vertcat(cs.vec(node_constraints.map(n, *mapping)(Z, data)), linear)
    n_linear = linear.numel()
    D = cs.Function("D", [x], [cs.jacobian(linear, x)])(np.zeros(nz * n))
    blocks = cs.horzsplit(jacobian.map(n, *mapping)(Z, data), nz)
    jac_g = cs.Function("jac_g", [x, cs.MX.sym("p", 0)], [g, cs.vertcat(cs.diagcat(*blocks), D)],
                        ["x", "p"], ["g", "jac_g_x"])
    lam_f, lam_g = cs.MX.sym("lam_f"), cs.MX.sym("lam_g", m * n + n_linear)
    blocks = cs.horzsplit(hessian.map(n, *mapping)(Z, data, lam_f * weights.T, cs.reshape(lam_g[:m * n], m, n)), nz)
    hess_lag = cs.Function("hess_lag", [x, cs.MX.sym("p", 0), lam_f, lam_g], [cs.diagcat(*blocks)],
                           ["x", "p", "lam_f", "lam_g"], ["hess"])
    return NodeNLP({"x": x, "f": f, "g": g}, {"jac_g": jac_g, "hess_lag": hess_lag}, m, n_linear)


# -O1: the node Hessian is about 190,000 instructions, which gcc -O2 takes minutes over; -O1 compiles
# it in about a minute and evaluates it 3x faster than CasADi's virtual machine (-O2: 10x, 2.5 min).
COMPILE_FLAGS = ("-O1", "-std=c89", "-fno-semantic-interposition")


def _compiled(functions: list[Any], cache_dir: str | os.PathLike[str] | None, say: Callable[[str], None]) -> list[Any]:
    """``functions`` compiled to C (one library each, built two at a time) and loaded as CasADi
    external functions, the same signatures; ``say`` tells whether they were compiled or loaded
    from the cache (the truth: only the libraries not already there are compiled)."""
    from concurrent.futures import ThreadPoolExecutor

    # deferred for start-up: lbmsk.codegen.export 92 ms, lbmsk.codegen.symbolic 62 ms
    from lbmsk.codegen.export import cache_dir as default_cache_dir
    from lbmsk.codegen.export import cached_library
    from lbmsk.codegen.symbolic import require_casadi

    cs = require_casadi()
    folder = cache_dir if cache_dir is not None else default_cache_dir("nlp")
    compiled: list[str] = []
    start = time.perf_counter()

    def compiling(library) -> None:
        compiled.append(library.name)
        say(f"compiling {library.name} to C (about a minute the first time for a subject; cached in {folder})")

    with ThreadPoolExecutor(max_workers=2) as pool:  # the compiler runs as a subprocess: two at once
        libraries = list(pool.map(lambda f: cached_library([f], f"lbmsk_{f.name()}", COMPILE_FLAGS, folder,
                                                           on_compile=compiling), functions))
    if compiled:
        say(f"compiled {len(compiled)} of {len(libraries)} per-node derivative libraries in {time.perf_counter() - start:.0f} s "
            f"(the rest loaded from the cache)" if len(compiled) < len(libraries) else
            f"compiled the per-node derivatives in {time.perf_counter() - start:.0f} s (cached for the next run)")
    else:
        say(f"per-node derivatives loaded from the cache ({folder}): no compiling")
    return [cs.external(f.name(), str(library)) for f, library in zip(functions, libraries)]
