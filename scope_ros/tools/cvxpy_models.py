"""
SCOPE in cvxpy, the two ways a cvxpy user writes it: plain, and compiled (the benchmark's).

``plain_scope`` builds the problem anew for every call, one variable per step, as the paper's
Algorithm 1 reads. ``CompiledCvxpy`` is one compiled model (the benchmark's ``full``).

The model is DPP: its Parameters (start, target, guide, l0) change between plans and it compiles
once per size and weights (the weights are compiled in: ``w * sum_squares(...)`` of an
expression holding Parameters is not DPP). It is a :class:`scope_ros.core.solvers.SolvePath`
of the package's problem, so its answers are polished and certified like the package's own.
cvxpy's DPP tensor grows as variables x parameters (40.5 GiB at N = 200, T = 100): the package
itself never plans through it.
"""

import time
import warnings

import numpy as np

from scope_ros.core import guides, operators, Planner
from scope_ros.core.result import Status
from scope_ros.core.solvers import PathOutcome, SolvePath
from scope_ros.core.solvers.conic import CLARABEL_SETTINGS


def solve_with_clarabel(problem, options):
    """Solve a cvxpy problem with Clarabel at the package's tolerances; return (Status, reason)."""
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


def plain_scope(start, target, guide, num_steps, w_smooth, w_guide, segment_length):
    """
    Solve SCOPE the plain way: build the cvxpy problem for this call, solve it with Clarabel.

    Parameters
    ----------
    start : numpy.ndarray, shape (N, d)
        The hard first shape.
    target : numpy.ndarray, shape (N, d)
        The hard last shape.
    guide : numpy.ndarray, shape (T, N, d)
        The guide trajectory.
    num_steps : int
        T.
    w_smooth : float
        w1.
    w_guide : float
        w2.
    segment_length : float
        l0.

    Returns
    -------
    numpy.ndarray, shape (T, N, d), or None if the status is not optimal

    """
    import cvxpy as cp
    T = num_steps
    p = [cp.Variable(start.shape) for _ in range(T)]
    constraints = [p[0] == start, p[-1] == target]
    # The cones of the fixed start and target are checks on data, not constraints; written as
    # constraints they leave no strictly feasible point when a segment is exactly l0 long.
    constraints += [cp.norm(p[t][1:] - p[t][:-1], 2, axis=1) <= segment_length
                    for t in range(1, T - 1)]
    smooth = sum(cp.sum_squares(p[t + 1] - p[t]) for t in range(T - 1))
    guided = sum(cp.sum_squares(p[t][1:-1] - guide[t][1:-1]) for t in range(1, T - 1))
    problem = cp.Problem(cp.Minimize(w_smooth * smooth + w_guide * guided), constraints)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        problem.solve(solver=cp.CLARABEL, **CLARABEL_SETTINGS)
    if problem.status != cp.OPTIMAL:
        return None
    return np.array([v.value for v in p])


class CompiledCvxpy(SolvePath):
    """
    The whole SCOPE problem as a compiled cvxpy model, a solve path of a problem.

    Its argument is the :class:`scope_ros.core.ScopeProblem` (its size and weights).
    """

    name = 'full'

    def __init__(self, problem):
        import cvxpy as cp
        N, T, d = self.dims = problem.dims
        self.start = cp.Parameter((N, d), name='start')
        self.target = cp.Parameter((N, d), name='target')
        self.guide = cp.Parameter(((T - 2) * (N - 2), d), name='guide')
        self.segment_length = cp.Parameter(nonneg=True, name='segment_length')
        # Only the interior steps are variables: the hard start and target enter as data.
        self.interior = cp.Variable(((T - 2) * N, d), name='interior')
        stacked = cp.vstack([self.start, self.interior, self.target])
        smooth = cp.sum_squares(operators.along_time(N, T) @ stacked)
        guide = cp.sum_squares(operators.interior_nodes(N, T - 2) @ self.interior - self.guide)
        objective = cp.Minimize(problem.w_smooth * smooth + problem.w_guide * guide)
        segments = operators.along_cable(N, T - 2) @ self.interior
        cones = [cp.norm(segments, 2, axis=1) <= self.segment_length]
        self.problem = cp.Problem(objective, cones)
        if not self.problem.is_dpp():
            raise AssertionError('the SCOPE problem must be DPP to be compiled once')
        self.solves = 0

    def solve(self, instance, start):
        """Solve the instance with the compiled model; return a :class:`PathOutcome`."""
        N, T, d = self.dims
        self.start.value = instance.start
        self.target.value = instance.target
        self.guide.value = instance.guide[1:T - 1, 1:N - 1].reshape(-1, d)
        self.segment_length.value = instance.segment_length
        compiled = self.solves == 0
        status, reason = solve_with_clarabel(self.problem, start.options)
        self.solves += 1
        # An inaccurate answer is still a candidate: the dispatcher's certificate decides.
        if status in (Status.OPTIMAL, Status.INACCURATE) and self.interior.value is not None:
            # The multiplier of |e_j| <= l0 is lam_j l0 for lam_j of (|e_j|^2 - l0^2) / 2.
            dual = self.problem.constraints[0].dual_value
            multipliers = None if dual is None else np.ravel(dual) / instance.segment_length
            return PathOutcome(instance.trajectory(self.interior.value), status, reason,
                               compiled, multipliers=multipliers)
        return PathOutcome(None, status, reason, compiled)


class CompiledPlanner:
    """
    Plans through :class:`CompiledCvxpy`, one model per problem, certified by the package.

    Attributes
    ----------
    planner : scope_ros.core.Planner
        The problems the models belong to.

    """

    def __init__(self):
        self.planner = Planner()
        self._models = {}

    def model(self, num_points, num_steps, dimension, w_smooth=1.0, w_guide=0.1):
        """Return the compiled model of a size and weights, built once."""
        problem = self.planner.problem(num_points, num_steps, dimension, w_smooth, w_guide)
        if problem.key not in self._models:
            self._models[problem.key] = CompiledCvxpy(problem)
        return problem, self._models[problem.key]

    def plan(self, start, target, num_steps, guide='linear', w_smooth=1.0, w_guide=0.1,
             **options):
        """Plan as :func:`scope_ros.core.plan` does, through the compiled model."""
        start = np.asarray(start, dtype=float)
        target = np.asarray(target, dtype=float)
        if isinstance(guide, str):
            guide = guides.GUIDES[guide](start, target, num_steps)
        problem, model = self.model(len(start), num_steps, start.shape[1], w_smooth, w_guide)
        return problem.solve(start, target, guide, path=model, **options)
