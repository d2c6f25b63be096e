"""
Executability: the planned gripper poses executed open loop on the elastic rod (no ROS).

A plan is executable when a physical cable driven by its two gripper trajectories takes the
planned shapes. Between two planned steps the grippers move linearly (position and yaw), in
``substeps`` quasi-static increments, as the mock gripper moves them.
"""

import dataclasses
import time

import numpy as np

from scope_ros.core import shapes
from scope_ros.sim.cable_model import ElasticRod, GripperPose


@dataclasses.dataclass
class Execution:
    """
    A plan executed open loop on the rod.

    Attributes
    ----------
    executed : numpy.ndarray, shape (T, N, 2)
        The rod's shape at every planned step.
    planned_mean, planned_max : float
        Mean and max node distance (m) between planned and executed shapes over the motion.
    final_mean, final_max : float
        Mean and max node distance (m) from the final executed shape to the target.

    """

    executed: np.ndarray
    planned_mean: float
    planned_max: float
    final_mean: float
    final_max: float


def gripper_path(trajectory, substeps):
    """Yield (left, right) GripperPoses from step 0 to T-1, ``substeps`` per planned step."""
    positions, yaws = shapes.gripper_poses(trajectory)
    for t in range(1, len(trajectory)):
        turn = np.angle(np.exp(1j * (yaws[t] - yaws[t - 1])))
        for s in np.linspace(0.0, 1.0, substeps + 1)[1:]:
            position = (1.0 - s) * positions[t - 1] + s * positions[t]
            yaw = yaws[t - 1] + s * turn
            yield t, (GripperPose(position[0], yaw[0]), GripperPose(position[1], yaw[1]))


def _first_poses(trajectory):
    """Return the grippers' poses (left, right) at a plan's first step."""
    positions, yaws = shapes.gripper_poses(trajectory[:1])
    return (GripperPose(positions[0, 0], yaws[0, 0]), GripperPose(positions[0, 1], yaws[0, 1]))


def execute(trajectory, target=None, substeps=5, subdivisions=3, start=None, **rod_options):
    """
    Execute a plan's gripper poses open loop on an elastic rod starting in the plan's start.

    Parameters
    ----------
    trajectory : numpy.ndarray, shape (T, N, 2)
        The plan.
    target : numpy.ndarray, shape (N, 2), optional
        The shape wanted at the end; the plan's last shape by default.
    substeps : int
        Quasi-static increments per planned step.
    subdivisions : int
        Links per cable segment of the rod (3: the figures this package reports).
    start : numpy.ndarray, shape (N, 2), optional
        The cable's shape before the plan, which sets its length; the plan's first shape by
        default (a physical plan's first shape is already settled, and shorter as a polyline).
    **rod_options
        Passed to :class:`scope_ros.sim.cable_model.ElasticRod` (stiffnesses).

    Returns
    -------
    Execution

    """
    trajectory = np.asarray(trajectory, dtype=float)
    target = trajectory[-1] if target is None else np.asarray(target, dtype=float)
    rod = ElasticRod(trajectory[0] if start is None else start, subdivisions=subdivisions,
                     **rod_options)
    # Held by the grippers at the plan's first poses, the cable settles before it moves.
    executed = [rod.update(*_first_poses(trajectory))]
    for t, (left, right) in gripper_path(trajectory, substeps):
        shape = rod.update(left, right)
        if len(executed) <= t:
            executed.append(shape)
        else:
            executed[t] = shape
    executed = np.array(executed)
    distance = np.linalg.norm(executed - trajectory, axis=-1)
    final_mean, final_max = shapes.shape_error(executed[-1], target)
    return Execution(executed, float(distance.mean()), float(distance.max()), final_mean,
                     final_max)


@dataclasses.dataclass
class ClosedLoop:
    """
    A plan executed on the rod while replanning every step from the rod's measured shape.

    Attributes
    ----------
    executed : numpy.ndarray, shape (T, N, 2)
        The rod's shape at every step.
    final_mean, final_max : float
        Mean and max node distance (m) from the final shape to the target.
    latencies : numpy.ndarray
        Seconds each replan took.

    """

    executed: np.ndarray
    final_mean: float
    final_max: float
    latencies: np.ndarray


def closed_loop(plan, start, target, num_steps, substeps=5, subdivisions=3, **rod_options):
    """
    Execute on an elastic rod, replanning from its shape after every step.

    Parameters
    ----------
    plan : callable
        ``plan(start (N, 2), target (N, 2), num_steps) -> trajectory (num_steps, N, 2)``.
    start : numpy.ndarray, shape (N, 2)
        The rod's initial shape.
    target : numpy.ndarray, shape (N, 2)
        The shape wanted.
    num_steps : int
        T of the first plan; each replan covers the steps that remain.
    substeps : int
        Quasi-static increments per step.
    subdivisions : int
        Links per cable segment of the rod.
    **rod_options
        Passed to :class:`scope_ros.sim.cable_model.ElasticRod`.

    Returns
    -------
    ClosedLoop

    """
    rod = ElasticRod(start, subdivisions=subdivisions, **rod_options)
    trajectory = plan(rod.shape, target, num_steps)
    executed, latencies, k = [rod.shape], [], 0
    for step in range(1, num_steps):
        for _, (left, right) in gripper_path(trajectory[k:k + 2], substeps):
            rod.update(left, right)
        executed.append(rod.shape)
        remaining = num_steps - 1 - step
        if remaining >= 2:
            began = time.perf_counter()
            trajectory = plan(rod.shape, target, remaining + 1)
            latencies.append(time.perf_counter() - began)
            k = 0
        else:
            k += 1
    final_mean, final_max = shapes.shape_error(executed[-1], target)
    return ClosedLoop(np.array(executed), final_mean, final_max, np.array(latencies))
