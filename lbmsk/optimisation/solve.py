"""Solver registry."""

from __future__ import annotations

from collections.abc import Callable

from ..errors import LbmskError
from .batched import solve_qp_batched
from .exact import solve_exact
from .osqp_frames import solve_qp_frames
from .problem import Problem, Solution

SOLVERS: dict[str, Callable[..., Solution]] = {"exact": solve_exact, "qp": solve_qp_frames, "qp-batched": solve_qp_batched}


def solve(problem: Problem, solver: str = "exact", **settings) -> Solution:
    """Solve with the named solver ("exact", "qp" or "qp-batched"); settings go to OSQP."""
    try:
        function = SOLVERS[solver]
    except KeyError:
        raise LbmskError(f"unknown solver '{solver}' (expected one of {', '.join(SOLVERS)})") from None
    if solver == "exact":
        if settings:
            raise LbmskError("the exact solver takes no settings")
        return function(problem)
    return function(problem, **settings)
