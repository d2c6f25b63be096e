"""The planner node in-process: parameters, outputs, refused requests."""

import os
import threading

from conftest import Collector, WAIT
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Path
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from scope_ros import guides, messages, planner_node, scope, tasks
from scope_ros.planner_node import LATCHED, PlannerNode, RELIABLE
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray
import yaml

CONFIG = os.path.join(os.path.dirname(__file__), '..', 'config', 'planner.yaml')


def wait_until(predicate, timeout=WAIT):
    """Wait for a condition another thread makes true, checking it as events come in."""
    event = threading.Event()
    while not predicate():
        if event.wait(0.01) or timeout <= 0:
            return predicate()
        timeout -= 0.01
    return True


class Client:
    """A test node that publishes shapes and collects what the planner publishes."""

    def __init__(self, ros):
        self.node = ros.node('planner_test_client')
        self.current_pub = self.node.create_publisher(Path, 'current_shape', RELIABLE)
        self.target_pub = self.node.create_publisher(Path, 'target_shape', RELIABLE)
        self.diagnostics = Collector()
        self.trajectories = Collector()
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics,
                                      RELIABLE)
        self.node.create_subscription(MultiDOFJointTrajectory, 'planned_trajectory',
                                      self.trajectories, LATCHED)

    def statuses(self, name='scope_planner: plan'):
        return [s for array in self.diagnostics.messages for s in array.status
                if s.name == name]

    def set_current(self, planner, current, frame='world'):
        """Publish the current shape until the planner has it."""
        assert wait_until(lambda: self.current_pub.get_subscription_count() > 0)
        path = messages.shape_to_path(np.asarray(current), Header(frame_id=frame))
        planner.current = None
        assert wait_until(lambda: self.current_pub.publish(path) or planner.current)

    def publish_target(self, target, frame='world'):
        """Publish a target (points (M, 2) or (M, 3)) once; return the status count before."""
        assert wait_until(lambda: self.target_pub.get_subscription_count() > 0)
        count = len(self.statuses())
        self.target_pub.publish(
            messages.shape_to_path(np.asarray(target), Header(frame_id=frame)))
        return count

    def send(self, planner, current=None, target=None, frame='world', target_frame=None):
        """Publish the current shape (if given), then the target; return its outcome."""
        if current is not None:
            self.set_current(planner, current, frame)
        count = self.publish_target(target, frame if target_frame is None else target_frame)
        assert self.diagnostics.wait_for(
            lambda _: len(self.statuses()) > count), 'no outcome on /diagnostics'
        return self.statuses()[count]


@pytest.fixture
def planner(ros):
    return ros.add(PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('step_duration', value=0.01)]))


def test_parameters_are_declared_with_descriptions_and_ranges(ros, planner):
    for spec in planner_node.PARAMETERS:
        descriptor = planner.describe_parameter(spec.name)
        assert descriptor.description == spec.description
    assert planner.describe_parameter('num_points').integer_range[0].from_value == 3
    assert planner.describe_parameter('w_smooth').floating_point_range[0].from_value > 0.0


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
    assert planner.param('guide') == 'linear' and planner.param('num_points') == 20
    assert set_parameter(ros, 'num_steps', 9).successful
    assert planner.param('num_steps') == 9


def test_a_plan_goes_out_on_every_topic_and_reaches_a_late_subscriber(ros, planner):
    client = Client(ros)
    start, target = tasks.task('U->QSW')
    status = client.send(planner, start, target, frame='table')
    assert status.level == DiagnosticStatus.OK, status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values['status'] == 'optimal'
    assert float(values['max_length_error_m']) == pytest.approx(
        planner.plan.max_length_error, abs=1e-6)

    late = Collector()
    grippers = Collector()
    markers = Collector()
    node = ros.node('late_subscriber')
    node.create_subscription(MultiDOFJointTrajectory, 'planned_trajectory', late, LATCHED)
    node.create_subscription(MultiDOFJointTrajectory, 'gripper_trajectory', grippers, LATCHED)
    node.create_subscription(MarkerArray, 'planned_shapes', markers, LATCHED)
    assert late.wait_for() and grippers.wait_for() and markers.wait_for()

    msg = late.messages[-1]
    assert msg.header.frame_id == 'table'
    assert msg.joint_names == [f'node_{i}' for i in range(20)]
    trajectory, times = messages.trajectory_from_msg(msg)
    np.testing.assert_allclose(times, 0.01 * np.arange(20))
    np.testing.assert_allclose(trajectory[0], start, atol=1e-5)  # resampled
    np.testing.assert_allclose(trajectory[-1], target, atol=1e-5)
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
    assert client.diagnostics.wait_for(lambda _: client.statuses('scope_planner: state'))
    waiting = client.statuses('scope_planner: state')[-1]
    assert waiting.level == DiagnosticStatus.WARN
    assert waiting.message == 'waiting for current_shape'
    start, target = tasks.task('I->S')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    assert client.diagnostics.wait_for(lambda _: client.statuses('scope_planner: state')[-1]
                                       .message == 'ready')
    values = {kv.key: kv.value for kv in client.statuses('scope_planner: state')[-1].values}
    assert values['plans'] == '1' and values['current_shape_points'] == '20'


@pytest.mark.parametrize('method, guide', [('scope', 'angle'), ('energy', 'linear'),
                                           ('scope_inextensible', 'linear')])
def test_the_guide_and_the_method_are_selectable(ros, method, guide):
    planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('step_duration', value=0.01), Parameter('num_points', value=10),
        Parameter('method', value=method), Parameter('guide', value=guide)]))
    client = Client(ros)
    start, target = tasks.task('QSW->HSW', 10)
    status = client.send(planner, start, target)
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == DiagnosticStatus.OK, status.message
    assert values['method'] == method
    assert values['solve_path'].startswith(
        {'energy': 'energy', 'scope': 'closed_form'}.get(method, 'closed_form+inextensible'))
    if method == 'scope':
        # The node's plan is the core's with this guide, and not the one with the other.
        plans = {name: scope.ScopePlanner().plan(start, target, 20, guide=make(
            start, target, 20)).trajectory for name, make in guides.GUIDES.items()}
        np.testing.assert_allclose(planner.plan.trajectory, plans[guide], atol=1e-5)
        assert np.abs(planner.plan.trajectory - plans['linear']).max() > 1e-3
    elif method == 'energy':
        assert np.abs(planner.plan.trajectory[-1] - target).mean() < 5e-3
    else:
        assert planner.plan.max_length_error < 1e-3 < float(scope.ScopePlanner().plan(
            start, target, 20).max_length_error)
