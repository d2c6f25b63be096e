"""The planner node in-process: parameters, outputs, refused requests."""

import os
import threading

from bounds import assert_same_optimum
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from helpers import Client, Collector, make_planner, status_values, WAIT, wait_until
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from scope_ros import core
from scope_ros.core import guides, shapes
from scope_ros.core.shapes import ShapeError
from scope_ros.physical import PhysicalPlanner
from scope_ros.ros import interface, messages, planner_node
from scope_ros.ros.interface import LATCHED
from scope_ros.ros.planner_node import PlannerNode
from scope_ros.sim import tasks
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray
import yaml

CONFIG = os.path.join(os.path.dirname(__file__), '..', 'config', 'planner.yaml')


@pytest.fixture
def planner(ros):
    return make_planner(ros)


def test_parameters_are_declared_with_descriptions_and_ranges(ros, planner):
    for spec in planner_node.PARAMETERS:
        assert len(planner.describe_parameter(spec.name).description) > 20, spec.name
    num_points = planner.describe_parameter('num_points').integer_range[0]
    assert (num_points.from_value, num_points.to_value) == (3, 500)
    w_smooth = planner.describe_parameter('w_smooth').floating_point_range[0]
    assert (w_smooth.from_value, w_smooth.to_value) == (1e-6, 1e6)
    assert planner.describe_parameter('guide').additional_constraints == 'one of: linear, angle'


def test_config_file_holds_the_declared_defaults():
    with open(CONFIG, encoding='utf-8') as stream:
        values = yaml.safe_load(stream)['scope_planner']['ros__parameters']
    assert values == {spec.name: spec.default for spec in planner_node.PARAMETERS}


def test_a_params_file_sets_the_parameters(ros, tmp_path):
    params = tmp_path / 'planner.yaml'
    params.write_text('scope_planner:\n  ros__parameters:\n    num_steps: 7\n'
                      '    w_guide: 0.25\n')
    node = ros.add(PlannerNode(context=ros.context,
                               cli_args=['--ros-args', '--params-file', str(params)]))
    assert node.param('num_steps') == 7 and node.param('w_guide') == 0.25
    assert node.param('num_points') == 20


def set_parameter(ros, name, value):
    """Set one planner parameter through its parameter service; return the result."""
    client = ros.node('parameter_client').create_client(
        SetParameters, f'/{planner_node.NODE_NAME}/set_parameters')
    assert client.wait_for_service(timeout_sec=WAIT)
    value_msg = ParameterValue()
    if isinstance(value, str):
        value_msg.type, value_msg.string_value = ParameterType.PARAMETER_STRING, value
    else:
        value_msg.type, value_msg.integer_value = ParameterType.PARAMETER_INTEGER, value
    future = client.call_async(SetParameters.Request(
        parameters=[ParameterMsg(name=name, value=value_msg)]))
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(WAIT)
    return future.result().results[0]


def test_the_parameter_service_refuses_invalid_values_with_a_reason(ros, planner):
    result = set_parameter(ros, 'num_points', 2)
    assert not result.successful and 'num_points' in result.reason
    result = set_parameter(ros, 'guide', 'spline')
    assert not result.successful
    assert result.reason == "guide must be one of linear, angle; got 'spline'"
    assert planner.param('guide') == 'angle' and planner.param('num_points') == 20
    assert set_parameter(ros, 'num_steps', 9).successful
    assert planner.param('num_steps') == 9


def test_a_plan_goes_out_on_every_topic_and_reaches_a_late_subscriber(ros):
    # The paper's linear guide, whose compression the test can compute on its own.
    planner = make_planner(ros, guide='linear')
    client = Client(ros)
    start, target = tasks.task('U->QSW')
    status = client.send(planner, start, target, frame='table')
    assert status.level == DiagnosticStatus.OK, status.message
    values = status_values(status)
    assert values['status'] == 'optimal'
    # The published figure is the plan's own compression, measured independently here.
    start_length = np.linalg.norm(np.diff(start, axis=0), axis=1).sum()
    interpolation = np.linspace(0, 1, 20)[:, None, None] * (target - start) + start
    compression = np.abs(np.linalg.norm(np.diff(interpolation, axis=1), axis=-1).sum(axis=1)
                         - start_length).max()
    assert float(values['max_length_error_m']) == pytest.approx(compression, abs=1e-6)

    late = Collector()
    grippers = Collector()
    markers = Collector()
    node = ros.node('late_subscriber')
    node.create_subscription(MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY, late,
                             LATCHED)
    node.create_subscription(MultiDOFJointTrajectory, interface.GRIPPER_TRAJECTORY, grippers,
                             LATCHED)
    node.create_subscription(MarkerArray, interface.PLANNED_SHAPES, markers, LATCHED)
    assert late.wait_for() and grippers.wait_for() and markers.wait_for()

    msg = late.messages[-1]
    assert msg.header.frame_id == 'table'
    assert msg.joint_names == [f'node_{i}' for i in range(20)]
    trajectory, times = messages.trajectory_from_msg(msg)
    np.testing.assert_allclose(times, 0.01 * np.arange(20))
    np.testing.assert_array_equal(trajectory[0], start)      # N points: taken as the nodes
    np.testing.assert_array_equal(trajectory[-1], target)
    gripper = grippers.messages[-1]
    assert gripper.joint_names == ['left_gripper', 'right_gripper']
    ends = [[p.transforms[0].translation.x, p.transforms[1].translation.y]
            for p in gripper.points]
    np.testing.assert_allclose(ends, np.column_stack([trajectory[:, 0, 0],
                                                      trajectory[:, -1, 1]]), atol=1e-12)
    first = gripper.points[0].transforms[0].rotation
    segment = trajectory[0, 1] - trajectory[0, 0]
    assert messages.quaternion_to_yaw(first) == pytest.approx(np.arctan2(segment[1], segment[0]))
    strips = markers.messages[-1].markers
    assert len(strips) == 21 and strips[0].action == strips[0].DELETEALL


def bad_targets():
    start, target = tasks.task('QSW->HSW')
    nan = target.copy()
    nan[4, 1] = np.nan
    duplicate = np.insert(target, 5, target[5], axis=0)
    infinite = target.copy()
    infinite[0, 0] = np.inf
    lifted = np.column_stack([target, np.linspace(0.0, 0.05, len(target))])
    return [
        ('no current shape', None, target, 'no current_shape received yet'),
        ('empty path', start, np.zeros((0, 2)), 'target shape has 0 points; at least 3'),
        ('one pose', start, target[:1], 'target shape has 1 points; at least 3'),
        ('two poses', start, target[:2], 'target shape has 2 points; at least 3'),
        ('NaN', start, nan, 'target shape has a non-finite coordinate at point 4'),
        ('infinite', start, infinite, 'target shape has a non-finite coordinate at point 0'),
        ('duplicate points', start, duplicate, 'zero-length segment between points 5 and 6'),
        ('too long', start, target * 1.2, 'longer by 0.13'),
        ('out of plane', start, lifted, "target shape leaves the cable's plane z = 0.0000 m"),
    ]


@pytest.mark.parametrize('case, current, target, reason', bad_targets(),
                         ids=[case[0] for case in bad_targets()])
def test_a_bad_request_gets_its_error_status_and_no_plan(
        ros, planner, case, current, target, reason):
    client = Client(ros)
    status = client.send(planner, current, target)
    assert status.level == DiagnosticStatus.ERROR
    assert status.message.startswith('rejected: ') and reason in status.message
    assert planner.plan is None and client.trajectories.messages == []
    # The node lives on and plans the next valid request.
    start, good = tasks.task('QSW->HSW')
    assert client.send(planner, start, good).level == DiagnosticStatus.OK
    assert client.trajectories.wait_for()


def test_the_state_diagnostic_says_whether_the_planner_can_plan(ros, planner):
    client = Client(ros)
    assert client.diagnostics.wait_for(lambda _: client.statuses(interface.STATE_STATUS))
    waiting = client.statuses(interface.STATE_STATUS)[-1]
    assert waiting.level == DiagnosticStatus.WARN
    assert waiting.message == 'waiting for current_shape'
    start, target = tasks.task('I->S')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    assert client.diagnostics.wait_for(lambda _: client.statuses(interface.STATE_STATUS)[-1]
                                       .message == 'ready')
    values = status_values(client.statuses(interface.STATE_STATUS)[-1])
    assert values['plans'] == '1' and values['current_shape_points'] == '20'
    # A refused target is a request, not a plan.
    assert client.send(planner, None, target[:2]).level == DiagnosticStatus.ERROR
    assert client.diagnostics.wait_for(lambda _: status_values(
        client.statuses(interface.STATE_STATUS)[-1])['requests'] == '2')
    values = status_values(client.statuses(interface.STATE_STATUS)[-1])
    assert values['plans'] == '1'


@pytest.mark.numeric
@pytest.mark.parametrize('method, guide', [('scope', 'angle'), ('energy', 'linear'),
                                           ('scope_inextensible', 'linear'),
                                           ('scope_physical', 'angle')])
def test_the_guide_and_the_method_are_selectable(ros, method, guide):
    planner = make_planner(ros, num_points=10, method=method, guide=guide)
    client = Client(ros)
    start, target = tasks.task('QSW->HSW', 10)
    status = client.send(planner, start, target)
    values = status_values(status)
    assert status.level == DiagnosticStatus.OK, status.message
    assert values['method'] == method
    assert values['solve_path'].startswith(
        {'energy': 'energy', 'scope': 'closed_form', 'scope_physical': 'scope_physical'}.get(
            method, 'closed_form+inextensible'))
    if method == 'scope':
        # The node's plan is the core's with this guide, and not the one with the other.
        plans = {name: core.plan(start, target, 20, guide=name).trajectory
                 for name in ('linear', 'angle')}
        np.testing.assert_allclose(planner.plan.trajectory, plans[guide], rtol=0, atol=1e-12)
        assert np.abs(planner.plan.trajectory - plans['linear']).max() > 1e-3
    elif method == 'energy':
        assert np.abs(planner.plan.trajectory[-1] - target).mean() < 5e-3
    elif method == 'scope_physical':
        expected = PhysicalPlanner(subdivisions=3).plan(start, target, 20)
        np.testing.assert_array_equal(planner.plan.trajectory, expected.trajectory)
        assert float(values['predicted_final_error_m']) == pytest.approx(
            expected.final_error, abs=1e-6)
    else:
        assert planner.plan.max_length_error < 1e-3 < core.plan(
            start, target, 20).max_length_error


def test_a_target_that_is_not_a_resting_shape_is_planned_with_a_warning(ros):
    planner = make_planner(ros, method='scope_physical', guide='angle')
    client = Client(ros)
    start, target = tasks.task('QSW->L')
    status = client.send(planner, start, target)
    # The L is 6 mm (mean) from the closest shape the cable can rest in at any end poses.
    expected = PhysicalPlanner(subdivisions=3).plan(start, target, 20).final_error
    assert expected > planner.param('reach_tolerance')
    assert status.level == DiagnosticStatus.WARN
    assert status.message == ('planned: the target is not a resting shape of the cable; the '
                              f'closest reachable one is {1e3 * expected:.1f} mm away')
    assert client.trajectories.wait_for()                    # planned all the same
    assert planner.set_parameters([Parameter('reach_tolerance', value=0.01)])[0].successful
    assert client.send(planner, None, target).level == DiagnosticStatus.OK


def test_a_pose_in_another_frame_than_its_path_is_refused(ros, planner):
    client = Client(ros)
    start, target = tasks.task('QSW->HSW')
    client.set_current(planner, start)
    path = client.path(target, 'world')
    path.poses[3].header = Header(frame_id='camera')
    count = len(client.statuses())
    client.target_pub.publish(path)
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) > count)
    status = client.statuses()[count]
    assert status.level == DiagnosticStatus.ERROR
    assert status.message == ("rejected: target shape pose 3 is in frame 'camera' but the path "
                              "in 'world': every pose must be in the path's frame (or leave it "
                              'empty)')
    assert planner.plan is None
    # Poses with no frame of their own are in the path's.
    for pose in path.poses:
        pose.header = Header()
    count = len(client.statuses())
    client.target_pub.publish(path)
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) > count)
    assert client.statuses()[count].level == DiagnosticStatus.OK


def test_a_stale_current_shape_turns_the_state_to_warn_and_is_not_planned_from(ros):
    planner = make_planner(ros, max_shape_age=0.3)
    client = Client(ros)
    start, target = tasks.task('QSW->HSW')
    client.set_current(planner, start)                  # published once, then no more
    assert client.diagnostics.wait_for(lambda _: any(
        s.message.startswith('current_shape is stale: ')
        for s in client.statuses(interface.STATE_STATUS)))
    assert client.statuses(interface.STATE_STATUS)[-1].level == DiagnosticStatus.WARN
    status = client.send(planner, None, target)
    assert status.level == DiagnosticStatus.ERROR
    assert status.message.startswith('rejected: the current shape is ')
    assert 's old, beyond max_shape_age 0.30 s' in status.message and planner.plan is None
    # Fresh again, it plans.
    assert client.send(planner, start, target).level == DiagnosticStatus.OK


def publish_cloud_until_held(client, planner, points):
    """Publish points as a PointCloud2 on current_shape_cloud until the planner holds them."""
    publisher = client.node.create_publisher(PointCloud2, interface.CURRENT_SHAPE_CLOUD,
                                             interface.RELIABLE)
    cloud = messages.points_to_cloud(points, Header(frame_id='world'))

    def held():
        publisher.publish(cloud)
        try:
            now = planner.current_shape()
        except ShapeError:                                  # a cloud before it, refused
            return False
        return now is not None and len(now) == len(points)
    assert wait_until(held)


def test_a_trackers_point_cloud_plans_as_the_same_points_as_a_path(ros, planner):
    client = Client(ros)
    start, target = tasks.task('I->S')
    # Points a float32 cloud carries exactly.
    start = np.column_stack([start, np.zeros(len(start))]).astype(np.float32).astype(float)
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    from_path = planner.plan.trajectory
    publish_cloud_until_held(client, planner, start)
    assert client.send(planner, None, target).level == DiagnosticStatus.OK
    np.testing.assert_array_equal(planner.plan.trajectory, from_path)
    # A tracker may list the cable from the other end: the planner keeps node 0 at the left.
    publish_cloud_until_held(client, planner, start[::-1])
    assert client.send(planner, None, target).level == DiagnosticStatus.OK
    np.testing.assert_array_equal(planner.plan.trajectory, from_path)


def test_a_cloud_without_float32_xyz_is_refused_and_a_dense_one_planned(ros, planner):
    client = Client(ros)
    start, target = tasks.task('U->QSW')
    publisher = client.node.create_publisher(PointCloud2, interface.CURRENT_SHAPE_CLOUD,
                                             interface.RELIABLE)
    cloud = messages.points_to_cloud(np.column_stack([start, np.zeros(20)]),
                                     Header(frame_id='world'))
    cloud.fields = cloud.fields[:2]                          # no z
    reason = "current shape cloud has no single float32 field 'z' (fields: x, y)"

    def refused():
        # Until the cloud has reached the planner the answer is 'no current_shape yet'.
        publisher.publish(cloud)
        status = client.send(planner, None, target)
        assert status.level == DiagnosticStatus.ERROR, status.message
        return reason in status.message
    assert wait_until(refused)
    assert planner.plan is None
    dense = shapes.resample(np.column_stack([start, np.zeros(20)]), 50_000)
    publish_cloud_until_held(client, planner, dense)
    status = client.send(planner, None, target)
    assert status.level == DiagnosticStatus.OK, status.message
    # 50,000 float32 points: their arc length is summed in float32 steps, so the nodes found
    # on them lie within micrometres of the start's own.
    np.testing.assert_allclose(planner.plan.trajectory[0], shapes.resample(start, 20),
                               rtol=0, atol=1e-5)


def test_the_cable_keeps_the_length_of_its_first_shape_until_renewed(ros, planner):
    client = Client(ros)
    start, target = tasks.task('QSW->HSW')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    length = float(status_values(client.statuses()[-1])['cable_length_m'])
    # Observed compressed by 2 %, the cable is still as long: the target is still planned.
    squeezed = start[0] + 0.98 * (start - start[0])
    status = client.send(planner, squeezed, target)
    assert status.level == DiagnosticStatus.OK, status.message
    assert float(status_values(status)['cable_length_m']) == pytest.approx(length, abs=1e-12)
    reset = client.node.create_client(Trigger, f'/{planner_node.NODE_NAME}/reset_cable_length')
    assert reset.wait_for_service(timeout_sec=WAIT)
    future = reset.call_async(Trigger.Request())
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(WAIT) and future.result().success
    # Renewed from the squeezed shape, the target is now 2 % too long for the cable.
    status = client.send(planner, None, target)
    assert status.level == DiagnosticStatus.ERROR and 'beyond length_tolerance' in status.message


def test_a_plan_that_collapses_the_cable_is_refused(ros):
    planner = make_planner(ros, num_steps=21, guide='linear')
    client = Client(ros)
    line = np.column_stack([np.linspace(0.0, 0.69, 20), np.zeros(20)])
    # The target is the line reversed: SCOPE's interpolation squeezes it to a point at step 10.
    status = client.send(planner, line, line[::-1])
    assert status.level == DiagnosticStatus.ERROR
    assert status.message.startswith('rejected: the plan compresses the cable to 0.0000 m at '
                                     'step 10 (0 % of its 0.6900 m), beyond max_compression')
    assert 'scope_inextensible' in status.message
    assert planner.plan is None and client.trajectories.messages == []


def test_with_sim_time_and_no_clock_a_target_is_refused_and_the_state_still_comes(ros):
    planner = make_planner(ros, use_sim_time=True)
    client = Client(ros)
    assert client.diagnostics.wait_for(lambda _: len(client.statuses(interface.STATE_STATUS)))
    state = client.statuses(interface.STATE_STATUS)[-1]
    assert (state.level, state.message) == (DiagnosticStatus.WARN,
                                            'waiting for /clock (use_sim_time is true)')
    start, target = tasks.task('QSW->HSW')
    client.current_pub.publish(client.path(start))
    status = client.send(planner, None, target)
    assert status.level == DiagnosticStatus.ERROR and planner.plan is None
    assert status.message.startswith('rejected: use_sim_time is true and no /clock message')
    # Once /clock ticks, it plans.
    clock_pub = client.node.create_publisher(Clock, '/clock', 10)
    assert wait_until(lambda: clock_pub.publish(Clock(clock=Time(sec=100))) or
                      planner.get_clock().now().nanoseconds > 0)
    assert client.send(planner, start, target).level == DiagnosticStatus.OK


@pytest.mark.numeric
def test_a_target_near_the_last_one_is_planned_warm_and_equals_the_cold_plan(ros):
    planner = make_planner(ros, guide='angle', w_guide=10.0)
    client = Client(ros)
    start, target = tasks.task('I->S')           # the angle guide at w2 = 10: two cones bind
    first = client.send(planner, start, target)
    assert first.level == DiagnosticStatus.OK
    assert status_values(first)['warm_start'] == 'False'
    first_plan = planner.plan
    # What the node hands SCOPE's planner: the warm start must reach the solve itself.
    handed = []
    scope_plan = planner.solver.planner.plan
    planner.solver.planner.plan = lambda *args, **kwargs: (
        handed.append(kwargs.get('warm_start')) or scope_plan(*args, **kwargs))
    near = target + [0.002, 0.0]
    second = client.send(planner, None, near)
    assert handed[0] is first_plan
    values = status_values(second)
    assert second.level == DiagnosticStatus.OK and values['warm_start'] == 'True'
    assert values['solve_path'] == 'active_set'
    cold = core.plan(start, near, 20, guide='angle', w_guide=10.0)
    # The same optimum, within what the two certificates give.
    assert_same_optimum(planner.plan, cold, guides.angle(start, near, 20), 1.0, 10.0)
    # A target far from the last one starts cold.
    far = client.send(planner, None, tasks.task('I->S')[0] + [0.3, 0.0])
    assert status_values(far)['warm_start'] == 'False'


@pytest.mark.numeric
def test_a_physical_plan_reports_its_motion_and_streams_velocities_of_its_poses(ros):
    planner = make_planner(ros, method='scope_physical', guide='angle', step_duration=0.5)
    client = Client(ros)
    grippers = Collector()
    ros.node('gripper_listener').create_subscription(
        MultiDOFJointTrajectory, interface.GRIPPER_TRAJECTORY, grippers, LATCHED)
    start, target = tasks.task('U->QSW')
    status = client.send(planner, start, target)
    assert status.level == DiagnosticStatus.OK, status.message
    values = status_values(status)
    trajectory = planner.plan.trajectory
    length = np.linalg.norm(np.diff(start, axis=0), axis=1).sum()
    # The figures, measured here from the published shapes: each gripper holds an end node,
    # its yaw along the end segment.
    for side, end, inner in (('left', 0, 1), ('right', -1, -2)):
        held = trajectory[:, end]
        path = np.linalg.norm(np.diff(held, axis=0), axis=1)
        along = trajectory[:, end] - trajectory[:, inner] if end else (
            trajectory[:, inner] - trajectory[:, end])
        yaw = np.unwrap(np.arctan2(along[:, 1], along[:, 0]))
        step = np.hypot(path, 0.25 * length * np.abs(np.diff(yaw)))
        assert float(values[f'{side}_path_m']) == pytest.approx(path.sum(), abs=1e-6)
        assert float(values[f'{side}_largest_step_m']) == pytest.approx(step.max(), abs=1e-6)
    longest = np.linalg.norm(np.diff(trajectory, axis=1), axis=-1).sum(axis=1).max()
    assert float(values['largest_stretch_m']) == pytest.approx(longest - length, abs=1e-6)
    assert 0.0 < float(values['min_stability_n_per_m'])
    assert float(values['max_tension_n']) <= planner.param('max_tension') * 1.05
    # The grippers' trajectory carries velocities: its poses' central differences over the
    # step duration (one-sided at the ends), the yaw rate about z.
    assert grippers.wait_for()
    points = grippers.messages[-1].points
    position = np.array([[[tf.translation.x, tf.translation.y] for tf in p.transforms]
                         for p in points])
    yaw = np.unwrap(np.array([[messages.quaternion_to_yaw(tf.rotation) for tf in p.transforms]
                              for p in points]), axis=0)
    linear = np.array([[[v.linear.x, v.linear.y] for v in p.velocities] for p in points])
    angular = np.array([[v.angular.z for v in p.velocities] for p in points])
    np.testing.assert_allclose(linear, np.gradient(position, 0.5, axis=0), rtol=0, atol=1e-9)
    # d x (d_{t+1} - d_{t-1}) / 2 dt of the unit direction d is sin(turn) / 2 dt: within
    # turn^2 / 6 of the yaw's central difference (a few degrees a step here).
    rate = np.gradient(yaw, 0.5, axis=0)
    turn = np.abs(np.diff(yaw, axis=0)).max()
    np.testing.assert_allclose(angular, rate, rtol=turn ** 2, atol=1e-9)
    assert np.abs(rate).max() > 1e-3                      # the grippers do turn
