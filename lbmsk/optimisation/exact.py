"""The closed-form solver. Without co-contraction term and rate limits the problem separates per
frame and DoF: the reserve is the torque beyond capacity, and the MTG on the side of the target
torque carries the rest alone (the other MTG could only add cost): a = (tau - r) / C."""

from __future__ import annotations

import time

import numpy as np

from lbmsk.optimisation.problem import Problem, Solution, SolverError, activations_from_torques


def solve_exact(problem: Problem) -> Solution:
    if not problem.separable:
        raise SolverError("the exact solver needs a separable problem (no cocontraction term, no rate limits): use qp or qp-batched")
    start = time.perf_counter()
    reserves = problem.shortfall()
    produced = problem.target - reserves
    activations = np.empty_like(problem.capacity)
    activations[0] = activations_from_torques(np.maximum(produced, 0.0), problem.capacity[0])
    activations[1] = activations_from_torques(np.minimum(produced, 0.0), problem.capacity[1])
    return Solution(problem, activations, reserves, "exact", time.perf_counter() - start)
