r"""
SCOPE: the convex shape-trajectory problem of the paper, compiled once and re-solved.

.. math::

    \min_p \; w_1 S + w_2 M \quad \text{s.t.} \quad p[0] = P_s,\; p[T-1] = P_e,\;
    \| p[t, i+1] - p[t, i] \|_2 \le l_0 \;\; \forall t, i

    S = \sum_{t=0}^{T-2} \sum_{i=0}^{N-1} \| p[t+1, i] - p[t, i] \|^2, \qquad
    M = \sum_{t=1}^{T-2} \sum_{i=1}^{N-2} \| p[t, i] - g[t, i] \|^2

(Algorithm 1 of the paper, with the typos corrected as in ``shared/docs/scope-method.md``.)
The problem is modelled in cvxpy with Parameters for the start, the target, the guide and the
segment length, so it compiles once per (N, T, d, w1, w2) and every later plan only re-solves
it with Clarabel. Before the conic solve, exact shortcuts that the problem's structure allows
(scope-method.md, 1-4) are tried; each answer they give is certified optimal.
"""

import dataclasses
import time
import warnings

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from scope_ros import shapes


SUCCESS_STATUSES = (cp.OPTIMAL, 'converged')
"""Statuses of a successful plan: SCOPE's certified optimum, the energy baseline's convergence."""


class PlanningError(RuntimeError):
    """The solver did not return a certified optimum."""


@dataclasses.dataclass
class PlanResult:
    """
    The outcome of one plan.

    Attributes
    ----------
    trajectory : numpy.ndarray, shape (T, N, d), or None
        The planned shapes, start first and target last; None when the plan failed.
    status : str
        The solver's status (``'optimal'`` on success) or the reason it failed.
    solve_time : float
        Wall time (s) of the planning call: parameter update, solver, unpacking.
    cable_length : float
        L (m), the length the length errors are measured against.
    segment_length : float
        l0 (m), the bound on every segment.
    compiled : bool
        True when this call compiled a conic problem (its first use for this size and weights).
    solve_path : str
        Which of :data:`SOLVE_PATHS` gave the answer.

    """

    trajectory: object
    status: str
    solve_time: float
    cable_length: float
    segment_length: float
    compiled: bool = False
    solve_path: str = 'full'

    @property
    def success(self):
        """Tell whether the plan succeeded: a certified optimum (or a converged baseline)."""
        return self.status in SUCCESS_STATUSES and self.trajectory is not None

    @property
    def length_errors(self):
        """Return the length error of every planned shape, an array of shape (T,)."""
        return shapes.length_error(self.trajectory, self.cable_length)

    @property
    def max_length_error(self):
        """Return the paper's 'max error': the largest length error over all T shapes (m)."""
        return float(self.length_errors.max())

    @property
    def smoothness(self):
        """Return the smoothness S of the planned trajectory."""
        return shapes.smoothness(self.trajectory)

    @property
    def max_segment_lengths(self):
        """Return the largest segment length of every planned shape, shape (T,)."""
        return shapes.segment_lengths(self.trajectory).max(axis=-1)

    def raise_for_status(self):
        """Raise :class:`PlanningError` with the reason unless the plan succeeded."""
        if not self.success:
            raise PlanningError(f'SCOPE plan failed: {self.status}')
        return self


def segment_length_bound(start, target, cable_length=None):
    """
    Return l0: the cable's segment length L / (N - 1), widened to fit both hard shapes.

    With start and target fixed, the cone constraints at t = 0 and t = T-1 hold only if no
    segment of either shape is longer than l0; shapes that were resampled from curves differ
    from L / (N - 1) by a fraction of a millimetre, so l0 covers them rather than making the
    problem infeasible by a rounding error.

    Parameters
    ----------
    start : array_like, shape (N, d)
        The start shape.
    target : array_like, shape (N, d)
        The target shape.
    cable_length : float, optional
        L; the start shape's length by default.

    Returns
    -------
    float

    """
    start = np.asarray(start, dtype=float)
    if cable_length is None:
        cable_length = shapes.length(start)
    nominal = cable_length / (start.shape[0] - 1)
    longest = max(shapes.segment_lengths(start).max(), shapes.segment_lengths(target).max())
    return float(max(nominal, longest))


def _difference_operators(num_points, num_steps):
    """Sparse operators on the stacked trajectory (T * N rows, row t * N + i is p[t, i])."""
    N, T = num_points, num_steps
    eye_n = sp.identity(N, format='csr')
    time_diff = sp.diags([-1.0, 1.0], [0, 1], shape=(T - 1, T))
    along_time = sp.kron(time_diff, eye_n, format='csr')            # p[t+1, i] - p[t, i]
    node_diff = sp.diags([-1.0, 1.0], [0, 1], shape=(N - 1, N))
    interior_steps = sp.identity(T - 2, format='csr')
    along_cable = sp.kron(interior_steps, node_diff, format='csr')  # p[t, i+1] - p[t, i]
    pick = sp.identity(N, format='csr')[1:N - 1]
    guided = sp.kron(interior_steps, pick, format='csr')            # p[t, i], interior only
    return along_time, along_cable, guided


def _node_solvers(num_steps, w_smooth, w_guide):
    """
    Return the exact per-node minimisers of the objective without cones (scope-method.md 1).

    For one node's coordinates over the interior steps, the objective is minimised by the
    solution of ``(w1 L + w2 I) x = w2 g + w1 (boundary terms)``, L the path Laplacian in t with
    Dirichlet ends. The matrix is the same for every guided node (and, with w2 = 0, for the two
    end nodes), so its inverse is formed once and a plan costs one small matrix product.

    Returns
    -------
    tuple of numpy.ndarray
        ``(guided, unguided)``, each (T - 2, T) mapping [start, guide[1:T-1], target] of a node
        (guide weight 0 for unguided) to its interior positions.

    """
    n = num_steps - 2
    laplacian = 2.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)

    def solver(w_g):
        inverse = np.linalg.inv(w_smooth * laplacian + w_g * np.eye(n))
        rhs = np.zeros((n, n + 2))
        rhs[0, 0] = w_smooth                      # p[0] enters the first interior row
        rhs[-1, -1] = w_smooth                    # p[T-1] enters the last interior row
        rhs[:, 1:-1] = w_g * np.eye(n)
        return inverse @ rhs

    return solver(w_guide), solver(0.0)


SOLVE_PATHS = ('auto', 'closed_form', 'end_cones', 'conic', 'full')
"""
How :meth:`ScopeProblem.solve` may reach the optimum.

``'closed_form'``: the unconstrained minimiser, exact when it satisfies every cone (convex
objective, KKT with zero multipliers). ``'end_cones'``: the problem with only the two end
segments' cones, which separates into per-node closed forms and one small conic problem on the
two end pairs of nodes; exact when its solution satisfies every cone (it is a relaxation of
SCOPE). ``'conic'``: the whole problem, assembled once as Clarabel's matrices (P and A fixed,
q and b updated per plan). ``'full'``: the whole problem as the compiled cvxpy model. ``'auto'``
tries closed_form, end_cones, then conic, and returns the first certified answer. cvxpy's DPP
compilation stores a tensor of size (variables x parameters), 40 GiB at N = 200, T = 100, which
is why the fallback does not go through cvxpy; the cvxpy model is the reference the others are
tested against.
"""


class ScopeProblem:
    """
    The SCOPE problem for one size (N, T, d) and one pair of weights, compiled once.

    Parameters
    ----------
    num_points : int
        N, nodes per shape (at least 3).
    num_steps : int
        T, shapes in the trajectory including start and target (at least 3).
    dimension : int
        d, 2 or 3.
    w_smooth : float
        w1 (> 0).
    w_guide : float
        w2 (>= 0). Both weights are compiled in rather than Parameters because
        ``w * sum_squares(...)`` of an expression holding Parameters is not DPP; changing them
        builds a new problem.

    """

    def __init__(self, num_points, num_steps, dimension=2, w_smooth=1.0, w_guide=0.1):
        if num_points < 3:
            raise ValueError(f'num_points must be at least 3, got {num_points}')
        if num_steps < 3:
            raise ValueError(f'num_steps must be at least 3, got {num_steps}')
        if dimension not in (2, 3):
            raise ValueError(f'dimension must be 2 or 3, got {dimension}')
        if w_smooth <= 0.0 or w_guide < 0.0:
            raise ValueError(
                f'w_smooth must be > 0 and w_guide >= 0, got {w_smooth} and {w_guide}')
        self.num_points, self.num_steps, self.dimension = (
            int(num_points), int(num_steps), int(dimension))
        self.w_smooth, self.w_guide = float(w_smooth), float(w_guide)
        self._guided, self._unguided = _node_solvers(self.num_steps, self.w_smooth,
                                                     self.w_guide)
        # The cvxpy models and the Clarabel problem are built on first use: most plans end
        # at the closed form, and closed-loop replanning asks for many sizes.
        self._problem = None
        self._end_problem = None
        self._conic = None
        self._compiled = set()

    @property
    def problem(self):
        """Return the full SCOPE problem as a compiled (DPP) cvxpy model, built on first use."""
        if self._problem is None:
            self._build_full()
        return self._problem

    @property
    def end_problem(self):
        """Return the end-cones relaxation's conic part as a cvxpy model, built on first use."""
        if self._end_problem is None:
            self._build_end_pairs()
        return self._end_problem

    def _build_full(self):
        N, T, d = self.num_points, self.num_steps, self.dimension
        self.start = cp.Parameter((N, d), name='start')
        self.target = cp.Parameter((N, d), name='target')
        self.guide = cp.Parameter(((T - 2) * (N - 2), d), name='guide')
        self.segment_length = cp.Parameter(nonneg=True, name='segment_length')
        # Only the interior steps are variables: the hard start and target enter as data.
        self.interior = cp.Variable(((T - 2) * N, d), name='interior')
        along_time, along_cable, guided = _difference_operators(N, T)
        stacked = cp.vstack([self.start, self.interior, self.target])
        smooth = cp.sum_squares(along_time @ stacked)
        guide = cp.sum_squares(guided @ self.interior - self.guide)
        objective = cp.Minimize(self.w_smooth * smooth + self.w_guide * guide)
        cones = [cp.norm(along_cable @ self.interior, 2, axis=1) <= self.segment_length]
        self._problem = cp.Problem(objective, cones)
        if not self._problem.is_dpp():
            raise AssertionError('the SCOPE problem must be DPP to be compiled once')

    def _build_end_pairs(self):
        """Build the relaxation's conic part: nodes (0, 1) and (N-2, N-1), the end cones only."""
        T, d = self.num_steps, self.dimension
        self._pair_data = []       # per end: (end node, neighbour) boundary values and guide
        self._pair_vars = []
        smooth, guide, cones = 0, 0, []
        time_diff = sp.diags([-1.0, 1.0], [0, 1], shape=(T - 1, T), format='csr')
        self._pair_l0 = cp.Parameter(nonneg=True, name='segment_length')
        for _ in range(2):
            ends = cp.Parameter((4, d), name='boundary')  # end@0, end@T-1, nbr@0, nbr@T-1
            nbr_guide = cp.Parameter((T - 2, d), name='neighbour_guide')
            end = cp.Variable((T - 2, d))
            nbr = cp.Variable((T - 2, d))
            for node, first, last in ((end, 0, 1), (nbr, 2, 3)):
                path = cp.vstack([ends[first:first + 1], node, ends[last:last + 1]])
                smooth += cp.sum_squares(time_diff @ path)
            guide += cp.sum_squares(nbr - nbr_guide)
            cones.append(cp.norm(nbr - end, 2, axis=1) <= self._pair_l0)
            self._pair_data.append((ends, nbr_guide))
            self._pair_vars.append((end, nbr))
        self._end_problem = cp.Problem(
            cp.Minimize(self.w_smooth * smooth + self.w_guide * guide), cones)

    @property
    def key(self):
        """Return what this compiled problem is for: (N, T, d, w_smooth, w_guide)."""
        return (self.num_points, self.num_steps, self.dimension, self.w_smooth, self.w_guide)

    def _check(self, name, value, shape):
        value = np.asarray(value, dtype=float)
        if value.shape != shape:
            raise ValueError(f'{name} of shape {value.shape} does not match {shape} '
                             f'(N={self.num_points}, T={self.num_steps}, d={self.dimension})')
        if not np.all(np.isfinite(value)):
            raise ValueError(f'{name} has non-finite values')
        return value

    def solve(self, start, target, guide=None, segment_length=None, cable_length=None,
              path='auto', **solver_options):
        """
        Plan from ``start`` to ``target``.

        Parameters
        ----------
        start : array_like, shape (N, d)
            The hard first shape.
        target : array_like, shape (N, d)
            The hard last shape.
        guide : array_like, shape (T, N, d), optional
            The guide trajectory g; the linear interpolation of start and target by default.
            Only its interior steps and nodes enter the objective.
        segment_length : float, optional
            l0; :func:`segment_length_bound` of the two shapes by default.
        cable_length : float, optional
            L for the length errors; the start shape's length by default.
        path : str
            One of :data:`SOLVE_PATHS`; ``'auto'`` (the default) returns the first certified
            optimum of the exact shortcuts, and solves the full problem only when they fail.
        **solver_options
            Passed to Clarabel (e.g. ``time_limit``, ``max_iter``).

        Returns
        -------
        PlanResult
            ``success`` is True only for a certified optimum (OPTIMAL status).

        """
        N, T, d = self.num_points, self.num_steps, self.dimension
        if path not in SOLVE_PATHS:
            raise ValueError(f'path must be one of {", ".join(SOLVE_PATHS)}; got {path!r}')
        start = self._check('start', start, (N, d))
        target = self._check('target', target, (N, d))
        if guide is None:
            guide = shapes.linear_interpolation(start, target, T)
        guide = self._check('guide', guide, (T, N, d))
        if cable_length is None:
            cable_length = float(shapes.length(start))
        if segment_length is None:
            segment_length = segment_length_bound(start, target, cable_length)
        for name, shape in (('start', start), ('target', target)):
            longest = shapes.segment_lengths(shape).max()
            if longest > segment_length * (1.0 + 1e-9):
                raise ValueError(
                    f'{name} has a segment of {longest:.6f} m, longer than the segment length '
                    f'bound {segment_length:.6f} m: no plan can hold it')

        begin = time.perf_counter()
        compiled = False
        trajectory, status, used = None, None, path
        if path in ('auto', 'closed_form'):
            trajectory = self._closed_form(start, target, guide)
            used = 'closed_form'
            status = self._certify(trajectory, segment_length)
        if path == 'end_cones' and N < 4:
            status = 'end_cones needs N >= 4: its two end pairs of nodes overlap'
        if status != cp.OPTIMAL and path in ('auto', 'end_cones') and N >= 4:
            if trajectory is None:
                trajectory = self._closed_form(start, target, guide)
            compiled |= 'end_cones' not in self._compiled
            trajectory, status = self._end_cones(trajectory, start, target, guide,
                                                 segment_length, solver_options)
            used = 'end_cones'
            if status == cp.OPTIMAL:
                status = self._certify(trajectory, segment_length)
        # A solver limit hit is the plan's failure, not a reason to start again from scratch.
        limited = status is not None and status.startswith(cp.USER_LIMIT)
        if status != cp.OPTIMAL and path in ('auto', 'conic') and not limited:
            if self._conic is None:
                self._conic = ConicProblem(N, T, d, self.w_smooth, self.w_guide)
                compiled = True
            trajectory, status = self._conic.solve(start, target, guide, segment_length,
                                                   solver_options)
            used = 'conic'
        if status != cp.OPTIMAL and path == 'full':
            compiled |= 'full' not in self._compiled
            trajectory, status = self._full(start, target, guide, segment_length,
                                            solver_options)
            used = 'full'
        if status != cp.OPTIMAL:
            trajectory = None
        return PlanResult(trajectory=trajectory, status=status,
                          solve_time=time.perf_counter() - begin,
                          cable_length=float(cable_length),
                          segment_length=float(segment_length), compiled=compiled,
                          solve_path=used)

    def _closed_form(self, start, target, guide):
        """Return the unconstrained minimiser, (T, N, d): one matrix product per node kind."""
        N, T, d = self.num_points, self.num_steps, self.dimension
        data = np.concatenate([start[None], guide[1:T - 1], target[None]])   # (T, N, d)
        trajectory = np.empty((T, N, d))
        trajectory[0], trajectory[-1] = start, target
        flat = data.reshape(T, N * d)
        inner = slice(d, (N - 1) * d)
        interior = np.empty((T - 2, N * d))
        interior[:, inner] = self._guided @ flat[:, inner]
        for node in (0, N - 1):
            columns = slice(node * d, (node + 1) * d)
            interior[:, columns] = self._unguided @ flat[:, columns]
        trajectory[1:T - 1] = interior.reshape(T - 2, N, d)
        return trajectory

    @staticmethod
    def _certify(trajectory, segment_length):
        """Return OPTIMAL if every segment holds its cone, else a reason (for the next path)."""
        longest = shapes.segment_lengths(trajectory[1:-1]).max()
        if longest <= segment_length * (1.0 + CONE_TOLERANCE):
            return cp.OPTIMAL
        return f'a segment of {longest:.6f} m exceeds l0 = {segment_length:.6f} m'

    def _solve_cvxpy(self, problem, name, solver_options):
        try:
            with warnings.catch_warnings():
                # cvxpy warns of inaccurate solutions; the status reports them as failures.
                warnings.simplefilter('ignore', UserWarning)
                problem.solve(solver=cp.CLARABEL, **{**CLARABEL_SETTINGS, **solver_options})
            status = problem.status
        except cp.error.SolverError as error:
            status = f'solver error: {error}'
        self._compiled.add(name)
        # cvxpy counts user_limit among its inaccurate statuses: name it first.
        if status == cp.USER_LIMIT:
            status = f'{status} (a solver limit, time_limit or max_iter, was hit)'
        elif status in cp.settings.INF_OR_UNB:
            status = f'{status} (no trajectory satisfies the constraints)'
        elif status in cp.settings.INACCURATE:
            status = f'{status} (the solver stopped before certifying an optimum)'
        return str(status)

    def _end_cones(self, trajectory, start, target, guide, segment_length, solver_options):
        """Solve the relaxation with the end cones only, on top of the closed-form interior."""
        N, T = self.num_points, self.num_steps
        trajectory = trajectory.copy()
        problem = self.end_problem
        self._pair_l0.value = float(segment_length)
        for (ends, nbr_guide), (end_node, nbr_node) in zip(self._pair_data, ((0, 1),
                                                                             (N - 1, N - 2))):
            ends.value = np.stack([start[end_node], target[end_node], start[nbr_node],
                                   target[nbr_node]])
            nbr_guide.value = guide[1:T - 1, nbr_node]
        status = self._solve_cvxpy(problem, 'end_cones', solver_options)
        if status == cp.OPTIMAL:
            for (end, nbr), (end_node, nbr_node) in zip(self._pair_vars, ((0, 1),
                                                                          (N - 1, N - 2))):
                trajectory[1:T - 1, end_node] = end.value
                trajectory[1:T - 1, nbr_node] = nbr.value
        return trajectory, status

    def _full(self, start, target, guide, segment_length, solver_options):
        N, T, d = self.num_points, self.num_steps, self.dimension
        problem = self.problem
        self.start.value = start
        self.target.value = target
        self.guide.value = guide[1:T - 1, 1:N - 1].reshape(-1, d)
        self.segment_length.value = float(segment_length)
        status = self._solve_cvxpy(problem, 'full', solver_options)
        trajectory = None
        if status == cp.OPTIMAL:
            trajectory = np.concatenate(
                [start[None], self.interior.value.reshape(T - 2, N, d), target[None]])
        return trajectory, status


CLARABEL_STATUS = {
    'Solved': cp.OPTIMAL,
    'AlmostSolved': 'optimal_inaccurate (the solver stopped before certifying an optimum)',
    'PrimalInfeasible': 'infeasible (no trajectory satisfies the constraints)',
    'AlmostPrimalInfeasible': 'infeasible_inaccurate (no trajectory satisfies the constraints)',
    'MaxIterations': 'user_limit (a solver limit, max_iter, was hit)',
    'MaxTime': 'user_limit (a solver limit, time_limit, was hit)',
}
"""Clarabel's statuses in cvxpy's words; only 'Solved' is a success."""


class QuadraticForm:
    """
    SCOPE's objective over the interior steps x as ``0.5 x' P x + q' x + const``.

    x[((t - 1) N + i) d + k] = p[t, i, k]. The objective w1 |D x + c|^2 + w2 |G x - g|^2 gives a
    fixed P = 2 (w1 D'D + w2 G'G) (upper triangle, as Clarabel takes it) and a q that depends on
    the start, target and guide.

    Parameters
    ----------
    num_points : int
        N.
    num_steps : int
        T.
    dimension : int
        d.
    w_smooth : float
        w1.
    w_guide : float
        w2.

    """

    def __init__(self, num_points, num_steps, dimension, w_smooth, w_guide):
        N, T, d = self.shape = (num_points, num_steps, dimension)
        nd = N * d
        time_diff = sp.diags([-1.0, 1.0], [0, 1], shape=(T - 1, T), format='csc')
        along_time = sp.kron(time_diff, sp.identity(nd), format='csc')
        self._inner = along_time[:, nd:(T - 1) * nd]                  # D
        self._boundary = sp.hstack([along_time[:, :nd], along_time[:, (T - 1) * nd:]],
                                   format='csc')
        pick = sp.kron(sp.identity(N, format='csc')[1:N - 1], sp.identity(d), format='csc')
        self._guided = sp.kron(sp.identity(T - 2), pick, format='csc')   # G
        self._w = (w_smooth, w_guide)
        self.P = sp.triu(2.0 * (w_smooth * (self._inner.T @ self._inner)
                                + w_guide * (self._guided.T @ self._guided)), format='csc')

    def linear_term(self, start, target, guide):
        """Return q for start, target (N, d) and guide (T, N, d)."""
        N, T, d = self.shape
        w_smooth, w_guide = self._w
        c = self._boundary @ np.concatenate([start.ravel(), target.ravel()])
        g = guide[1:T - 1, 1:N - 1].ravel()
        return 2.0 * (w_smooth * (self._inner.T @ c) - w_guide * (self._guided.T @ g))


class ConicProblem:
    """
    SCOPE as Clarabel's standard form, assembled once per size and weights.

    The objective is :class:`QuadraticForm`'s; each cone (l0, p[t, i+1] - p[t, i]) gives fixed
    rows of A and l0 in b. A plan updates q and b of a persistent solver and solves.

    Its arguments are :class:`QuadraticForm`'s: (N, T, d, w_smooth, w_guide).

    """

    def __init__(self, num_points, num_steps, dimension, w_smooth, w_guide):
        N, T, d = num_points, num_steps, dimension
        self.shape = (N, T, d)
        self.form = QuadraticForm(N, T, d, w_smooth, w_guide)
        segment = sp.kron(sp.diags([-1.0, 1.0], [0, 1], shape=(N - 1, N)), sp.identity(d))
        rows = sp.kron(sp.identity(T - 2), segment, format='csr')       # (T-2)(N-1)d x n
        cones = (T - 2) * (N - 1)
        # Cone j occupies rows j (d + 1) .. j (d + 1) + d: a zero row for l0, then the segment.
        order = np.arange(cones * (d + 1)).reshape(cones, d + 1)
        rows = rows.tocoo()
        self._A = sp.csc_matrix((rows.data, (order[:, 1:].ravel()[rows.row], rows.col)),
                                shape=(cones * (d + 1), rows.shape[1]))
        self._l0_rows = order[:, 0]
        self._cones = [clarabel.SecondOrderConeT(d + 1)] * cones
        self._solver = None
        self._options = None

    def _settings(self, options):
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False       # data updates need it off
        for name, value in {**CLARABEL_SETTINGS, **options}.items():
            setattr(settings, name, value)
        return settings

    def solve(self, start, target, guide, segment_length, options):
        """Solve for start, target (N, d), guide (T, N, d) and l0; return (trajectory, status)."""
        N, T, d = self.shape
        q = self.form.linear_term(start, target, guide)
        b = np.zeros(self._A.shape[0])
        b[self._l0_rows] = segment_length
        if self._solver is None or options != self._options:
            self._solver = clarabel.DefaultSolver(self.form.P, q, self._A, b, self._cones,
                                                  self._settings(options))
            self._options = dict(options)
        else:
            self._solver.update(q=q, b=b)
        solution = self._solver.solve()
        name = str(solution.status).split('.')[-1]
        status = CLARABEL_STATUS.get(name, f'solver error: {name}')
        if status != cp.OPTIMAL:
            return None, status
        interior = np.asarray(solution.x).reshape(T - 2, N, d)
        return np.concatenate([start[None], interior, target[None]]), status


CLARABEL_SETTINGS = {'tol_gap_abs': 1e-10, 'tol_gap_rel': 1e-10, 'tol_feas': 1e-10,
                     'time_limit': float('inf'), 'max_iter': 200}
"""
Clarabel's tolerances here: 1000 times tighter than its defaults.

The objective is strongly convex but flat (its smallest curvature is about w1 (pi / T)^2), so an
interior-point answer with duality gap eps lies about sqrt(eps) from the optimum: with Clarabel's
defaults 1e-5 m and more inside nearly active cones; with these, two conic answers agree to about
1e-5 m and a cone-free one to a few 1e-6 m, for one or two more iterations. 1e-11 is beyond what
Clarabel certifies here (it reports an inaccurate solution). The limits are Clarabel's defaults,
passed every time because cvxpy keeps the settings of a problem's previous solve.
"""

CONE_TOLERANCE = 1e-7
"""Relative slack on l0 when certifying a shortcut's answer (Clarabel's own is about 1e-8)."""


class ScopePlanner:
    """
    Plans with SCOPE, keeping one compiled :class:`ScopeProblem` per size and weights.

    Parameters
    ----------
    w_smooth : float
        w1.
    w_guide : float
        w2.
    cache_size : int
        How many compiled problems to keep (least recently used dropped first).

    """

    def __init__(self, w_smooth=1.0, w_guide=0.1, cache_size=64):
        self.w_smooth = float(w_smooth)
        self.w_guide = float(w_guide)
        self.cache_size = int(cache_size)
        self._problems = {}
        self.compilations = 0

    def problem(self, num_points, num_steps, dimension):
        """Return the problem for (N, T, d) and the current weights, building it once."""
        key = (int(num_points), int(num_steps), int(dimension), self.w_smooth, self.w_guide)
        problem = self._problems.pop(key, None)
        if problem is None:
            problem = ScopeProblem(*key)
            self.compilations += 1
            while len(self._problems) >= self.cache_size:
                self._problems.pop(next(iter(self._problems)))
        self._problems[key] = problem
        return problem

    def plan(self, start, target, num_steps, guide=None, segment_length=None,
             cable_length=None, path='auto', **solver_options):
        """Plan T shapes from ``start`` (N, d) to ``target`` (N, d); see ScopeProblem.solve."""
        start = np.asarray(start, dtype=float)
        problem = self.problem(start.shape[0], num_steps, start.shape[1])
        return problem.solve(start, target, guide=guide, segment_length=segment_length,
                             cable_length=cable_length, path=path, **solver_options)
