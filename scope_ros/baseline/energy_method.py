"""
The energy-based baseline (Almaghout et al.), as its published code does it.

A planar rod of N nodes with stretching and bending energy is driven through intermediate
profiles (segment angles turned from start to target) by alternating a control step on the four
end nodes and a relaxation of the interior nodes, until it is within 5 mm (mean node distance)
of each profile in turn (docs/method.md, section 9).

scipy's L-BFGS-B with analytic gradients does both steps: the control step has only box
constraints (each coordinate within 0.02 m of where it is), which L-BFGS-B handles natively, as
fmincon's SQP does in the original; the relaxation is unconstrained and smooth, where a
quasi-Newton method is what fminunc uses.
"""

import dataclasses
import time

import numpy as np
from scipy.optimize import minimize

from scope_ros.core import shapes
from scope_ros.core.guides import wrap_angle
from scope_ros.core.result import PlanResult, Status
from scope_ros.rod.energy import RodModel
from scope_ros.rod.equilibrium import relax

STEP_BOUND = 0.02
"""Largest move (m) of each controlled coordinate per control step."""

STOP_MEAN_ERROR = 5e-3
"""Stopping rule (m): mean node distance to the profile."""

MAX_ITERATIONS = 20
"""Iterations per profile at the most."""


def profiles(start, target, rest_length):
    """
    Return the baseline's intermediate profiles from start to target, shape (n0 + 1, N, 2).

    The node k with the largest |y| difference between start and target moves in
    ``n0 = |floor(dy / (0.2 l_s))|`` equal steps; every segment angle turns from its start
    value to its target value (the difference wrapped into (-pi, pi]) in the same steps; each
    profile is rebuilt from node k outwards with segments of length l_s. The target is last.

    Parameters
    ----------
    start : numpy.ndarray, shape (N, 2)
        The rod's shape at first.
    target : numpy.ndarray, shape (N, 2)
        The shape to reach.
    rest_length : float
        l_s (m).

    """
    start = np.asarray(start, dtype=float)
    target = np.asarray(target, dtype=float)
    k = int(np.argmax(np.abs(start[:, 1] - target[:, 1])))
    dy = target[k, 1] - start[k, 1]
    count = int(abs(np.floor(dy / (0.2 * rest_length))))
    seg_s, seg_t = shapes.segments(start), shapes.segments(target)
    angle_s = np.arctan2(seg_s[:, 1], seg_s[:, 0])
    turn = wrap_angle(np.arctan2(seg_t[:, 1], seg_t[:, 0]) - angle_s)
    out = []
    for j in range(1, count + 1):
        s = j / count
        unit = rest_length * np.column_stack([np.cos(angle_s + s * turn),
                                              np.sin(angle_s + s * turn)])
        out.append(chain(k, start[k] + s * (target[k] - start[k]), unit))
    out.append(target)
    return np.array(out)


def chain(k, position, links):
    """Return the shape (N, d) whose node k is at ``position`` and segment i is ``links[i]``."""
    shape = np.empty((len(links) + 1, len(position)))
    shape[k] = position
    for i in range(k + 1, len(shape)):
        shape[i] = shape[i - 1] + links[i - 1]
    for i in range(k - 1, -1, -1):
        shape[i] = shape[i + 1] - links[i]
    return shape


def control_weights(num_points):
    """Return Qa's diagonal (N,): 1.5e6 at the two ends, rising by 5 per node to the middle."""
    i = np.arange(num_points)
    return 1.5e6 + 5.0 * np.minimum(i, num_points - 1 - i)


@dataclasses.dataclass
class EnergyResult:
    """
    The outcome of the energy-based method.

    Attributes
    ----------
    states : numpy.ndarray, shape (K, N, 2)
        The start and the rod's shape after each profile (the method's shape trajectory).
    visited : numpy.ndarray, shape (V, N, 2)
        Every shape the rod took, one per iteration.
    target : numpy.ndarray, shape (N, 2)
    solve_time : float
        Wall time (s) of the whole loop.
    iterations : int
        Control + relaxation iterations in all.
    converged : bool
        Whether the stopping rule held on the last profile (the target).
    cable_length : float
        L (m) for the length errors.
    timed_out : bool
        Whether the time limit ended it before the target.

    """

    states: np.ndarray
    visited: np.ndarray
    target: np.ndarray
    solve_time: float
    iterations: int
    converged: bool
    cable_length: float
    timed_out: bool = False

    @property
    def status(self):
        """Return ``Status.CONVERGED``, ``Status.TIME_LIMIT`` or ``Status.NOT_CONVERGED``."""
        if self.timed_out:
            return Status.TIME_LIMIT
        return Status.CONVERGED if self.converged else Status.NOT_CONVERGED

    @property
    def reason(self):
        """Return the status in words."""
        if self.timed_out:
            return f'the time limit was hit after {self.iterations} iterations'
        if self.converged:
            return f'within {STOP_MEAN_ERROR * 1e3:.0f} mm (mean) of the target'
        return (f'mean error above {STOP_MEAN_ERROR * 1e3:.0f} mm after {MAX_ITERATIONS} '
                'iterations on the target')

    @property
    def max_length_error(self):
        """Return the largest length error over every shape visited (m)."""
        return float(shapes.length_error(self.visited, self.cable_length).max())

    @property
    def final_error(self):
        """Return the (mean, max) node distance from the final shape to the target (m)."""
        return shapes.shape_error(self.states[-1], self.target)

    def to_plan_result(self, num_steps):
        """Return a :class:`scope_ros.core.PlanResult` of T shapes, as the planner publishes."""
        return PlanResult(trajectory=self.trajectory(num_steps) if self.converged else None,
                          status=self.status, reason=self.reason, solve_time=self.solve_time,
                          cable_length=self.cable_length,
                          segment_length=self.cable_length / (self.target.shape[0] - 1),
                          solve_path='energy', iterations=self.iterations,
                          final_error=self.final_error.mean)

    def trajectory(self, num_steps):
        """Return the state sequence resampled to T shapes, (T, N, 2), to compare with SCOPE."""
        last = len(self.states) - 1
        return np.array([shapes.shape_at(self.states, s * last)
                         for s in np.linspace(0.0, 1.0, num_steps)])


def plan(start, target, num_steps, **options):
    """
    Plan T shapes with the energy-based method; return a :class:`scope_ros.core.PlanResult`.

    The rod's states after each profile, resampled to ``num_steps`` shapes. ``options`` are
    :func:`solve`'s; ``Status.NOT_CONVERGED`` when the stopping rule fails on the target.
    """
    return solve(start, target, **options).to_plan_result(num_steps)


def solve(start, target, rest_length=None, model=None, max_iterations=MAX_ITERATIONS,
          tolerance=STOP_MEAN_ERROR, step_bound=STEP_BOUND, time_limit=None):
    """
    Drive the rod from ``start`` to ``target`` through the baseline's profiles.

    Parameters
    ----------
    start : array_like, shape (N, 2)
        The rod's shape at first.
    target : array_like, shape (N, 2)
        The shape to reach.
    rest_length : float, optional
        l_s (m); the start's length / (N - 1) by default.
    model : RodModel, optional
        The published model for ``rest_length`` by default.
    max_iterations : int
        Iterations per profile at the most.
    tolerance : float
        Stopping rule (m) on the mean node distance to each profile.
    step_bound : float
        Largest move (m) per controlled coordinate per iteration.
    time_limit : float, optional
        Seconds it may take; checked between iterations (an iteration is not interrupted).

    Returns
    -------
    EnergyResult

    """
    start = np.array(start, dtype=float)
    target = np.array(target, dtype=float)
    if start.shape != target.shape or start.ndim != 2 or start.shape[1] != 2:
        raise ValueError(f'the energy-based method is planar: start {start.shape} and target '
                         f'{target.shape} must both be (N, 2)')
    N = len(start)
    if N < 5:
        raise ValueError(f'the energy-based method needs at least 5 nodes, got {N}')
    cable_length = float(shapes.length(start))
    if rest_length is None:
        rest_length = cable_length / (N - 1)
    model = model or RodModel.published(rest_length)
    weights = control_weights(N)
    controlled = np.array([0, 1, N - 2, N - 1])
    free = np.arange(2, N - 2)

    def iteration(state, profile):
        state = control_step(state, profile, model.energy, weights[controlled][:, None],
                             controlled, step_bound)
        return relax(state, model, free)

    return drive(start, target, profiles(start, target, rest_length), iteration, tolerance,
                 max_iterations, time_limit, cable_length)


def drive(start, target, profile_shapes, iteration, tolerance, max_iterations, time_limit,
          cable_length):
    """
    Drive the rod from ``start`` through ``profile_shapes``; return its EnergyResult.

    Per profile, ``iteration(state, profile) -> state`` (a control step, then a relaxation)
    until the mean node distance to it is below ``tolerance`` or ``max_iterations`` are done;
    the time limit is checked between iterations. The plane and space share it.
    """
    began = time.perf_counter()
    deadline = None if time_limit is None else began + float(time_limit)
    state = start.copy()
    states, visited = [start.copy()], [start.copy()]
    iterations = 0
    met = timed_out = False
    for profile in profile_shapes:
        met = shapes.shape_error(state, profile).mean < tolerance
        for _ in range(max_iterations):
            timed_out = deadline is not None and time.perf_counter() > deadline
            if met or timed_out:
                break
            state = iteration(state, profile)
            visited.append(state.copy())
            iterations += 1
            met = shapes.shape_error(state, profile).mean < tolerance
        states.append(state.copy())
        if timed_out:
            break
    return EnergyResult(states=np.array(states), visited=np.array(visited), target=target,
                        solve_time=time.perf_counter() - began, iterations=iterations,
                        converged=bool(met) and not timed_out, cable_length=cable_length,
                        timed_out=timed_out)


def control_step(state, profile, energy, weights, controlled, step_bound):
    """
    Move the controlled nodes: min Lp' Qa Lp + energy, each coordinate boxed.

    ``energy(shape) -> (value, gradient)``; ``weights`` (4, 1) the controlled nodes' Qa.
    """
    d = state.shape[1]
    x0 = state[controlled].ravel()

    def objective(x):
        shape = state.copy()
        shape[controlled] = x.reshape(-1, d)
        value, grad = energy(shape)
        offset = shape[controlled] - profile[controlled]
        return (float(np.sum(weights * offset ** 2)) + value,
                (2.0 * weights * offset + grad[controlled]).ravel())

    bounds = np.column_stack([x0 - step_bound, x0 + step_bound])
    result = minimize(objective, x0, jac=True, method='L-BFGS-B', bounds=bounds)
    shape = state.copy()
    shape[controlled] = result.x.reshape(-1, d)
    return shape
