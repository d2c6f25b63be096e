"""
SCOPE as compiled cvxpy models: the whole problem (``full``) and the end-cones relaxation.

Both are DPP: their Parameters (start, target, guide, l0) change between plans and the models
compile once per size and weights. The weights are compiled in rather than Parameters because
``w * sum_squares(...)`` of an expression holding Parameters is not DPP.
"""

import time
import warnings

import numpy as np

from scope_ros.core import operators
from scope_ros.core.certify import cone_check
from scope_ros.core.conic import CLARABEL_SETTINGS
from scope_ros.core.paths import PathOutcome
from scope_ros.core.result import Status


def _solve(problem, options):
    """Solve a cvxpy problem with Clarabel; return (Status, reason)."""
    import cvxpy as cp
    options = {**CLARABEL_SETTINGS, **options}
    began = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # cvxpy warns of inaccurate solutions; the status reports them as failures.
            warnings.simplefilter('ignore', UserWarning)
            problem.solve(solver=cp.CLARABEL, **options)
    except cp.error.SolverError as error:
        return Status.SOLVER_ERROR, f'solver error: {error}'
    status = problem.status
    if status == cp.OPTIMAL:
        return Status.OPTIMAL, 'optimal'
    if status == cp.USER_LIMIT:
        # cvxpy folds both limits into one status: the clock tells which was hit.
        if time.perf_counter() - began >= options['time_limit']:
            return Status.TIME_LIMIT, 'a solver limit, time_limit, was hit'
        return Status.ITERATION_LIMIT, 'a solver limit, max_iter, was hit'
    if status in cp.settings.INF_OR_UNB:
        return Status.INFEASIBLE, 'no trajectory satisfies the constraints'
    if status in cp.settings.INACCURATE:
        return Status.INACCURATE, 'the solver stopped before certifying an optimum'
    return Status.SOLVER_ERROR, f'solver error: {status}'


class Full:
    """
    The ``full`` path: the whole SCOPE problem as a compiled cvxpy model (the reference).

    Its arguments are (N, T, d) as ``dims``, and the weights w1 and w2.

    """

    name = 'full'

    def __init__(self, dims, w_smooth, w_guide):
        import cvxpy as cp
        N, T, d = self.dims = dims
        self.start = cp.Parameter((N, d), name='start')
        self.target = cp.Parameter((N, d), name='target')
        self.guide = cp.Parameter(((T - 2) * (N - 2), d), name='guide')
        self.segment_length = cp.Parameter(nonneg=True, name='segment_length')
        # Only the interior steps are variables: the hard start and target enter as data.
        self.interior = cp.Variable(((T - 2) * N, d), name='interior')
        stacked = cp.vstack([self.start, self.interior, self.target])
        smooth = cp.sum_squares(operators.along_time(N, T) @ stacked)
        guide = cp.sum_squares(operators.interior_nodes(N, T - 2) @ self.interior - self.guide)
        objective = cp.Minimize(w_smooth * smooth + w_guide * guide)
        segments = operators.along_cable(N, T - 2) @ self.interior
        cones = [cp.norm(segments, 2, axis=1) <= self.segment_length]
        self.problem = cp.Problem(objective, cones)
        if not self.problem.is_dpp():
            raise AssertionError('the SCOPE problem must be DPP to be compiled once')
        self.solves = 0

    def solve(self, instance, options, previous=None):
        """Solve the instance with the compiled model; return a :class:`PathOutcome`."""
        N, T, d = self.dims
        self.start.value = instance.start
        self.target.value = instance.target
        self.guide.value = instance.guide[1:T - 1, 1:N - 1].reshape(-1, d)
        self.segment_length.value = instance.segment_length
        compiled = self.solves == 0
        status, reason = _solve(self.problem, options)
        self.solves += 1
        trajectory = None
        # An inaccurate answer is still a candidate: the dispatcher's certificate decides.
        if status in (Status.OPTIMAL, Status.INACCURATE) and self.interior.value is not None:
            trajectory = instance.trajectory(self.interior.value)
            # The multiplier of |e_j| <= l0 is lam_j l0 for lam_j of (|e_j|^2 - l0^2) / 2.
            dual = self.problem.constraints[0].dual_value
            multipliers = (None if dual is None
                           else np.ravel(dual) / instance.segment_length)
            return PathOutcome(trajectory, status, reason, compiled, multipliers=multipliers)
        return PathOutcome(trajectory, status, reason, compiled)


class EndCones:
    """
    The ``end_cones`` path: SCOPE with only the two end segments' cones (a relaxation).

    It separates into the closed form for nodes 2..N-3 and one small conic problem on the two
    end pairs of nodes, (0, 1) and (N-2, N-1); its solution is SCOPE's optimum when it holds
    every cone (docs/method.md, section 4). Needs N >= 4, so that the pairs do not overlap.

    Parameters
    ----------
    dims : tuple of int
        (N, T, d).
    w_smooth, w_guide : float
        w1 and w2.
    closed_form : scope_ros.core.closed_form.ClosedForm
        The closed form of the same problem (for the nodes between the pairs).

    """

    name = 'end_cones'

    def __init__(self, dims, w_smooth, w_guide, closed_form):
        import cvxpy as cp
        N, T, d = self.dims = dims
        self.closed_form = closed_form
        self._pair_data, self._pair_vars = [], []
        smooth, guide, cones = 0, 0, []
        time_diff = operators.difference(T)
        self._l0 = cp.Parameter(nonneg=True, name='segment_length')
        for _ in range(2):
            ends = cp.Parameter((4, d), name='boundary')  # end@0, end@T-1, nbr@0, nbr@T-1
            nbr_guide = cp.Parameter((T - 2, d), name='neighbour_guide')
            end = cp.Variable((T - 2, d))
            nbr = cp.Variable((T - 2, d))
            for node, first, last in ((end, 0, 1), (nbr, 2, 3)):
                path = cp.vstack([ends[first:first + 1], node, ends[last:last + 1]])
                smooth += cp.sum_squares(time_diff @ path)
            guide += cp.sum_squares(nbr - nbr_guide)
            cones.append(cp.norm(nbr - end, 2, axis=1) <= self._l0)
            self._pair_data.append((ends, nbr_guide))
            self._pair_vars.append((end, nbr))
        self.problem = cp.Problem(cp.Minimize(w_smooth * smooth + w_guide * guide), cones)
        self.solves = 0

    def solve(self, instance, options, previous=None):
        """Solve the relaxation on top of the closed form; certify it against every cone."""
        N, T, _ = self.dims
        trajectory = (self.closed_form.minimiser(instance) if previous is None
                      else previous.copy())
        self._l0.value = instance.segment_length
        pairs = ((0, 1), (N - 1, N - 2))
        for (ends, nbr_guide), (end_node, nbr_node) in zip(self._pair_data, pairs):
            ends.value = np.stack([instance.start[end_node], instance.target[end_node],
                                   instance.start[nbr_node], instance.target[nbr_node]])
            nbr_guide.value = instance.guide[1:T - 1, nbr_node]
        compiled = self.solves == 0
        status, reason = _solve(self.problem, options)
        self.solves += 1
        if status is not Status.OPTIMAL:
            return PathOutcome(None, status, reason, compiled)
        for (end, nbr), (end_node, nbr_node) in zip(self._pair_vars, pairs):
            trajectory[1:T - 1, end_node] = end.value
            trajectory[1:T - 1, nbr_node] = nbr.value
        status, reason = cone_check(trajectory, instance.segment_length)
        return PathOutcome(trajectory, status, reason, compiled)
