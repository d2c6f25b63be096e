"""
SCOPE in Clarabel's standard form, assembled once per size and weights (the ``conic`` path).

The objective over the stacked interior steps is ``0.5 x' P x + q' x + const``
(:class:`scope_ros.core.objective.QuadraticForm`) with P fixed and q depending on the start, the
target and the guide; each cone gives fixed rows of A and l0 in b (docs/method.md, section 5).
A plan updates q and b of a persistent solver and solves.
"""

import numpy as np
import scipy.sparse as sp

from scope_ros.core import operators
from scope_ros.core.result import Status
from scope_ros.core.solvers.base import PathOutcome, SolvePath

CLARABEL_SETTINGS = {'tol_gap_abs': 1e-10, 'tol_gap_rel': 1e-10, 'tol_feas': 1e-10,
                     'time_limit': float('inf'), 'max_iter': 200}
"""
Clarabel's tolerances here: 100 times tighter than its defaults (1e-8).

The objective is strongly convex but flat: its Hessian is at least mu = 2 w1 (2 - 2 cos(pi /
(T - 1))), about 2 w1 (pi / (T - 1))^2, so an answer whose objective is eps above the optimum
may lie sqrt(2 eps / mu) from it, about (T - 1) / pi * sqrt(eps / w1) (docs/method.md, section
4): with Clarabel's defaults 1e-5 m and more inside nearly active cones; with these, two conic
answers agree to about 1e-5 m and a cone-free one to a few 1e-6 m, for one or two more
iterations. 1e-11 is beyond what Clarabel certifies here (it reports an inaccurate solution).
The limits are Clarabel's defaults, passed every time because cvxpy keeps the settings of a
problem's previous solve.
"""

CLARABEL_STATUS = {
    'Solved': (Status.OPTIMAL, 'optimal'),
    'AlmostSolved': (Status.INACCURATE, 'the solver stopped before certifying an optimum'),
    'PrimalInfeasible': (Status.INFEASIBLE, 'no trajectory satisfies the constraints'),
    'AlmostPrimalInfeasible': (Status.INFEASIBLE, 'no trajectory satisfies the constraints '
                               '(almost certainly)'),
    'MaxIterations': (Status.ITERATION_LIMIT, 'a solver limit, max_iter, was hit'),
    'MaxTime': (Status.TIME_LIMIT, 'a solver limit, time_limit, was hit'),
}
"""Clarabel's statuses as ours, with the reason in words; only 'Solved' is a success."""


def clarabel_status(name):
    """Return (Status, reason) for a Clarabel status name."""
    return CLARABEL_STATUS.get(name, (Status.SOLVER_ERROR, f'solver error: {name}'))


class Conic(SolvePath):
    """
    The ``conic`` path: the whole problem as Clarabel's matrices, kept between plans.

    Its argument is the :class:`~scope_ros.core.problem.ScopeProblem` (its objective).

    """

    name = 'conic'

    def __init__(self, problem):
        N, T, d = self.dims = problem.dims
        self.form = problem.form
        rows = operators.along_cable(N, T - 2, d).tocoo()                 # (T-2)(N-1)d x n
        cones = (T - 2) * (N - 1)
        # Cone j occupies rows j (d + 1) .. j (d + 1) + d: a zero row for l0, then the segment.
        order = np.arange(cones * (d + 1)).reshape(cones, d + 1)
        self._A = sp.csc_matrix((rows.data, (order[:, 1:].ravel()[rows.row], rows.col)),
                                shape=(cones * (d + 1), rows.shape[1]))
        self._l0_rows = order[:, 0]
        self._cones = cones
        self._solver = None
        self._options = None

    @staticmethod
    def _settings(clarabel, options):
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False       # data updates need it off
        for name, value in {**CLARABEL_SETTINGS, **options}.items():
            setattr(settings, name, value)
        return settings

    def solve(self, instance, start):
        """Solve the instance with Clarabel (``start.options``); return a PathOutcome."""
        # Imported here: the rod and the simulation use the core's geometry without solvers.
        import clarabel
        N, T, d = self.dims
        options = start.options
        q = self.form.linear_term(instance.start, instance.target, instance.guide)
        b = np.zeros(self._A.shape[0])
        b[self._l0_rows] = instance.segment_length
        compiled = self._solver is None or options != self._options
        if compiled:
            cones = [clarabel.SecondOrderConeT(d + 1)] * self._cones
            self._solver = clarabel.DefaultSolver(self.form.P, q, self._A, b, cones,
                                                  self._settings(clarabel, options))
            self._options = dict(options)
        else:
            self._solver.update(q=q, b=b)
        solution = self._solver.solve()
        status, reason = clarabel_status(str(solution.status).split('.')[-1])
        # An inaccurate answer is still a candidate: the dispatcher's certificate decides.
        if status not in (Status.OPTIMAL, Status.INACCURATE):
            return PathOutcome(None, status, reason, compiled)
        trajectory = instance.trajectory(np.asarray(solution.x))
        # Cone j's dual is (z0, z1..zd) with |z1..zd| <= z0; at |e_j| = l0 it is lam_j (l0, e_j)
        # for the multiplier lam_j of (|e_j|^2 - l0^2) / 2 <= 0 (docs/method.md, section 13).
        z0 = np.asarray(solution.z)[self._l0_rows]
        return PathOutcome(trajectory, status, reason, compiled,
                           multipliers=z0 / instance.segment_length)
