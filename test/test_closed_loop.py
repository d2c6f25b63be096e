"""The closed loop in-process: planner + mock gripper + a test node sending a target."""

from conftest import Collector
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from scope_ros import execution, messages, shapes, tasks
from scope_ros.cable_model import ElasticRod, GripperPose
from scope_ros.mock_gripper_node import MockGripperNode
from scope_ros.planner_node import LATCHED, PlannerNode, RELIABLE
from std_msgs.msg import Header
from test_planner_node import wait_until
from trajectory_msgs.msg import MultiDOFJointTrajectory


def at_rest_within(target, tolerance):
    """Predicate: the last two shapes are equal and within ``tolerance`` of ``target``."""
    def check(paths):
        if len(paths) < 2:
            return False
        last, previous = (messages.path_to_points(p)[:, :2] for p in paths[-2:])
        return (last.shape == target.shape and np.array_equal(last, previous)
                and shapes.shape_error(last, target)[1] <= tolerance)
    return check


def test_the_mock_gripper_is_driven_to_the_target_along_the_streamed_waypoints(ros):
    planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('step_duration', value=0.05)]))
    ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('initial_shape', value='QSW'), Parameter('publish_rate', value=100.0),
        Parameter('max_speed', value=2.0)]))
    node = ros.node('closed_loop_test')
    current, plans = Collector(), Collector()
    waypoints = {side: Collector() for side in ('left_gripper', 'right_gripper')}
    node.create_subscription(Path, 'current_shape', current, qos_profile_sensor_data)
    node.create_subscription(MultiDOFJointTrajectory, 'planned_trajectory', plans, LATCHED)
    for side, collector in waypoints.items():
        node.create_subscription(PoseStamped, f'{side}/waypoint', collector, RELIABLE)
    target_pub = node.create_publisher(Path, 'target_shape', RELIABLE)

    start, target = tasks.task('QSW->HSW')
    assert current.wait_for()
    np.testing.assert_allclose(messages.path_to_points(current.messages[-1])[:, :2], start)
    assert wait_until(lambda: planner.current is not None
                      and target_pub.get_subscription_count() > 0)
    target_pub.publish(messages.shape_to_path(target, Header(frame_id='world')))

    assert plans.wait_for()
    plan, _ = messages.trajectory_from_msg(plans.messages[-1])
    assert current.wait_for(at_rest_within(target, 1e-3)), 'the cable did not reach the target'
    final = messages.path_to_points(current.messages[-1])[:, :2]
    print(f'final shape error (mean, max) m: {shapes.shape_error(final, target)}')
    # The plan ends where the cable ended: the mock took the planned shapes, not a shortcut.
    np.testing.assert_allclose(final, plan[-1], atol=1e-9)

    for j, (side, collector) in enumerate(waypoints.items()):
        assert collector.wait_for(lambda msgs: len(msgs) >= len(plan))
        received = np.array([[m.pose.position.x, m.pose.position.y]
                             for m in collector.messages])
        np.testing.assert_allclose(received, plan[:, 0 if j == 0 else -1], atol=1e-12)
        stamps = [messages.time_nanoseconds(m.header.stamp) for m in collector.messages]
        assert np.all(np.diff(stamps) == 50_000_000)


def rod_made_shapes(num_points=20):
    """Return a slightly bowed start and a target that the elastic rod itself reaches."""
    rod = ElasticRod(np.column_stack([np.linspace(0.0, 0.7, num_points), np.zeros(num_points)]))
    for s in np.linspace(0.0, 1.0, 10)[1:]:      # bow it a little: a straight rod is unstable
        rod.update(GripperPose(np.array([0.02 * s, 0.0]), 0.25 * s),
                   GripperPose(np.array([0.7 - 0.02 * s, 0.0]), -0.25 * s))
    start = rod.shape
    for s in np.linspace(0.0, 1.0, 30)[1:]:
        rod.update(GripperPose(np.array([0.02 + 0.1 * s, 0.03 * s]), 0.25 + 0.5 * s),
                   GripperPose(np.array([0.68 - 0.1 * s, 0.08 * s]), -0.25 - 0.3 * s))
    return start, rod.shape


def test_closed_loop_replanning_drives_the_elastic_rod_to_a_reachable_target(ros):
    start, target = rod_made_shapes()
    planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('step_duration', value=0.1), Parameter('replan_rate', value=20.0)]))
    ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('cable_model', value='elastic_rod'),
        Parameter('initial_points', value=start.ravel().tolist()),
        Parameter('publish_rate', value=50.0), Parameter('max_speed', value=1.0)]))
    node = ros.node('closed_loop_rod_test')
    current, plans = Collector(), Collector()
    node.create_subscription(Path, 'current_shape', current, qos_profile_sensor_data)
    node.create_subscription(MultiDOFJointTrajectory, 'planned_trajectory', plans, LATCHED)
    target_pub = node.create_publisher(Path, 'target_shape', RELIABLE)
    assert wait_until(lambda: planner.current is not None
                      and target_pub.get_subscription_count() > 0)
    target_pub.publish(messages.shape_to_path(target, Header(frame_id='world')))
    assert plans.wait_for()
    first_plan, _ = messages.trajectory_from_msg(plans.messages[0])
    # Done: the last stream has ended, and the rod has had time to settle after it.
    assert wait_until(lambda: planner.plans == 1 and planner._stream is None)
    seen = len(current.messages)
    assert current.wait_for(lambda msgs: len(msgs) >= seen + 5)
    closed = shapes.shape_error(messages.path_to_points(current.messages[-1])[:, :2], target)
    opened = execution.execute(first_plan, target)
    print(f'rod target, mean node error: closed loop {1e3 * closed[0]:.2f} mm '
          f'({planner.replans} replans, last {1e3 * planner.replan_latency:.2f} ms), '
          f'open loop {1e3 * opened.final_mean:.2f} mm')
    assert planner.replans >= 5
    assert closed[0] <= 5e-3
    assert opened.final_mean >= closed[0] - 1e-4
