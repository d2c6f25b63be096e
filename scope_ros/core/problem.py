r"""
SCOPE for one size and pair of weights: the solve paths behind one dispatcher.

.. math::

    \min_p \; w_1 S + w_2 M \quad \text{s.t.} \quad p[0] = P_s,\; p[T-1] = P_e,\;
    \| p[t, i+1] - p[t, i] \|_2 \le l_0 \;\; \forall t, i

    S = \sum_{t=0}^{T-2} \sum_{i=0}^{N-1} \| p[t+1, i] - p[t, i] \|^2, \qquad
    M = \sum_{t=1}^{T-2} \sum_{i=1}^{N-2} \| p[t, i] - g[t, i] \|^2

(Algorithm 1 of the paper with its typos corrected: docs/method.md, section 1.) Each path is a
class with ``solve(instance, options, previous) -> PathOutcome``; they are built on first use,
because most plans end at the closed form and closed-loop replanning asks for many sizes.
"""

import time

from scope_ros.core.closed_form import ClosedForm
from scope_ros.core.conic import Conic
from scope_ros.core.instance import make_instance
from scope_ros.core.paths import PathOutcome
from scope_ros.core.result import PlanResult, Status

SOLVE_PATHS = ('auto', 'closed_form', 'end_cones', 'conic', 'full')
"""
How :meth:`ScopeProblem.solve` may reach the optimum.

``'closed_form'``: the unconstrained minimiser, exact when it satisfies every cone (convex
objective, KKT with zero multipliers). ``'end_cones'``: the problem with only the two end
segments' cones, exact when its solution satisfies every cone (it is a relaxation).
``'conic'``: the whole problem, assembled once as Clarabel's matrices. ``'full'``: the whole
problem as the compiled cvxpy model, the reference. ``'auto'`` tries closed_form, end_cones,
then conic, and returns the first certified answer. cvxpy's DPP compilation stores a tensor of
size (variables x parameters), 40 GiB at N = 200, T = 100, which is why the fallback does not go
through cvxpy.
"""

AUTO = ('closed_form', 'end_cones', 'conic')
"""The paths ``auto`` tries, in order."""


class ScopeProblem:
    """
    The SCOPE problem for one size (N, T, d) and one pair of weights.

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
        w2 (>= 0).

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
        self.dims = (int(num_points), int(num_steps), int(dimension))
        self.w_smooth, self.w_guide = float(w_smooth), float(w_guide)
        self._paths = {'closed_form': ClosedForm(self.dims, self.w_smooth, self.w_guide)}

    @property
    def key(self):
        """Return what this problem is for: (N, T, d, w_smooth, w_guide)."""
        return self.dims + (self.w_smooth, self.w_guide)

    def path(self, name):
        """Return the solver of one path, built on its first use."""
        solver = self._paths.get(name)
        if solver is None:
            weights = (self.w_smooth, self.w_guide)
            if name == 'conic':
                solver = Conic(self.dims, *weights)
            elif name == 'full':
                from scope_ros.core.cvxpy_models import Full
                solver = Full(self.dims, *weights)
            elif name == 'end_cones':
                from scope_ros.core.cvxpy_models import EndCones
                solver = EndCones(self.dims, *weights, self._paths['closed_form'])
            else:
                raise ValueError(f'path must be one of {", ".join(SOLVE_PATHS)}; got {name!r}')
            self._paths[name] = solver
        return solver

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
        segment_length : float, optional
            l0; :func:`scope_ros.core.instance.segment_length_bound` of the shapes by default.
        cable_length : float, optional
            L for the length errors; the start shape's length by default.
        path : str
            One of :data:`SOLVE_PATHS`.
        **solver_options
            Passed to Clarabel (e.g. ``time_limit``, ``max_iter``).

        Returns
        -------
        PlanResult
            ``success`` is True only for a certified optimum.

        """
        if path not in SOLVE_PATHS:
            raise ValueError(f'path must be one of {", ".join(SOLVE_PATHS)}; got {path!r}')
        instance = make_instance(self.dims, start, target, guide, segment_length, cable_length)
        began = time.perf_counter()
        compiled = False
        outcome, used = None, path
        for name in (AUTO if path == 'auto' else (path,)):
            if name == 'end_cones' and self.dims[0] < 4:
                if path == 'auto':
                    continue
                outcome = PathOutcome(None, Status.NOT_CERTIFIED, 'end_cones needs N >= 4: '
                                      'its two end pairs of nodes overlap')
                break
            previous = outcome.trajectory if outcome is not None else None
            outcome, used = self.path(name).solve(instance, solver_options, previous), name
            compiled |= outcome.compiled
            # A solver limit hit is the plan's failure, not a reason to start again.
            if outcome.status is Status.OPTIMAL or outcome.status.limit:
                break
        success = outcome.status is Status.OPTIMAL
        return PlanResult(trajectory=outcome.trajectory if success else None,
                          status=outcome.status, reason=outcome.reason,
                          solve_time=time.perf_counter() - began,
                          cable_length=instance.cable_length,
                          segment_length=instance.segment_length, solve_path=used,
                          compiled=compiled, gap=outcome.gap if success else float('nan'),
                          final_error=0.0 if success else float('nan'))
