"""
How a plan moves the grippers: path lengths, steps, reversals, velocities.

A plan is run by a robot: its gripper poses, not only its shapes, must be smooth. The measures
here are those a robot cares about (docs/planning-methods.md): how far each gripper travels,
its largest step against its typical one, and how often its position or its yaw turns back.
"""

import dataclasses

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.poses import end_directions, GripperPoses

REVERSAL_POSITION = 5e-4
"""A position reversal counts when the gripper comes back by more than this (m)."""

REVERSAL_YAW = np.deg2rad(0.5)
"""A yaw reversal counts when the yaw turns back by more than this (rad)."""

STILL_STEP = 1e-4
"""A gripper none of whose steps is this long (m) holds still: its steps' ratio is 1, not the
ratio of its rounding errors."""

YAW_LENGTH = 0.25
"""A turn weighs as a move of this many cable lengths per radian, in a step's size (a quarter:
the end of a gripper's end segment and the cable's middle move about that far)."""


@dataclasses.dataclass(frozen=True)
class GripperMotion:
    """
    One gripper's motion over a plan.

    Its position, and its yaw (in the plane) or the direction of the end it clamps (in space).

    Attributes
    ----------
    path_length : float
        Distance travelled (m), step by step.
    turn : float
        Yaw turned (rad), step by step, in absolute value; in space, the angles between the
        clamped directions of consecutive steps.
    largest_step, median_step : float
        The largest and the median step (m, a turn counted as YAW_LENGTH cable lengths per
        radian).
    position_reversals, yaw_reversals : int
        How often the position's direction of travel, or the yaw's sense of turning (in space:
        the clamped direction's way on the unit sphere), turns back by more than
        REVERSAL_POSITION or REVERSAL_YAW.

    """

    path_length: float
    turn: float
    largest_step: float
    median_step: float
    position_reversals: int
    yaw_reversals: int

    @property
    def step_ratio(self):
        """Return the largest step over the median one (1 for a motion at constant speed)."""
        if self.largest_step < STILL_STEP:
            return 1.0
        return self.largest_step / self.median_step if self.median_step > 0.0 else np.inf


def _reversals(values, threshold):
    """
    Count how often a sequence (T,) turns back by more than ``threshold`` (with hysteresis).

    A turn back counts once the sequence has come back from its last extreme by more than
    the threshold: noise below it is not a reversal.
    """
    count, direction, low, high = 0, 0, values[0], values[0]
    for value in values[1:]:
        low, high = min(low, value), max(high, value)
        if direction == 0:
            direction = 1 if value - low > threshold else -1 if high - value > threshold else 0
            low = high = value if direction else low
        elif direction > 0 and high - value > threshold:
            count, direction, low, high = count + 1, -1, value, value
        elif direction < 0 and value - low > threshold:
            count, direction, low, high = count + 1, 1, value, value
    return count


def _path_reversals(points, threshold):
    """
    Count how often a path (T, d) turns back: moves of at least ``threshold`` at over 90 deg.

    Steps are summed until they make a move of the threshold's length, so that noise below it
    does not count; a reversal is a move against the one before it.
    """
    moves, pending = [], np.zeros(points.shape[1])
    for step in np.diff(points, axis=0):
        pending = pending + step
        if np.linalg.norm(pending) > threshold:
            moves.append(pending)
            pending = np.zeros(points.shape[1])
    return int(sum(float(a @ b) < 0.0 for a, b in zip(moves, moves[1:])))


def gripper_motions(trajectory, cable_length=None):
    """
    Return the two grippers' :class:`GripperMotion` of a plan (T, N, 2) or (T, N, 3).

    The left gripper holds node 0 along p[1] - p[0], the right one node N-1 along
    p[N-1] - p[N-2]. A turn weighs against a move in a step's size as YAW_LENGTH times
    ``cable_length`` (m; the first shape's length by default) per radian. In the plane a turn
    is the yaw's change, and turning back is the yaw's reversal; in space it is the angle
    between the clamped directions, and turning back is the direction's path on the unit
    sphere turning back (a direction's small move is as long as its angle).
    """
    trajectory = np.asarray(trajectory, dtype=float)
    positions = GripperPoses.of(trajectory).positions
    planar = trajectory.shape[-1] == 2
    directions = end_directions(trajectory)
    if cable_length is None:
        cable_length = float(shapes.length(trajectory[0]))
    yaw_length = YAW_LENGTH * cable_length
    out = []
    for j in range(2):
        path = positions[:, j]
        moves = np.linalg.norm(np.diff(path, axis=0), axis=1)
        if planar:
            yaw = np.unwrap(np.arctan2(directions[:, j, 1], directions[:, j, 0]))
            turns = np.abs(np.diff(yaw))
            turned_back = _reversals(yaw, REVERSAL_YAW)
        else:
            d = directions[:, j]
            turns = np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=-1), -1.0, 1.0))
            turned_back = _path_reversals(d, REVERSAL_YAW)
        steps = np.hypot(moves, yaw_length * turns)
        out.append(GripperMotion(
            path_length=float(moves.sum()), turn=float(turns.sum()),
            largest_step=float(steps.max()), median_step=float(np.median(steps)),
            position_reversals=_path_reversals(path, REVERSAL_POSITION),
            yaw_reversals=turned_back))
    return tuple(out)


def gripper_velocities(trajectory, step_duration):
    """
    Return the grippers' velocities at each step, consistent with their poses: (T, 2, 6).

    Linear (m/s) then angular (rad/s) velocity of each gripper, in 3D coordinates, by central
    differences inside the plan and one-sided ones at its two ends. The angular velocity is
    d x dd/dt for the unit direction d of the end segment the gripper holds (its x axis): in
    the plane, the yaw rate about z.
    """
    trajectory = np.asarray(trajectory, dtype=float)
    positions = GripperPoses.of(trajectory).positions
    directions = end_directions(trajectory)
    pad = 3 - positions.shape[-1]
    positions = np.pad(positions, [(0, 0), (0, 0), (0, pad)])
    directions = np.pad(directions, [(0, 0), (0, 0), (0, pad)])
    linear = np.gradient(positions, step_duration, axis=0)
    angular = np.cross(directions, np.gradient(directions, step_duration, axis=0))
    return np.concatenate([linear, angular], axis=-1)


def largest_stretch(trajectory, cable_length):
    """Return how much longer than the cable the longest planned shape is (m; <= 0: none)."""
    return float(np.max(shapes.length(np.asarray(trajectory, dtype=float))) - cable_length)
