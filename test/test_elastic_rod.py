"""The elastic rod cable model and open-loop executability (no ROS)."""

import numpy as np
import pytest
from scope_ros import baseline, core
from scope_ros.core import shapes
from scope_ros.core.poses import GripperPoses, yaw_quaternions
from scope_ros.sim import execution, tasks
from scope_ros.sim.cable_model import ElasticRod
from scope_ros.sim.gripper_sim import MockGripper, SIDES

pytestmark = pytest.mark.numeric


def straight(num_points=10, length=0.7):
    return np.column_stack([np.linspace(0.0, length, num_points), np.zeros(num_points)])


def test_the_rod_is_clamped_by_the_grippers_and_settles_at_equilibrium():
    rod = ElasticRod(straight())
    left, right = np.array([0.05, 0.0]), np.array([0.55, 0.0])
    shape = rod.update(GripperPoses.planar([left, right], [0.6, -0.6]))
    l_s = 0.7 / 9
    clamped = [left, left + l_s * np.array([np.cos(0.6), np.sin(0.6)]),
               right - l_s * np.array([np.cos(-0.6), np.sin(-0.6)]), right]
    np.testing.assert_allclose(shape[[0, 1, -2, -1]], clamped, rtol=0, atol=1e-15)
    # At rest: the free nodes feel (almost) no force, against one of 500 N in a squeezed rod.
    force = rod.rod.gradient(rod.nodes)[2:-2]
    assert np.abs(force).max() < 1e-5
    assert np.abs(rod.rod.gradient(rod.rod.refine(straight() * 0.9))).max() > 100.0
    # Pushing the ends together bows the rod (it does not compress): it stays near its length.
    assert shape[:, 1].max() > 0.05
    assert abs(shapes.length(shape) - 0.7) < 1e-3
    with pytest.raises(ValueError, match='planar with at least 5 nodes'):
        ElasticRod(straight(4))


def held(yaw):
    """Return the grippers at x = 0.1 and 0.6 m, turned by ``yaw`` and ``-yaw``."""
    return GripperPoses.planar([[0.1, 0.0], [0.6, 0.0]], [yaw, -yaw])


def test_the_rods_history_matters():
    # Bow the rod up, or down, then bring the grippers to the same straight-ahead poses.
    finals = []
    for sign in (1.0, -1.0):
        rod = ElasticRod(straight())
        rod.update(held(sign * 0.8))
        finals.append(rod.update(held(0.0)))
    # Same final poses, mirror-image shapes: where the rod ends depends on how it got there.
    assert abs(finals[0][4, 1]) > 0.02 and finals[0][4, 1] * finals[1][4, 1] < 0
    np.testing.assert_allclose(finals[0] * [1, -1], finals[1], atol=1e-4)
    # One update goes through the poses in between, as a real cable does: a bowed-up rod whose
    # grippers turn past straight ahead in one update stays up, as one turned slowly does.
    up, turned = held(0.8), held(-0.5)
    at_once, slowly = ElasticRod(straight()), ElasticRod(straight())
    at_once.update(up), slowly.update(up)
    for yaw in np.linspace(0.8, -0.5, 131)[1:]:                     # 0.01 rad per update
        slowly.update(held(yaw))
    shape = at_once.update(turned)
    assert shape[4, 1] > 0.02
    np.testing.assert_allclose(shape, slowly.shape, atol=1e-4)


def test_the_mock_gripper_drives_the_rod_with_its_yaw():
    start = straight()
    sim = MockGripper(start, 1.0, 'elastic_rod')
    trajectory = np.stack([start, start * [0.8, 1.0] + [0.07, 0.0]])
    sim.set_plan(trajectory, 0, [0.0, 0.1])
    for side, node, yaw in ((SIDES[0], 0, 0.5), (SIDES[1], -1, -0.5)):
        sim.add_waypoint(side, trajectory[1, node], yaw_quaternions(yaw), 100_000_000)
    for _ in range(20):
        shape = sim.advance(0.05)
    assert sim.poses.yaws[0] == pytest.approx(0.5)
    np.testing.assert_allclose(shape[0], trajectory[1, 0], atol=1e-12)
    assert shape[:, 1].max() > 0.03          # a pressed rod bows; the ideal cable would not


def test_executability_tells_a_rods_own_plan_from_scopes():
    start, target = tasks.task('QSW->HSW', 10)
    rod_plan = baseline.plan(start, target, 8).trajectory
    scope_plan = core.plan(start, target, 8).trajectory
    own = execution.on_rod(rod_plan, target)
    other = execution.on_rod(scope_plan, target)
    print(f'executed vs planned, mean: baseline {1e3 * own.planned_mean:.2f} mm, '
          f'SCOPE {1e3 * other.planned_mean:.2f} mm')
    assert own.planned_mean < 2e-3 and other.planned_mean > 5 * own.planned_mean
    assert own.executed.shape == rod_plan.shape
