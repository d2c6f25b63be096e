"""
Executability: a plan's gripper poses executed open loop on a cable model (no ROS).

A plan is executable when a physical cable driven by its two gripper trajectories takes the
planned shapes. One executor for every cable model: the grippers go from one planned step's
poses to the next linearly (turning the short way round) in ``substeps`` increments over
``move_time`` s, then hold still while the cable settles (at most ``settle_time`` s), and the
cable's shape is taken there. The planner's quasi-static rod (ElasticRod) settles in every
update, so its increments are its quasi-static steps; MuJoCo's cable moves in time and is left
to come to rest.
"""

import dataclasses

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.poses import GripperPoses
from scope_ros.sim.cable_model import ElasticRod
from scope_ros.sim.mujoco_cable import MujocoCable


@dataclasses.dataclass
class Execution:
    """
    A plan executed open loop.

    Attributes
    ----------
    executed : numpy.ndarray, shape (T, N, 2)
        The cable's shape at every planned step, once at rest there.
    planned_mean, planned_max : float
        Mean and max node distance (m) between planned and executed shapes over the steps.
    step_means : numpy.ndarray, shape (T,)
        The mean node distance at each step.
    final_mean, final_max : float
        Mean and max node distance (m) from the final executed shape to the target.
    simulated : float
        Simulated seconds (0 for a quasi-static model).
    engine_warnings : int
        A physics engine's warnings on the way (MujocoCable.engine_warnings).

    """

    executed: np.ndarray
    planned_mean: float
    planned_max: float
    step_means: np.ndarray
    final_mean: float
    final_max: float
    simulated: float = 0.0
    engine_warnings: int = 0


def execute(cable, trajectory, target=None, substeps=5, move_time=1.0, settle_time=3.0):
    """
    Execute a plan's gripper poses open loop on ``cable``, a CableModel in its start shape.

    Parameters
    ----------
    cable : scope_ros.sim.cable_model.CableModel
        The cable, as it is before the plan (its length the cable's).
    trajectory : numpy.ndarray, shape (T, N, 2)
        The plan.
    target : numpy.ndarray, shape (N, 2), optional
        The shape wanted at the end; the plan's last shape by default.
    substeps : int
        Increments per step's move.
    move_time, settle_time : float
        Seconds per step's move, and at most to settle after it (models moving in time).

    Returns
    -------
    Execution

    """
    trajectory = np.asarray(trajectory, dtype=float)
    target = trajectory[-1] if target is None else np.asarray(target, dtype=float)
    poses = GripperPoses.of(trajectory)
    held = GripperPoses.of(cable.shape)
    executed = []
    for step in range(len(trajectory)):
        for s in range(1, substeps + 1):
            cable.update(held.interpolate(poses[step], s / substeps), dt=move_time / substeps)
        held = poses[step]
        executed.append(cable.settle(settle_time))
    executed = np.array(executed)
    distance = np.linalg.norm(executed - trajectory, axis=-1)
    final = shapes.shape_error(executed[-1], target)
    return Execution(executed, float(distance.mean()), float(distance.max()),
                     distance.mean(axis=1), final.mean, final.worst, cable.time,
                     cable.engine_warnings)


def on_rod(trajectory, target=None, substeps=5, subdivisions=3, start=None, **rod_options):
    """
    Execute a plan open loop on the elastic rod (ElasticRod) starting in ``start``.

    ``start`` (N, 2) is the cable before the plan, which sets its length: the plan's first
    shape by default (a physical plan's first shape is already settled). ``rod_options`` are
    the rod's stiffnesses; ``substeps`` its quasi-static increments per step.
    """
    trajectory = np.asarray(trajectory, dtype=float)
    rod = ElasticRod(trajectory[0] if start is None else start, subdivisions=subdivisions,
                     **rod_options)
    return execute(rod, trajectory, target, substeps=substeps)


def on_mujoco(trajectory, start=None, target=None, cable=None, subdivisions=3, move_time=1.0,
              settle_time=3.0):
    """
    Execute a plan open loop on MuJoCo's cable (CableProperties ``cable``) from ``start``.

    Each step's poses are reached linearly in ``move_time`` s, then the grippers hold still
    until the cable is at rest (at most ``settle_time`` s), as a careful robot would run a plan.
    """
    trajectory = np.asarray(trajectory, dtype=float)
    simulated = MujocoCable(trajectory[0] if start is None else start, cable, subdivisions)
    return execute(simulated, trajectory, target, substeps=1, move_time=move_time,
                   settle_time=settle_time)
