"""
The ``active_set`` path: Newton on the binding cones' KKT system, from a warm or a cold start.

Warm (``start.warm``: a previous plan, or the coarse plan, in this instance's frame), Newton
starts from its active set and multipliers; if that does not settle, or cold, from the cone-free
minimiser and the cones it violates, where those are few enough for the active set to grow
quickly (:meth:`ActiveSet.cold`). Its answer is Newton's fixed point: the dispatcher certifies
it without a polish.
"""

import numpy as np

from scope_ros.core.newton import MAX_CHANGES, newton_on_touched_nodes, NewtonStop
from scope_ros.core.result import Status
from scope_ros.core.solvers.base import ColdStart, PathOutcome, SolvePath

COLD_FRACTION = 0.1
"""A cold active-set start is tried where the cones the cone-free minimiser violates touch at
most this share of the nodes, or (up to N x T = COLD_SIZE) are at most this share of the
cones; otherwise the interior-point path answers and Newton polishes it."""

COLD_SIZE = 900
"""See COLD_FRACTION."""


class ActiveSet(SolvePath):
    """
    The ``active_set`` path of a problem.

    Its argument is the :class:`~scope_ros.core.problem.ScopeProblem` (its KKT system, which
    also keeps the last Newton factor from one plan to the next).
    """

    name = 'active_set'
    needs_polish = False

    def __init__(self, problem):
        self.system = problem.system

    def solve(self, instance, start):
        """
        Return the KKT point as a :class:`PathOutcome` (the dispatcher certifies it).

        ``start.cone_free`` is the cone-free minimiser (T, N, d) of the instance;
        ``start.max_changes`` bounds the active-set changes from ``start.warm``;
        ``start.cold`` is :meth:`cold`'s answer for the instance, if the caller has it already.
        """
        T = self.system.dims[1]
        deadline = start.deadline
        q = self.system.linear_term(instance)
        l0 = instance.segment_length
        cone_free = start.cone_free[1:T - 1].ravel()
        cold = self.cold(start.cone_free, l0) if start.cold is None else start.cold
        starts = []
        if start.warm is not None:
            multipliers = start.warm.multipliers
            starts.append((start.warm.trajectory[1:T - 1].ravel(), multipliers > 0.0,
                           multipliers, start.max_changes or MAX_CHANGES))
        if cold.quick:
            starts.append((cone_free, cold.violated, np.zeros(len(cold.violated)), MAX_CHANGES))
            reason = 'no start'
        else:
            reason = (f'no warm start, and the cone-free minimiser violates '
                      f'{100 * cold.violated.mean():.0f} % of the cones, on '
                      f'{100 * self.system.touched(cold.violated).mean():.0f} % of the nodes: '
                      'left to the interior-point path')
        for x, active, multipliers, changes in starts:
            result = newton_on_touched_nodes(self.system, cone_free, x, q, l0, active,
                                             multipliers, deadline, changes)
            if result.converged:
                return PathOutcome(instance.trajectory(result.x), Status.OPTIMAL, 'optimal',
                                   multipliers=result.multipliers)
            if result.stop is NewtonStop.TIME_LIMIT:
                return PathOutcome.time_up()
            reason = result.stop.value
        return PathOutcome(None, Status.NOT_CERTIFIED, reason)

    def cold(self, cone_free, segment_length):
        """
        Return the :class:`ColdStart` of the cone-free minimiser ``cone_free`` (T, N, d).

        Cold, the active set grows from the cones it violates: quick where they are few or on
        few nodes (the ends, say), slow where most bind.
        """
        N, T, _ = self.system.dims
        violated = np.linalg.norm(self.system.segments(cone_free[1:T - 1].ravel()),
                                  axis=1) > segment_length
        share = self.system.touched(violated).mean()
        return ColdStart(violated, bool(share <= COLD_FRACTION or (
            N * T <= COLD_SIZE and violated.mean() <= COLD_FRACTION)))
