"""
The mock gripper's simulation: two grippers following waypoints at a bounded speed, a cable.

Waypoints are matched to the planned step they belong to by their stamp (the planner stamps
waypoint k with ``plan stamp + time_from_start[k]``), so the cable's progress along the plan is
known even when the grippers do not move between two steps. Nothing here imports ROS.
"""

import collections
import dataclasses

import numpy as np
from scope_ros.core.poses import GripperPoses, slerp
from scope_ros.core.shapes import shape_at
from scope_ros.rod.clamped import EquilibriumError
from scope_ros.sim.cables import CABLE_MODELS

SIDES = ('left_gripper', 'right_gripper')


@dataclasses.dataclass
class _Gripper:
    """Where one gripper is: its position (d,) and orientation (a quaternion x, y, z, w)."""

    position: np.ndarray
    quaternion: np.ndarray


class _Target:
    """A gripper's current waypoint: where it moves from and to, and the steps they are at."""

    def __init__(self, origin, position, quaternion, step, origin_progress):
        self.origin = _Gripper(origin.position.copy(), origin.quaternion.copy())
        self.position = np.array(position, dtype=float)
        self.quaternion = np.array(quaternion, dtype=float)
        self.step = step
        self.origin_progress = origin_progress
        self.distance = float(np.linalg.norm(self.position - self.origin.position))


class MockGripper:
    """
    Two grippers holding a cable's ends, following streamed waypoints.

    Parameters
    ----------
    shape : array_like, shape (N, d)
        The cable's initial shape.
    max_speed : float
        Largest speed (m/s) of each gripper.
    cable_model : str
        A name in :data:`scope_ros.sim.cables.CABLE_MODELS`.
    workspace : array_like, shape (d, 2), optional
        Lower and upper bound of each coordinate the grippers can reach (m); unbounded if None.
    shape_noise : float
        Standard deviation (m) of the tracker's noise on each published coordinate
        (:meth:`observed`); 0 for none.
    seed : int, optional
        The noise's seed (None: fresh entropy).
    **model_options
        Passed to the cable model (e.g. the elastic rod's stiffnesses).

    Attributes
    ----------
    warnings : list of str
        What the simulation had to clamp since the caller last emptied the list.

    """

    def __init__(self, shape, max_speed, cable_model='ideal', workspace=None, shape_noise=0.0,
                 seed=None, **model_options):
        if cable_model not in CABLE_MODELS:
            raise ValueError(f'unknown cable_model {cable_model!r}; known: '
                             f'{", ".join(CABLE_MODELS)}')
        if max_speed <= 0.0:
            raise ValueError(f'max_speed must be positive, got {max_speed}')
        shape = np.array(shape, dtype=float)
        self.model = CABLE_MODELS[cable_model](shape, **model_options)
        self.max_speed = float(max_speed)
        held = GripperPoses.of(shape)
        self.grippers = {side: _Gripper(held.positions[j].copy(), held.quaternions[j].copy())
                         for j, side in enumerate(SIDES)}
        self.trajectory = None
        self.progress = 0.0
        self._plan_stamp = None
        self._due = None
        self._pending = {side: collections.deque() for side in SIDES}
        self._targets = dict.fromkeys(SIDES)
        self.workspace = None if workspace is None else np.asarray(workspace, dtype=float)
        if shape_noise < 0.0:
            raise ValueError(f'shape_noise must not be negative, got {shape_noise}')
        self.shape_noise = float(shape_noise)
        self._rng = np.random.default_rng(seed)
        self.warnings = []

    @property
    def shape(self):
        """Return the cable's current shape, an (N, d) array."""
        return self.model.shape

    @property
    def poses(self):
        """Return where the grippers are now (GripperPoses, left then right)."""
        return GripperPoses(np.stack([self.grippers[side].position for side in SIDES]),
                            np.stack([self.grippers[side].quaternion for side in SIDES]))

    def observed(self):
        """Return the shape as a tracker reports it: with its noise (``shape_noise``)."""
        shape = self.model.shape
        if self.shape_noise > 0.0:
            shape = shape + self._rng.normal(0.0, self.shape_noise, shape.shape)
        return shape

    def set_plan(self, trajectory, stamp_ns, times_from_start):
        """Follow a new plan (T, N, d) stamped stamp_ns; step t is due times_from_start[t] s on."""
        trajectory = np.asarray(trajectory, dtype=float)
        if trajectory.shape[1:] != self.shape.shape:
            raise ValueError(f'plan of shapes {trajectory.shape[1:]} does not match the cable '
                             f'{self.shape.shape}')
        self.trajectory = trajectory
        self._plan_stamp = int(stamp_ns)
        self._due = int(stamp_ns) + np.round(np.asarray(times_from_start) * 1e9).astype(np.int64)
        self.progress = 0.0
        self._targets = dict.fromkeys(SIDES)

    def add_waypoint(self, side, position, quaternion, stamp_ns):
        """Queue a waypoint (position, quaternion x, y, z, w) for one gripper, stamped."""
        self._pending[side].append((np.array(position, dtype=float),
                                    np.array(quaternion, dtype=float), int(stamp_ns)))

    def _step_of(self, stamp_ns):
        """Return the step a waypoint stamp is due at: -1 for an older plan, None if unknown."""
        if self._plan_stamp is None:
            return None
        if stamp_ns < self._plan_stamp:
            return -1
        k = int(np.argmin(np.abs(self._due - stamp_ns)))
        tolerance = 0.5 * (np.min(np.diff(self._due)) if len(self._due) > 1 else 1)
        if stamp_ns > int(self._due[-1]) + tolerance:
            # After the plan's last step: a correction of its final poses (shape servoing).
            return len(self._due) - 1
        return k if abs(int(self._due[k]) - stamp_ns) <= tolerance else None

    def _take_waypoints(self, side):
        queue = self._pending[side]
        newest = None
        while queue:
            step = self._step_of(queue[0][2])
            if step is None:
                break           # for a plan not received yet: keep it
            position, quaternion, _ = queue.popleft()
            if step >= 0:
                newest = (position, quaternion, step)
        if newest is None:
            return
        position, quaternion, step = newest
        if self.workspace is not None:
            clamped = np.clip(position, self.workspace[:, 0], self.workspace[:, 1])
            if not np.array_equal(clamped, position):
                self.warnings.append(
                    f'{side} waypoint {step} at {np.round(position, 4).tolist()} is outside '
                    f'the workspace: clamped to {np.round(clamped, 4).tolist()}')
                position = clamped
        previous = self._targets[side]
        if previous is not None and step > previous.step:
            interval = (self._due[step] - self._due[previous.step]) * 1e-9
            speed = np.linalg.norm(position - previous.position) / interval
            if speed > self.max_speed * (1.0 + 1e-9):
                self.warnings.append(
                    f'{side} waypoint {step} needs {speed:.3f} m/s, beyond max_speed '
                    f'{self.max_speed:.3f} m/s: the gripper follows at max_speed')
        self._targets[side] = _Target(self.grippers[side], position, quaternion, step,
                                      self.progress)

    def advance(self, dt):
        """Move the grippers for ``dt`` seconds and update the cable; return its shape (N, d)."""
        reach = self.max_speed * float(dt)
        side_progress = []
        for side in SIDES:
            self._take_waypoints(side)
            target = self._targets[side]
            if target is None:
                side_progress.append(self.progress)
                continue
            gripper = self.grippers[side]
            offset = target.position - gripper.position
            remaining = float(np.linalg.norm(offset))
            if remaining <= reach:
                gripper.position = target.position.copy()
                remaining = 0.0
            else:
                gripper.position = gripper.position + offset * (reach / remaining)
                remaining -= reach
            done = 1.0 if target.distance <= 1e-12 else 1.0 - remaining / target.distance
            # The gripper turns as it moves, the short way round, at the same fraction.
            gripper.quaternion = (target.quaternion.copy() if done >= 1.0 else
                                  slerp(target.origin.quaternion, target.quaternion, done))
            side_progress.append(
                target.origin_progress + (target.step - target.origin_progress) * done)
        planned = None
        if self.trajectory is not None:
            self.progress = max(self.progress, min(side_progress))
            planned = shape_at(self.trajectory, self.progress)
        try:
            return self.model.update(self.poses, planned, dt)
        except EquilibriumError as error:
            # The grippers moved on; the cable keeps its last shape until it can follow.
            self.warnings.append(f'the cable model found no equilibrium: {error}')
            return self.model.shape
