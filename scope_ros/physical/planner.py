"""
``method: scope_physical``: plans whose every shape is an equilibrium of the elastic rod.

SCOPE (refined to exact segment lengths, angle guide by default) gives the shapes the cable
should pass through. The rod cannot take most of them: a cable held at two poses settles into
the equilibrium those poses and its history allow. So, step by step from the current shape, the
gripper poses are chosen so that the rod's equilibrium (continued from the previous step's, so
the buckling branch is followed) comes as close as it can to SCOPE's shape, with a penalty on
moving the poses (smooth motion); at the last step the poses are chosen to bring the
equilibrium as close as possible to the target, which is generally not a resting shape
(docs/method.md, section 12).

Each step is one Gauss-Newton update of the six pose coordinates, the last a Levenberg-Marquardt
search: an equilibrium is a few banded Newton steps, and its sensitivity to the poses six
banded solves (:class:`scope_ros.rod.clamped.ClampedRod`).
"""

import dataclasses
import time

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.planner import Planner
from scope_ros.core.result import failure, PlanResult, Status
from scope_ros.rod.clamped import ClampedRod, EquilibriumError

REFERENCE_TOLERANCE = 1e-4
"""Segment-length tolerance (m) of the refined SCOPE plan the rod follows: the rod's own
shapes differ from it by millimetres, and the refinement's last digits cost most of its time."""

SMOOTHNESS = 0.05
"""Weight of a pose's move from the previous step against the shape error (per node)."""

YAW_LENGTH = 0.25
"""Metres per radian when a yaw change is weighed against a position change (of L)."""

MAX_LM = (0, 24)
"""Levenberg-Marquardt iterations per step at the most (along the way, at the last step): a
step along the way is its one Gauss-Newton update, which follows the reference closely enough
(a second iteration moved the shapes by about 1 mm, at twice the time)."""

CONTINUATION = 4
"""Increments a pose move is made in when the rod's answer is far from its linear response."""

BRANCH_JUMP = 5e-4
"""A departure (m) from the linear response below which no branch jump is suspected."""

MAX_POSE_STEP = 0.02
"""Largest pose change (m, or yaw times YAW_LENGTH L) one search step may try."""

CLOSE_ENOUGH = 5e-5
"""A step's search stops once its shape is this close (m, root mean square) to what it wants."""

DIRECT_NEWTON = 6
"""Newton steps a move made in one go may take before it is made in increments instead."""

STEP_TOLERANCE = 1e-6
"""Stop a step's search when the poses move less than this (m, or yaw times YAW_LENGTH L)."""

DECREASE_TOLERANCE = (1e-2, 1e-5)
"""... or when an iteration lowers the step's cost by less than this fraction (along the way,
at the last step)."""


class PhysicalPlanner:
    """
    Plans with ``method: scope_physical``; keeps SCOPE's problems and one rod per size.

    Parameters
    ----------
    planner : scope_ros.core.Planner, optional
        SCOPE's planner for the reference shapes (a new one by default).
    subdivisions : int
        Links per cable segment of the planner's rod.
    stretch_stiffness, bend_stiffness : float, optional
        The rod's k_s (N) and k_b (N m^2); the baseline's by default.

    """

    def __init__(self, planner=None, subdivisions=3, stretch_stiffness=None,
                 bend_stiffness=None):
        self.planner = planner or Planner()
        self.subdivisions = int(subdivisions)
        self.stiffness = {name: value for name, value in (
            ('stretch_stiffness', stretch_stiffness), ('bend_stiffness', bend_stiffness))
            if value is not None}

    def rod(self, num_points, cable_length):
        """Return the planner's rod for a cable of N nodes and length L."""
        return ClampedRod(num_points, cable_length, self.subdivisions, **self.stiffness)

    def plan(self, start, target, num_steps, guide='angle', w_smooth=1.0, w_guide=0.1,
             cable_length=None, warm_start=None, time_limit=None, smoothness=SMOOTHNESS):
        """
        Plan T equilibria of the rod from ``start`` (N, 2) towards ``target`` (N, 2).

        Takes :func:`scope_ros.core.plan`'s arguments (the guide and weights of the reference
        SCOPE plan). ``warm_start``, a previous scope_physical plan ending in the same slot
        (a closed-loop replan), is the reference instead: its remaining shapes are what the
        cable should still do, its poses the first guesses. ``time_limit`` bounds the plan.

        Returns
        -------
        PlanResult
            ``Status.CONVERGED``: every step's equilibrium was found; ``final_error`` is the
            mean node distance of the last equilibrium to the target.

        """
        began = time.perf_counter()
        start = np.asarray(start, dtype=float)
        target = np.asarray(target, dtype=float)
        if start.ndim != 2 or start.shape[1] != 2 or target.shape != start.shape:
            raise ValueError(f'scope_physical is planar: start {start.shape} and target '
                             f'{target.shape} must both be (N, 2)')
        if cable_length is None:
            cable_length = float(shapes.length(start))
        seed = _seed(warm_start, num_steps, start.shape)
        if seed is None:
            reference = self.planner.plan_inextensible(
                start, target, num_steps, guide, w_smooth, w_guide, cable_length=cable_length,
                time_limit=time_limit, tolerance=REFERENCE_TOLERANCE)
            if not reference.success:
                return dataclasses.replace(
                    reference, reason=f'the reference SCOPE plan failed: {reference.reason}',
                    solve_time=time.perf_counter() - began, solve_path='scope_physical')
            shapes_wanted, segment_length, compiled = (reference.trajectory,
                                                       reference.segment_length,
                                                       reference.compiled)
        else:
            shapes_wanted, segment_length, compiled = seed[0], cable_length / (
                len(start) - 1), False
        rod = self.rod(len(start), cable_length)
        deadline = None if not time_limit else began + time_limit
        try:
            equilibria = self._follow(rod, start, shapes_wanted, target, smoothness,
                                      None if seed is None else seed[1], deadline)
        except EquilibriumError as error:
            return failure(Status.NOT_CONVERGED, str(error), cable_length, segment_length,
                           time.perf_counter() - began, 'scope_physical')
        if equilibria is None:
            return failure(Status.TIME_LIMIT, f'time_limit {time_limit} s was hit',
                           cable_length, segment_length, time.perf_counter() - began,
                           'scope_physical')
        trajectory = np.array([rod.coarse(e.nodes) for e in equilibria])
        final_error = shapes.shape_error(trajectory[-1], target)[0]
        worst = max(e.force for e in equilibria)
        return PlanResult(
            trajectory=trajectory, status=Status.CONVERGED,
            reason=(f'every step an equilibrium of the rod (largest force on a free node '
                    f'{worst:.1e} N); the last {1e3 * final_error:.2f} mm (mean) from the target'),
            solve_time=time.perf_counter() - began, cable_length=cable_length,
            segment_length=segment_length, solve_path='scope_physical', compiled=compiled,
            final_error=final_error)

    def _follow(self, rod, start, reference, target, smoothness, seed, deadline):
        """Choose each step's poses; return the T equilibria, or None past the deadline."""
        T, N = reference.shape[:2]
        weight = smoothness * N
        scale = np.array([1.0, 1.0, YAW_LENGTH * rod.cable_length] * 2)
        current = rod.equilibrium(rod.refine(start), ClampedRod.poses_of(start))
        sensitivity = rod.sensitivity(current)
        equilibria = [current]
        for t in range(1, T):
            if deadline is not None and time.perf_counter() > deadline:
                return None
            last = t == T - 1
            guess = None if seed is None else seed[t]
            # A replan takes the last plan's poses for the steps along the way (the shapes they
            # give from where the cable is now are its prediction) and chooses the last again.
            iterations = MAX_LM[last] if seed is None or last else 0
            current, sensitivity = self._step(
                rod, current, sensitivity, target if last else reference[t],
                0.0 if last or seed is not None else weight, scale, guess, iterations,
                DECREASE_TOLERANCE[last])
            equilibria.append(current)
        return equilibria

    @staticmethod
    def _step(rod, previous, sensitivity, wanted, weight, scale, guess, iterations, tolerance):
        """
        Choose one step's poses: the equilibrium nearest ``wanted``, the poses moving little.

        Minimises ``|x(q) - wanted|^2 + weight |scale (q - q_prev)|^2`` over the six poses q, x
        the rod's N nodes at its equilibrium continued from the previous step's. The first
        guess is one Gauss-Newton step of its linearisation about the previous equilibrium
        (its sensitivity), or ``guess`` (a previous plan's poses); Levenberg-Marquardt goes on
        from there for at most ``iterations`` iterations.

        Returns
        -------
        tuple
            The step's Equilibrium, and its sensitivity (M, 2, 6).

        """
        s = rod.subdivisions
        previous_poses = previous.poses

        def cost(equilibrium):
            residual = (rod.coarse(equilibrium.nodes) - wanted).ravel()
            move = (equilibrium.poses - previous_poses) * scale
            return float(residual @ residual + weight * (move @ move)), residual, move

        def solve_for(sensitivity, residual, move, damping):
            jacobian = sensitivity[::s].reshape(-1, 6)                  # d nodes / d poses
            normal = jacobian.T @ jacobian + weight * np.diag(scale ** 2)
            gradient = jacobian.T @ residual + weight * scale * move
            step = np.linalg.solve(normal + damping * np.diag(np.diag(normal)), -gradient)
            # Without the motion penalty nothing bounds the step: a trust region, as the
            # linearisation holds for moves of about a segment's length.
            largest = np.abs(step * scale).max()
            if weight > 0.0 or largest <= MAX_POSE_STEP:
                return step
            return step * (MAX_POSE_STEP / largest)

        if guess is None:
            _, residual, move = cost(previous)
            step = solve_for(sensitivity, residual, move, 0.0)
        else:
            step = np.asarray(guess, dtype=float) - previous_poses
            # The same yaws, the short way round from the last step's.
            step[[2, 5]] = np.angle(np.exp(1j * step[[2, 5]]))
        for _ in range(4):
            try:
                current = _move(rod, previous, sensitivity, step)
                break
            except EquilibriumError:
                step = step / 2.0             # too far for the rod to follow at once
        else:
            current = _move(rod, previous, sensitivity, step)
        sensitivity = rod.sensitivity(current)
        value, residual, move = cost(current)
        damping = 1e-3
        for _ in range(iterations):
            improved = False
            while damping < 1e8:
                step = solve_for(sensitivity, residual, move, damping)
                try:
                    trial = _move(rod, current, sensitivity, step)
                except EquilibriumError:
                    damping *= 10.0
                    continue
                trial_value, trial_residual, trial_move = cost(trial)
                if trial_value < value:
                    decrease = (value - trial_value) / value
                    current, sensitivity = trial, rod.sensitivity(trial)
                    value, residual, move = trial_value, trial_residual, trial_move
                    damping = max(damping / 10.0, 1e-9)
                    improved = True
                    break
                damping *= 10.0
            if (not improved or np.abs(step * scale).max() < STEP_TOLERANCE
                    or decrease < tolerance or value <= len(wanted) * CLOSE_ENOUGH ** 2):
                break
        return current, sensitivity


def _move(rod, equilibrium, sensitivity, step, substeps=CONTINUATION):
    """
    Return the equilibrium the rod reaches when its poses move by ``step`` from ``equilibrium``.

    Newton starts from the equilibrium moved to first order with the poses (its sensitivity):
    a step or two from the new equilibrium. Where the answer departs from that first-order
    prediction by more than half the motion (and more than BRANCH_JUMP), the rod may have
    jumped to another branch, which a cable moved continuously would not, and where Newton
    needs more than DIRECT_NEWTON steps it is far from home: then the move is made again in
    ``substeps`` increments, each continued from the last.
    """
    linear = sensitivity @ step
    try:
        # From a good guess Newton converges in a few steps; one that stalls is off its branch.
        direct = rod.equilibrium(equilibrium.nodes + linear, equilibrium.poses + step,
                                 max_iterations=DIRECT_NEWTON)
    except EquilibriumError:
        direct = None
    if direct is not None:
        departure = np.abs(direct.nodes - equilibrium.nodes - linear).max()
        if departure <= max(0.5 * np.abs(linear).max(), BRANCH_JUMP):
            return direct
    current = equilibrium
    for k in range(substeps):
        if k:
            sensitivity = rod.sensitivity(current)
        increment = step / substeps
        current = rod.equilibrium(current.nodes + sensitivity @ increment,
                                  current.poses + increment)
    return current


def _seed(warm_start, num_steps, shape):
    """
    Return a previous plan's last ``num_steps`` shapes and poses, or None if it has none.

    A replan's step 0 is the slot the grippers are heading for; its last step the previous
    plan's last slot, so the steps line up from the end.
    """
    trajectory = getattr(warm_start, 'trajectory', warm_start)
    if trajectory is None:
        return None
    trajectory = np.asarray(trajectory, dtype=float)
    if trajectory.ndim != 3 or trajectory.shape[1:] != shape or len(trajectory) < num_steps:
        return None
    trajectory = trajectory[-num_steps:]
    poses = np.array([ClampedRod.poses_of(step) for step in trajectory])
    return trajectory, poses
