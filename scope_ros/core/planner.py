"""
The public planning API: :func:`plan`, :func:`plan_inextensible` and :class:`Planner`.

A planner keeps one built problem per size and weights between calls; the two functions share
one planner.
"""

import dataclasses
import threading
import time

import numpy as np

from scope_ros.core import guides, shapes
from scope_ros.core.inextensible import (InextensibleProblem, MAX_ITERATIONS, SEGMENT_TOLERANCE,
                                         StepBackend)
from scope_ros.core.problem import ScopeProblem
from scope_ros.core.result import failure, PlanResult, Status


def _guide(guide, start, target, num_steps):
    """Return the guide trajectory (T, N, d) for a guide name or array."""
    if isinstance(guide, str):
        if guide not in guides.GUIDES:
            raise ValueError(f'guide must be one of {", ".join(guides.GUIDES)} or an array of '
                             f'shape (T, N, d); got {guide!r}')
        return guides.GUIDES[guide](start, target, num_steps)
    return np.asarray(guide, dtype=float)


REFINEMENT_CACHE = 4
"""How many sizes' inextensible refinements a planner keeps."""


class Planner:
    """
    Plans with SCOPE, keeping one :class:`ScopeProblem` (and refinement) per size and weights.

    Its methods take the arguments of :func:`plan`. One planner may be shared between threads:
    a lock serialises its calls (a built problem keeps solver state between plans).

    Parameters
    ----------
    cache_size : int
        How many problems to keep (least recently used dropped first).

    Attributes
    ----------
    compilations : int
        How many problems have been built.

    """

    def __init__(self, cache_size=64):
        self.cache_size = int(cache_size)
        self._problems = {}
        self._refinements = {}
        self._lock = threading.Lock()
        self.compilations = 0

    def problem(self, num_points, num_steps, dimension, w_smooth=1.0, w_guide=0.1):
        """Return the problem for (N, T, d) and the weights, building it once."""
        key = (int(num_points), int(num_steps), int(dimension), float(w_smooth), float(w_guide))
        problem = self._problems.pop(key, None)
        if self._problems:
            # Only the problem in use keeps its last Newton factor (up to MAX_BAND_BYTES): a
            # replan comes back to it, and the cache holds up to cache_size problems. The
            # last one used before this one is the only other that can hold one.
            next(reversed(self._problems.values())).forget()
        if problem is None:
            problem = ScopeProblem(*key)
            self.compilations += 1
            while len(self._problems) >= self.cache_size:
                self._problems.pop(next(iter(self._problems)))
        self._problems[key] = problem
        return problem

    def plan(self, start, target, num_steps, guide='linear', w_smooth=1.0, w_guide=0.1,
             segment_length=None, cable_length=None, warm_start=None, time_limit=None,
             path='auto', **solver_options):
        """Plan with SCOPE; see :func:`plan`."""
        start = np.asarray(start, dtype=float)
        target = np.asarray(target, dtype=float)
        if time_limit is not None:
            solver_options['time_limit'] = float(time_limit)
        with self._lock:
            problem = self.problem(start.shape[0], num_steps, start.shape[-1], w_smooth,
                                   w_guide)
            return problem.solve(start, target, _guide(guide, start, target, num_steps),
                                 segment_length=segment_length, cable_length=cable_length,
                                 path=path, warm_start=warm_start, **solver_options)

    def plan_inextensible(self, start, target, num_steps, guide='linear', w_smooth=1.0,
                          w_guide=0.1, segment_length=None, cable_length=None,
                          warm_start=None, time_limit=None, tolerance=SEGMENT_TOLERANCE,
                          max_iterations=MAX_ITERATIONS, keep_last=False, step_backend=None,
                          **solver_options):
        """
        Plan with SCOPE, then refine until every segment is L / (N - 1); see :func:`plan`.

        ``max_iterations`` bounds the refinement; with ``keep_last`` a refinement that stops
        short of ``tolerance`` (its cap or its time limit) still returns its last iterate, its
        status NOT_CONVERGED or TIME_LIMIT: a plan that guides another need not be exact.
        ``step_backend`` (a :class:`~scope_ros.core.inextensible.StepBackend`) chooses how its
        steps are solved; by default the band where it fits.
        """
        began = time.perf_counter()
        start = np.asarray(start, dtype=float)
        target = np.asarray(target, dtype=float)
        guide = _guide(guide, start, target, num_steps)
        first = self.plan(start, target, num_steps, guide, w_smooth, w_guide, segment_length,
                          cable_length, warm_start, time_limit, **solver_options)
        if not first.success:
            return first
        N, d = first.trajectory.shape[1:]
        key = ((N, num_steps, d), float(w_smooth), float(w_guide),
               step_backend or StepBackend.for_size(N, num_steps))
        with self._lock:
            refinement = self._refinements.pop(key, None)
            if refinement is None:
                refinement = InextensibleProblem(*key)
                # Each keeps its H^-1 blocks and, once used, the tension step's factor (0.1-0.5
                # GB at N x T = 200 x 200): the least recently used go first.
                while len(self._refinements) >= REFINEMENT_CACHE:
                    self._refinements.pop(next(iter(self._refinements)))
            self._refinements[key] = refinement
            rest = first.cable_length / (N - 1)
            deadline = None if time_limit is None else began + float(time_limit)

            def failed(status, reason, trajectory=None):
                return dataclasses.replace(
                    failure(status, reason, first.cable_length, first.segment_length,
                            time.perf_counter() - began, f'{first.solve_path}+inextensible'),
                    trajectory=trajectory)
            try:
                refined = refinement.refine(first.trajectory, guide, rest, tolerance,
                                            max_iterations, deadline=deadline)
            except (np.linalg.LinAlgError, ValueError, RuntimeError) as error:
                return failed(Status.SOLVER_ERROR, f'the inextensible refinement failed: {error}')
        worst = float(np.abs(shapes.segment_lengths(refined.trajectory[1:-1]) - rest).max())
        if deadline is not None and not refined.converged and time.perf_counter() > deadline:
            return failed(Status.TIME_LIMIT, 'a solver limit, time_limit, was hit in the '
                          f'inextensible refinement after {refined.iterations} iterations',
                          refined.trajectory if keep_last else None)
        if refined.converged:
            status, reason = Status.CONVERGED, (
                f'every segment within {tolerance:.0e} m of its rest length')
        else:
            status, reason = Status.NOT_CONVERGED, (
                f'a segment is {worst:.2e} m from l_s after {refined.iterations} iterations')
        return PlanResult(trajectory=(refined.trajectory if refined.converged or keep_last
                                      else None),
                          status=status, reason=reason, solve_time=time.perf_counter() - began,
                          cable_length=first.cable_length,
                          segment_length=first.segment_length,
                          solve_path=f'{first.solve_path}+inextensible({refined.iterations})',
                          compiled=first.compiled, iterations=refined.iterations,
                          # Start and target stay hard: a kept last iterate ends on it too.
                          final_error=(0.0 if refined.converged or keep_last
                                       else float('nan')))


_DEFAULT = Planner()


def plan(start, target, num_steps, guide='linear', w_smooth=1.0, w_guide=0.1,
         segment_length=None, cable_length=None, warm_start=None, time_limit=None,
         path='auto', **solver_options):
    """
    Plan T shapes from ``start`` to ``target`` with SCOPE (docs/method.md, section 1).

    Parameters
    ----------
    start : array_like, shape (N, d)
        The cable's shape now (the hard first shape).
    target : array_like, shape (N, d)
        The shape wanted (the hard last shape).
    num_steps : int
        T, shapes in the plan, start and target included (at least 3).
    guide : {'linear', 'angle'} or array_like, shape (T, N, d)
        The guide trajectory, by name (:data:`scope_ros.core.guides.GUIDES`) or given.
    w_smooth : float
        w1, weight of the smoothness S (> 0).
    w_guide : float
        w2, weight of the guide term M (>= 0).
    segment_length : float, optional
        l0; the cable's segment length widened to the longest segment of start and target by
        default (docs/method.md, section 2).
    cable_length : float, optional
        L, what length errors are measured against; the start's length by default.
    warm_start : PlanResult, optional
        A previous certified plan of the same size (N, T, d): the active-set Newton starts from
        its binding cones and multipliers (the node passes its last plan on replans); a plan
        of another size is ignored.
    time_limit : float, optional
        Seconds the solve may take (Clarabel's own limit; the package's Newton and
        interior-point methods check it between iterations); hitting it is a failure
        (``Status.TIME_LIMIT``).
    path : str
        One of :data:`scope_ros.core.problem.SOLVE_PATHS` (``'auto'``: the exact shortcuts,
        then the conic problem).
    **solver_options
        Passed to Clarabel (e.g. ``max_iter``).

    Returns
    -------
    PlanResult
        ``trajectory`` (T, N, d) or None; ``status`` a :class:`Status`; ``reason``;
        ``success``; ``solve_time``; ``solve_path``; ``gap``.

    """
    return _DEFAULT.plan(start, target, num_steps, guide, w_smooth, w_guide, segment_length,
                         cable_length, warm_start, time_limit, path, **solver_options)


def plan_inextensible(start, target, num_steps, guide='linear', w_smooth=1.0, w_guide=0.1,
                      segment_length=None, cable_length=None, warm_start=None, time_limit=None,
                      tolerance=SEGMENT_TOLERANCE, **solver_options):
    """
    Plan with SCOPE, then refine until every segment is at its rest length L / (N - 1).

    Takes :func:`plan`'s arguments, and ``tolerance`` (m): the largest difference of any
    segment from its rest length at convergence (docs/method.md, section 7). Succeeds with
    ``Status.CONVERGED``; ``Status.NOT_CONVERGED`` when the iteration cap is reached first.

    """
    return _DEFAULT.plan_inextensible(start, target, num_steps, guide, w_smooth, w_guide,
                                      segment_length, cable_length, warm_start, time_limit,
                                      tolerance, **solver_options)
