"""Planning in space (dimension 3): the core, the angle guide, the nodes and the mock."""

from bounds import closed_form_error
from helpers import at_rest_within, Loop, make_planner
import numpy as np
import pytest
from rclpy.parameter import Parameter
from scope_ros import core
from scope_ros.core import guides, request, shapes
from scope_ros.ros import messages
from scope_ros.ros.mock_gripper_node import MockGripperNode
from scope_ros.sim import tasks

pytestmark = pytest.mark.numeric


def test_scope_in_space_is_the_interpolation_and_the_refinement_keeps_lengths():
    start, target = tasks.task_3d('QSW->HSW tilted')
    assert np.ptp(target[:, 2]) > 0.05 and shapes.length(target) == pytest.approx(
        shapes.length(start), abs=1e-5)
    result = core.plan(start, target, 12)
    assert result.success and result.trajectory.shape == (12, 20, 3)
    assert result.solve_path == 'closed_form' and result.gap == 0.0, result.solve_path
    s = np.linspace(0, 1, 12)[:, None, None]
    np.testing.assert_allclose(result.trajectory, (1 - s) * start + s * target, rtol=0,
                               atol=closed_form_error(12, 1.0, 0.1, np.abs(start).max()))
    refined = core.plan_inextensible(start, target, 12, guide='angle')
    assert refined.success and refined.max_length_error < 1e-3 < result.max_length_error


def test_the_angle_guide_in_space_keeps_segment_lengths():
    start, target = tasks.task_3d('QSW->HSW tilted')
    guide = guides.angle(start, target, 9)
    s = np.linspace(0, 1, 9)[:, None]
    expected = (1 - s) * shapes.segment_lengths(start) + s * shapes.segment_lengths(target)
    np.testing.assert_allclose(shapes.segment_lengths(guide), expected, rtol=1e-9)
    np.testing.assert_array_equal(guide[-1], target)
    assert np.ptp(guide[4][:, 2]) > 0.01          # it leaves the plane on the way
    # On the great circle at a constant rate: slerp's formula, written apart.
    a, b = (d / np.linalg.norm(d, axis=1, keepdims=True)
            for d in (shapes.segments(start), shapes.segments(target)))
    theta = np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0))
    turning = np.sin(theta) > 1e-3                # elsewhere the circle is not defined by a, b
    slerp = (np.sin((1 - s[..., None]) * theta[:, None]) * a
             + np.sin(s[..., None] * theta[:, None]) * b) / np.sin(theta)[:, None]
    directions = shapes.segments(guide) / shapes.segment_lengths(guide)[..., None]
    np.testing.assert_allclose(directions[:, turning], slerp[:, turning], rtol=0, atol=1e-9)


def test_2d_mode_refuses_what_3d_mode_plans():
    start, target = tasks.task_3d('QSW->HSW tilted')
    with pytest.raises(ValueError, match="leaves the cable's plane"):
        request.prepare(start, target, 20, 0.01)
    prepared = request.prepare(start, target, 20, 0.01, dimension=3)
    assert prepared.target.shape == (20, 3)


def test_gripper_orientation_follows_the_end_tangent_in_space():
    direction = np.array([0.3, -0.4, 0.5])
    q = messages.direction_to_quaternion(direction)
    np.testing.assert_allclose(messages.quaternion_to_direction(q),
                               direction / np.linalg.norm(direction), atol=1e-12)
    assert np.hypot(q.x, q.y) > 0.1               # not a yaw-only rotation


def test_the_planner_and_the_mock_move_a_cable_in_space(ros):
    start, target = tasks.task_3d('QSW->HSW tilted')
    planner = make_planner(ros, step_duration=0.05, dimension=3)
    ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('dimension', value=3), Parameter('publish_rate', value=100.0),
        Parameter('max_speed', value=2.0)]))
    loop = Loop(ros, 'test_3d')
    loop.send(planner, target)

    def in_space(paths):
        return at_rest_within(target[:, :2], 1e-3)(paths) and np.allclose(
            messages.path_to_points(paths[-1])[:, 2], target[:, 2], atol=1e-3)
    assert loop.current.wait_for(in_space), 'the cable did not reach the 3D target'
    left = loop.waypoints[0]
    assert left.wait_for(lambda msgs: len(msgs) >= 20)
    plan = planner.plan.trajectory
    ends = plan[:, 1] - plan[:, 0]
    for k, msg in enumerate(left.messages[:20]):
        np.testing.assert_allclose(messages.quaternion_to_direction(msg.pose.orientation),
                                   ends[k] / np.linalg.norm(ends[k]), atol=1e-9)
