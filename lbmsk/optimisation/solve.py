"""Solver registry."""

from __future__ import annotations

from collections.abc import Callable

from lbmsk.errors import InputError
from lbmsk.optimisation.batched import solve_qp_batched
from lbmsk.optimisation.dynamic import solve_dynamic
from lbmsk.optimisation.exact import solve_exact
from lbmsk.optimisation.osqp_frames import solve_qp_frames
from lbmsk.optimisation.problem import Problem, Solution

SOLVERS: dict[str, Callable[..., Solution]] = {"exact": solve_exact, "qp": solve_qp_frames, "qp-batched": solve_qp_batched,
                                               "dynamic": solve_dynamic}


def solve(problem: Problem, solver: str = "exact", **settings) -> Solution:
    """Solve with the named solver ("exact", "qp", "qp-batched" or "dynamic"); settings go to OSQP
    (qp solvers) or :func:`lbmsk.optimisation.dynamic.solve_dynamic` (dt, t_act, t_deact, ...)."""
    try:
        function = SOLVERS[solver]
    except KeyError:
        raise InputError(f"unknown solver '{solver}' (expected one of {', '.join(SOLVERS)})") from None
    if solver == "exact":
        if settings:
            raise InputError("the exact solver takes no settings")
        return function(problem)
    return function(problem, **settings)
