"""Static optimisation: split joint torques between the 28 MTGs, frame by frame.

:class:`Problem` states it (capacities, target torques, weights, options) and every solver returns
a :class:`Solution`; one module per solver, as in qpsolvers:

- ``exact`` (:mod:`.exact`): the closed form; the problem separates per DoF. Fast default and test oracle.
- ``qp`` (:mod:`.osqp_frames`): one OSQP problem per frame, set up once and updated (warm start).
- ``qp-batched`` (:mod:`.batched`): all frames in one block-diagonal sparse QP (OSQP); the only
  one that takes the time-coupled activation-rate limits (then solved by Clarabel through qpsolvers).
- ``dynamic`` (:mod:`.dynamic`): all frames coupled by Eq. 9's exact rate bounds, so that the
  excitations are in [0, 1]; reserves only where the MTGs cannot follow.

:mod:`.solver_progress` shows long solves' iterations on a terminal (:class:`IterationProgress`,
:func:`reporting`), IPOPT's through its intermediate callback.
"""

from lbmsk.optimisation.problem import Problem, RateLimits, Solution, SolverError
from lbmsk.optimisation.solve import SOLVERS, solve
from lbmsk.optimisation.solver_progress import IterationProgress, reporting

__all__ = ["IterationProgress", "Problem", "RateLimits", "SOLVERS", "Solution", "SolverError", "reporting", "solve"]
