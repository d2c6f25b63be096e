r"""
SCOPE for one size and pair of weights: the solve paths behind one dispatcher.

.. math::

    \min_p \; w_1 S + w_2 M \quad \text{s.t.} \quad p[0] = P_s,\; p[T-1] = P_e,\;
    \| p[t, i+1] - p[t, i] \|_2 \le l_0 \;\; \forall t, i

    S = \sum_{t=0}^{T-2} \sum_{i=0}^{N-1} \| p[t+1, i] - p[t, i] \|^2, \qquad
    M = \sum_{t=1}^{T-2} \sum_{i=1}^{N-2} \| p[t, i] - g[t, i] \|^2

(Algorithm 1 of the paper with its typos corrected: docs/method.md, section 1.) Each path is a
:class:`~scope_ros.core.solvers.base.SolvePath`, ``solve(instance, start) -> PathOutcome``,
built on first use (most plans end at the closed form, and closed-loop replanning asks for many
sizes). The dispatcher only chooses: it tries the paths in order, gives each what is left of
the plan's time limit, and certifies what they answer (:func:`scope_ros.core.certificate.certify`).
"""

import time

import numpy as np

from scope_ros.core.certificate import certify
from scope_ros.core.instance import Frame, make_instance
from scope_ros.core.kkt import KKTSystem
from scope_ros.core.newton import MAX_CHANGES
from scope_ros.core.objective import QuadraticForm
from scope_ros.core.result import PlanResult, Status
from scope_ros.core.solvers.active_set import ActiveSet
from scope_ros.core.solvers.base import deadline_of, PathOutcome, SolvePath, Start, WarmStart
from scope_ros.core.solvers.closed_form import ClosedForm
from scope_ros.core.solvers.conic import Conic
from scope_ros.core.solvers.interior import Interior

PATHS = {path.name: path for path in (ClosedForm, ActiveSet, Interior, Conic)}
"""
The solve paths by name.

``'closed_form'``: the unconstrained minimiser, exact when it satisfies every cone (convex
objective, KKT with zero multipliers). ``'active_set'``: Newton on the KKT system of the
binding cones, from a previous plan's active set and multipliers (``warm_start``), or without
one from T = 30 steps on, from the plan with a third of the steps
(:meth:`ScopeProblem.coarse_plan`), or from the closed form. ``'interior'``: a primal-dual
interior-point method on the banded Newton system, then Newton's polish. ``'conic'``: the whole
problem, assembled once as Clarabel's matrices, then Newton's polish. cvxpy's DPP compilation
would store a tensor of size (variables x parameters), 40 GiB at N = 200, T = 100, which is why
no path goes through cvxpy (the benchmark's compiled model is in :mod:`scope_ros.tools`).
"""

AUTO = ('closed_form', 'active_set', 'interior', 'conic')
"""The paths ``auto`` tries, in order; it returns the first certified answer."""

SOLVE_PATHS = ('auto',) + tuple(PATHS)
"""What ``path`` may name."""

COARSE_FROM = 30
"""Without a warm start, ``active_set`` starts from the plan with (T - 1) / COARSENING + 1
steps from T = COARSE_FROM steps on, where a Newton factorisation takes COARSE_FLOPS or more
(:meth:`ScopeProblem.coarse_plan`)."""

COARSE_FLOPS = 1e7
"""See COARSE_FROM: below it (about a millisecond here), the coarse plan's own overhead
costs about what it saves."""

COARSENING = 3
"""See COARSE_FROM."""

COARSE_CHANGES = 20
"""Active-set changes a start from the coarse plan may take before the interior-point path
answers instead."""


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
        self._form = None
        self._system = None
        self._coarse = None
        self._paths = {'closed_form': ClosedForm(self)}

    @property
    def form(self):
        """Return the problem's objective (built on first use)."""
        if self._form is None:
            self._form = QuadraticForm(self.dims, self.w_smooth, self.w_guide)
        return self._form

    @property
    def system(self):
        """Return the problem's KKT matrices (built on first use)."""
        if self._system is None:
            self._system = KKTSystem(self.form)
        return self._system

    def forget(self):
        """
        Drop what one plan leaves for the next (the last Newton factor).

        Successive plans of one size share Newton's last factor: a warm start's first step
        is a chord step on it. A benchmark's cold plan starts from nothing kept.
        """
        if self._system is not None:
            self._system.kept = None
        if self._coarse is not None:
            self._coarse.forget()

    @property
    def key(self):
        """Return what this problem is for: (N, T, d, w_smooth, w_guide)."""
        return self.dims + (self.w_smooth, self.w_guide)

    def path(self, name):
        """Return the solver of one path, built on its first use."""
        solver = self._paths.get(name)
        if solver is None:
            if name not in PATHS:
                raise ValueError(f'path must be one of {", ".join(SOLVE_PATHS)}; got {name!r}')
            solver = self._paths[name] = PATHS[name](self)
        return solver

    def solve(self, start, target, guide=None, segment_length=None, cable_length=None,
              path='auto', warm_start=None, **solver_options):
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
        path : str or SolvePath
            One of :data:`SOLVE_PATHS`, or a path of one's own (built for this problem),
            whose answers are certified like the package's.
        warm_start : PlanResult, optional
            A previous certified plan of the same size: ``active_set`` starts from its active
            cones and multipliers.
        **solver_options
            Passed to Clarabel (e.g. ``time_limit``, ``max_iter``).

        Returns
        -------
        PlanResult
            ``success`` is True only for a certified optimum.

        """
        if isinstance(path, SolvePath):
            names = (path,)
        elif path in SOLVE_PATHS:
            names = AUTO if path == 'auto' else (path,)
        else:
            raise ValueError(f'path must be one of {", ".join(SOLVE_PATHS)}; got {path!r}')
        began = time.perf_counter()
        given = make_instance(self.dims, start, target, guide, segment_length, cable_length)
        closed_form = self._paths['closed_form']
        if names[0] == 'closed_form':
            # The closed form is a linear map, exact in any frame: tried as given, it spares
            # the frame's arithmetic on the plans it answers (most of them).
            outcome = closed_form.solve(given, Start(options=solver_options))
            if outcome.status is Status.OPTIMAL or path == 'closed_form':
                return self._result(outcome, given, None, 'closed_form', False, began)
            names = names[1:]
        # Position and scale must not change the answer: the solvers' tolerances are absolute.
        frame = Frame.of(given)
        instance = frame.instance(given)
        # The cone-free minimiser in this frame: where the paths start and, on the nodes no
        # binding cone touches, the answer itself (the certificate's x(0)).
        cone_free = closed_form.minimiser(instance)
        if path == 'auto':
            # Rounding at a large offset can fail the cone check as given but not here.
            outcome = closed_form.solve(instance, Start(cone_free, solver_options))
            if outcome.status is Status.OPTIMAL:
                return self._result(outcome, given, frame, 'closed_form', False, began)
        start = self._start(instance, cone_free, self._warm(warm_start, frame), names,
                            solver_options, began)
        if start is None:
            return self._result(PathOutcome.time_up(), given, frame, 'active_set', False,
                                began)
        compiled = False
        outcome, used = None, path
        for name in names:
            used = name.name if isinstance(name, SolvePath) else name
            # Every path, and the coarse plan, gets what is left of the plan's time limit.
            options = _remaining(solver_options, began)
            if options is None:
                outcome = PathOutcome.time_up()
                break
            solver = name if isinstance(name, SolvePath) else self.path(name)
            outcome = solver.solve(instance, Start(cone_free, options, start.warm,
                                                   start.max_changes, start.cold))
            compiled |= outcome.compiled
            if outcome.candidate:
                outcome = certify(self.system, instance, outcome, cone_free,
                                  polish=solver.needs_polish, deadline=deadline_of(options))
            # A solver limit hit is the plan's failure, not a reason to start again.
            if outcome.status is Status.OPTIMAL or outcome.status.limit:
                break
        return self._result(outcome, given, frame, used, compiled, began)

    def _start(self, instance, cone_free, warm, names, options, began):
        """
        Return the paths' :class:`Start` (without options), or None where time ran out.

        A warm start is the previous plan's. Without one, ``active_set`` grows the active set
        from the cones the cone-free minimiser violates where that is quick, and otherwise
        starts from the coarse plan (:meth:`coarse_plan`), with fewer changes allowed.
        """
        cold = None
        if warm is None and 'active_set' in names:
            cold = self.path('active_set').cold(cone_free, instance.segment_length)
        if cold is None or cold.quick:
            return Start(cone_free, warm=warm, max_changes=MAX_CHANGES, cold=cold)
        left = _remaining(options, began)
        if left is None:
            return None
        coarse = self.coarse_plan(instance, left)
        if coarse is not None and coarse.status.limit:
            return None
        warm = self._from_coarse(coarse) if coarse is not None and coarse.success else None
        return Start(cone_free, warm=warm, max_changes=COARSE_CHANGES, cold=cold)

    def _result(self, outcome, given, frame, used, compiled, began):
        """Return a path's outcome as a PlanResult in the given frame (``frame``: its own)."""
        success = outcome.status is Status.OPTIMAL
        trajectory = None
        scale = 1.0 if frame is None else frame.scale
        if success:
            trajectory = (outcome.trajectory if frame is None
                          else frame.from_local(outcome.trajectory))
            trajectory[0], trajectory[-1] = given.start, given.target      # exactly as given
        multipliers = outcome.multipliers
        if success and multipliers is None:
            multipliers = np.zeros((self.dims[1] - 2) * (self.dims[0] - 1))
        return PlanResult(trajectory=trajectory, status=outcome.status, reason=outcome.reason,
                          solve_time=time.perf_counter() - began,
                          cable_length=given.cable_length,
                          segment_length=given.segment_length, solve_path=used,
                          compiled=compiled,
                          # The objective is quadratic in positions: it scales as L^2.
                          gap=outcome.gap * scale ** 2 if success else float('nan'),
                          final_error=0.0 if success else float('nan'),
                          multipliers=multipliers if success else None)

    def coarse_plan(self, instance, options):
        """
        Return the plan with a third of the steps (a PlanResult), or None where none is made.

        The plan with T' = (T - 1) / 3 + 1 steps, its guide sampled at its times and w2 scaled
        by (T - 2)(T - 1) / ((T' - 2)(T' - 1)) (the weight that keeps S and M in the balance
        they have at T steps; docs/method.md, section 14). It is itself planned with ``auto``,
        so from a coarser one where T' is large enough, with ``options`` (what is left of the
        plan's time limit). None below COARSE_FROM steps or COARSE_FLOPS.
        """
        N, T, d = self.dims
        if T < COARSE_FROM or self.system.factor_flops < COARSE_FLOPS:
            return None
        steps = (T - 1) // COARSENING + 1
        if self._coarse is None:
            self._coarse = ScopeProblem(N, steps, d, self.w_smooth,
                                        self.w_guide * self._coarse_ratio(steps))
        return self._coarse.solve(
            instance.start, instance.target, _resample(instance.guide, steps),
            segment_length=instance.segment_length, cable_length=instance.cable_length,
            **options)

    def _coarse_ratio(self, steps):
        """Return (T - 2)(T - 1) / ((T' - 2)(T' - 1)) for a coarse plan of T' steps."""
        T = self.dims[1]
        return (T - 2) * (T - 1) / ((steps - 2) * (steps - 1))

    def _from_coarse(self, coarse):
        """
        Return the coarse plan interpolated back to T steps, as a :class:`WarmStart`.

        Its shapes are feasible (the cones are convex); its multipliers are divided by the
        weights' ratio, as a warm start's.
        """
        N, T, _ = self.dims
        steps = len(coarse.trajectory)
        multipliers = np.zeros((steps, N - 1))
        multipliers[1:steps - 1] = coarse.multipliers.reshape(steps - 2, N - 1)
        # A fine step between a binding coarse one and a free one starts binding: cones that
        # should not leave at once, where the ones missing would join a few a change.
        return WarmStart(_resample(coarse.trajectory, T),
                         _resample(multipliers, T)[1:T - 1].ravel() / self._coarse_ratio(steps))

    def _warm(self, warm_start, frame):
        """Return a previous plan as a :class:`WarmStart` in this frame, or None."""
        N, T, d = self.dims
        trajectory = getattr(warm_start, 'trajectory', None)
        multipliers = getattr(warm_start, 'multipliers', None)
        if (trajectory is None or multipliers is None
                or np.shape(trajectory) != (T, N, d)
                or np.shape(multipliers) != ((T - 2) * (N - 1),)):
            return None
        return WarmStart(frame.to_local(trajectory), np.asarray(multipliers, dtype=float))


def _remaining(options, began):
    """
    Return ``options`` with ``time_limit`` what is left of it since ``began``, or None if none.

    Without a (finite) time limit, ``options`` as they are.
    """
    limit = options.get('time_limit')
    if limit is None or not np.isfinite(limit):
        return options
    left = began + limit - time.perf_counter()
    return {**options, 'time_limit': left} if left > 0.0 else None


def _resample(values, steps):
    """Return ``values`` (S, ...) at ``steps`` equally spaced times, linearly interpolated."""
    position = np.linspace(0.0, len(values) - 1, steps)
    lower = np.minimum(position.astype(int), len(values) - 2)
    weight = (position - lower).reshape((steps,) + (1,) * (values.ndim - 1))
    return (1.0 - weight) * values[lower] + weight * values[lower + 1]
