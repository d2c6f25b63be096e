"""
The energy-based baseline in space, under gravity: the paper's method with the hanging rod.

The baseline (:mod:`scope_ros.baseline.energy_method`) drives a rod through intermediate
profiles by alternating a control step on the four end nodes (within a box, pulled towards the
profile's) and a relaxation of the others to least energy. Here the rod is the hanging rod of
:mod:`scope_ros.rod.hanging` at the cable's own N nodes (bending, stretch and gravity: the kind of
model an energy-based 3D planner such as DLO_planning_2's uses, without its twist), and the
profiles turn every segment's direction from its start to its target direction along the great
circle between them (the planar profiles' angle interpolation in space), rebuilt at the rest
length from the node that moves most. Its shapes are the rod's equilibria under the end nodes'
poses, so a robot holding those ends runs them.
"""

import numpy as np
from scipy.optimize import minimize

from scope_ros.baseline.energy_method import (chain, control_step, control_weights, drive,
                                              MAX_ITERATIONS, STEP_BOUND, STOP_MEAN_ERROR)
from scope_ros.core import shapes
from scope_ros.core.poses import slerp_vectors
from scope_ros.rod.hanging import HangingRod


def profiles(start, target, rest_length):
    """
    Return the intermediate profiles from start to target in space, (n0 + 1, N, 3).

    The node k that moves most moves in ``n0 = floor(|dk| / (0.2 l_s))`` equal steps; every
    segment's direction turns from its start to its target direction along the great circle in
    the same steps; each profile is rebuilt from node k outwards with segments of length l_s.
    The target is last.
    """
    start = np.asarray(start, dtype=float)
    target = np.asarray(target, dtype=float)
    moves = np.linalg.norm(target - start, axis=1)
    k = int(np.argmax(moves))
    count = int(np.floor(moves[k] / (0.2 * rest_length)))
    unit_s = shapes.segments(start) / shapes.segment_lengths(start)[:, None]
    unit_t = shapes.segments(target) / shapes.segment_lengths(target)[:, None]
    out = []
    for j in range(1, count + 1):
        s = j / count
        unit = rest_length * slerp_vectors(unit_s, unit_t, s)
        out.append(chain(k, start[k] + s * (target[k] - start[k]), unit))
    out.append(target)
    return np.array(out)


def solve(start, target, bend_stiffness, linear_density, gravity=None, stretch_stiffness=None,
          max_iterations=MAX_ITERATIONS, tolerance=STOP_MEAN_ERROR, step_bound=STEP_BOUND,
          time_limit=None):
    """
    Drive the hanging rod from ``start`` to ``target`` (N, 3) through the profiles.

    Parameters as :func:`scope_ros.baseline.energy_method.solve`'s, and the cable's EI (N m^2),
    mass per length (kg/m), gravity (m/s^2, down z by default) and EA (N, the hanging rod's by
    default). Returns an :class:`~scope_ros.baseline.energy_method.EnergyResult`.
    """
    start = np.array(start, dtype=float)
    target = np.array(target, dtype=float)
    if start.shape != target.shape or start.ndim != 2 or start.shape[1] != 3:
        raise ValueError(f'the energy baseline in space takes start {start.shape} and target '
                         f'{target.shape} both (N, 3)')
    N = len(start)
    cable_length = float(shapes.length(start))
    options = {'bend_stiffness': bend_stiffness, 'linear_density': linear_density}
    if gravity is not None:
        options['gravity'] = gravity
    if stretch_stiffness is not None:
        options['stretch_stiffness'] = stretch_stiffness
    rod = HangingRod(N, cable_length, 1, **options)
    weights = control_weights(N)[[0, 1, N - 2, N - 1]][:, None]
    controlled = np.array([0, 1, N - 2, N - 1])
    free = np.arange(2, N - 2)

    def iteration(state, profile):
        state = control_step(state, profile, lambda shape: _energy(rod, shape), weights,
                             controlled, step_bound)
        return _relax(state, rod, free)

    return drive(start, target, profiles(start, target, rod.rest), iteration, tolerance,
                 max_iterations, time_limit, cable_length)


def plan(start, target, num_steps, bend_stiffness, linear_density, **options):
    """Plan T shapes in space with the baseline; return a :class:`scope_ros.core.PlanResult`."""
    return solve(start, target, bend_stiffness, linear_density,
                 **options).to_plan_result(num_steps)


def _energy(rod, shape):
    gradient = np.empty_like(shape)
    value = rod.kernel.terms(np.ascontiguousarray(shape), rod.rest, *rod.physics, gradient,
                             np.empty((len(shape), 3, 3, 3)))
    return value, gradient


def _relax(state, rod, free):
    """Let the free nodes settle to least energy under gravity, the others fixed."""
    def objective(x):
        shape = state.copy()
        shape[free] = x.reshape(-1, 3)
        value, gradient = _energy(rod, shape)
        return value, gradient[free].ravel()

    result = minimize(objective, state[free].ravel(), jac=True, method='L-BFGS-B')
    shape = state.copy()
    shape[free] = result.x.reshape(-1, 3)
    return shape
