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

import dataclasses
import time

import numpy as np
from scope_ros.core import kkt, paths
from scope_ros.core.closed_form import ClosedForm
from scope_ros.core.conic import Conic
from scope_ros.core.instance import make_instance
from scope_ros.core.interior import Interior
from scope_ros.core.kkt import ActiveSet, certified, KKTSystem
from scope_ros.core.paths import PathOutcome
from scope_ros.core.result import PlanResult, Status

SOLVE_PATHS = ('auto', 'closed_form', 'active_set', 'interior', 'end_cones', 'conic', 'full')
"""
How :meth:`ScopeProblem.solve` may reach the optimum.

``'closed_form'``: the unconstrained minimiser, exact when it satisfies every cone (convex
objective, KKT with zero multipliers). ``'end_cones'``: the problem with only the two end
segments' cones, exact when its solution satisfies every cone (it is a relaxation).
``'active_set'``: Newton on the KKT system of the binding cones, from a previous plan's
active set and multipliers (``warm_start``), or without one from T = 30 steps on, from the
plan with a third of the steps (:meth:`ScopeProblem.coarse_start`), or from the closed form.
``'interior'``: a primal-dual interior-point method on the banded Newton system
(:mod:`scope_ros.core.interior`), then Newton's polish.
``'conic'``: the whole problem, assembled once as Clarabel's matrices. ``'full'``: the whole
problem as the compiled cvxpy model, the reference. ``'auto'`` tries closed_form, active_set,
interior, then conic, and returns the first certified answer. Every path solves in a frame
centred on the start shape and scaled by the cable's length, and every answer but the closed
form's is certified by a dual point (:func:`scope_ros.core.kkt.certified`). cvxpy's DPP
compilation stores a tensor of size (variables x parameters), 40 GiB at N = 200, T = 100,
which is why the fallback does not go through cvxpy.
"""

AUTO = ('closed_form', 'active_set', 'interior', 'conic')
"""The paths ``auto`` tries, in order."""

COARSE_FROM = 30
"""Without a warm start, ``active_set`` starts from the plan with (T - 1) / COARSENING + 1
steps from T = COARSE_FROM steps on, where a Newton factorisation takes COARSE_FLOPS or more
(:meth:`ScopeProblem.coarse_start`)."""

COARSE_FLOPS = 1e7
"""See COARSE_FROM: below it (about a millisecond here), the coarse plan's own overhead
costs about what it saves."""

COARSENING = 3
"""See COARSE_FROM."""

COARSE_CHANGES = 20
"""Active-set changes a start from the coarse plan may take before the interior-point path
answers instead."""


@dataclasses.dataclass(frozen=True)
class Frame:
    """Coordinates centred on the start shape and scaled by the cable's length."""

    centre: np.ndarray
    scale: float

    @classmethod
    def of(cls, instance):
        """Return the frame of an instance (its start's centroid, its cable length)."""
        return cls(instance.start.mean(axis=0), instance.cable_length)

    def to_local(self, points):
        """Map points (..., d) into the frame."""
        return (np.asarray(points, dtype=float) - self.centre) / self.scale

    def from_local(self, points):
        """Map points (..., d) back out of the frame."""
        return points * self.scale + self.centre

    def instance(self, instance):
        """Return the instance in the frame (its l0 scaled, its cable of length 1)."""
        return dataclasses.replace(
            instance, start=self.to_local(instance.start), target=self.to_local(instance.target),
            guide=self.to_local(instance.guide),
            segment_length=instance.segment_length / self.scale, cable_length=1.0)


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
        self._system = None
        self._coarse = None

    @property
    def system(self):
        """Return the problem's KKT matrices (built on first use)."""
        if self._system is None:
            self._system = KKTSystem(self.dims, self.w_smooth, self.w_guide)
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
            weights = (self.w_smooth, self.w_guide)
            if name == 'conic':
                solver = Conic(self.dims, *weights)
            elif name == 'full':
                from scope_ros.core.cvxpy_models import Full
                solver = Full(self.dims, *weights)
            elif name == 'active_set':
                solver = ActiveSet(self.system)
            elif name == 'interior':
                solver = Interior(self.system)
            elif name == 'end_cones':
                from scope_ros.core.cvxpy_models import EndCones
                solver = EndCones(self.dims, *weights, self._paths['closed_form'])
            else:
                raise ValueError(f'path must be one of {", ".join(SOLVE_PATHS)}; got {name!r}')
            self._paths[name] = solver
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
        path : str
            One of :data:`SOLVE_PATHS`.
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
        if path not in SOLVE_PATHS:
            raise ValueError(f'path must be one of {", ".join(SOLVE_PATHS)}; got {path!r}')
        began = time.perf_counter()
        given = make_instance(self.dims, start, target, guide, segment_length, cable_length)
        names = AUTO if path == 'auto' else (path,)
        closed_form = self._paths['closed_form']
        if names[0] == 'closed_form':
            # The closed form is a linear map, exact in any frame: tried as given, it spares
            # the frame's arithmetic on the plans it answers (most of them).
            outcome = closed_form.solve(given, solver_options)
            if outcome.status is Status.OPTIMAL or path == 'closed_form':
                return self._result(outcome, given, None, 'closed_form', False, began)
            names = names[1:]
        # Position and scale must not change the answer: the solvers' tolerances are absolute.
        frame = Frame.of(given)
        instance = frame.instance(given)
        warm = self._warm(warm_start, frame)
        # The cone-free minimiser in this frame: where the paths start and, on the nodes no
        # binding cone touches, the answer itself (the certificate's x(0)).
        cone_free = closed_form.minimiser(instance)
        if path == 'auto':
            # Rounding at a large offset can fail the cone check as given but not here.
            outcome = closed_form.solve(instance, solver_options, cone_free)
            if outcome.status is Status.OPTIMAL:
                return self._result(outcome, given, frame, 'closed_form', False, began)
        changes, cold = kkt.MAX_CHANGES, None
        if warm is None and 'active_set' in names:
            cold = self.path('active_set').cold(cone_free, instance.segment_length)
        if cold is not None and not cold[1]:
            options = _remaining(solver_options, began)
            warm = None if options is None else self.coarse_start(instance, options)
            if options is None or warm is TIME_UP:
                return self._result(paths.time_up(), given, frame, 'active_set', False,
                                    began)
            changes = COARSE_CHANGES
        compiled = False
        outcome, used = None, path
        for name in names:
            if name == 'end_cones' and self.dims[0] < 4:
                outcome = PathOutcome(None, Status.NOT_CERTIFIED, 'end_cones needs N >= 4: '
                                      'its two end pairs of nodes overlap')
                break
            # Every path, and the coarse plan, gets what is left of the plan's time limit.
            options = _remaining(solver_options, began)
            if options is None:
                outcome, used = paths.time_up(), name
                break
            solver = self.path(name)
            if name == 'active_set':
                outcome = solver.solve(instance, options, cone_free, warm, changes, cold)
            else:
                outcome = solver.solve(instance, options, cone_free)
            used = name
            compiled |= outcome.compiled
            candidate = (outcome.status in (Status.OPTIMAL, Status.INACCURATE)
                         and outcome.trajectory is not None)
            if candidate:
                # active_set's answer is Newton's fixed point already: no polish.
                outcome = certified(self.system, instance, outcome, cone_free,
                                    polish=name != 'active_set',
                                    deadline=paths.deadline(options))
            # A solver limit hit is the plan's failure, not a reason to start again.
            if outcome.status is Status.OPTIMAL or outcome.status.limit:
                break
        return self._result(outcome, given, frame, used, compiled, began)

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

    def coarse_start(self, instance, options):
        """
        Return a start for Newton from the plan with a third of the steps, or None.

        The plan with T' = (T - 1) / 3 + 1 steps, its guide sampled at its times and w2 scaled
        by (T - 2)(T - 1) / ((T' - 2)(T' - 1)) (the weight that keeps S and M in the balance
        they have at T steps; docs/method.md, section 14), interpolated back to T steps: its
        shapes (feasible: the cones are convex), and its multipliers over the same scale, as
        a warm start's. It is itself planned with ``auto``, so from a coarser one where T' is
        large enough. None below COARSE_FROM steps or COARSE_FLOPS, or where the coarse plan
        fails; TIME_UP where it hits a limit of ``options`` (the plan's, what is left of it).
        """
        N, T, d = self.dims
        if T < COARSE_FROM or self.system.factor_flops < COARSE_FLOPS:
            return None
        steps = (T - 1) // COARSENING + 1
        ratio = (T - 2) * (T - 1) / ((steps - 2) * (steps - 1))
        if self._coarse is None:
            self._coarse = ScopeProblem(N, steps, d, self.w_smooth, self.w_guide * ratio)
        coarse = self._coarse.solve(
            instance.start, instance.target, _resample(instance.guide, steps),
            segment_length=instance.segment_length, cable_length=instance.cable_length,
            **options)
        if coarse.status.limit:
            return TIME_UP
        if not coarse.success:
            return None
        multipliers = np.zeros((steps, N - 1))
        multipliers[1:steps - 1] = coarse.multipliers.reshape(steps - 2, N - 1)
        # A fine step between a binding coarse one and a free one starts binding: cones that
        # should not leave at once, where the ones missing would join a few a change.
        return (_resample(coarse.trajectory, T),
                _resample(multipliers, T)[1:T - 1].ravel() / ratio)

    def _warm(self, warm_start, frame):
        """Return a previous plan's (trajectory, multipliers) in this frame, or None."""
        N, T, d = self.dims
        trajectory = getattr(warm_start, 'trajectory', None)
        multipliers = getattr(warm_start, 'multipliers', None)
        if (trajectory is None or multipliers is None
                or np.shape(trajectory) != (T, N, d)
                or np.shape(multipliers) != ((T - 2) * (N - 1),)):
            return None
        return frame.to_local(trajectory), np.asarray(multipliers, dtype=float)


TIME_UP = object()
"""What :meth:`ScopeProblem.coarse_start` returns when the coarse plan hit a solver limit."""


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
