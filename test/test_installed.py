"""
What ``ros2 run`` uses after ``colcon build``: the installed executables, found by ament index.

Run after ``make build`` (``make test`` does it), with ``install/setup.bash`` sourced so that
AMENT_PREFIX_PATH holds the package, as on a ROS machine.
"""

import ast
import os
import signal
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix, get_package_share_directory
from ament_index_python.packages import PackageNotFoundError
from diagnostic_msgs.msg import DiagnosticArray
from helpers import Collector, WAIT
from nav_msgs.msg import Path
import numpy as np
import pytest
from scope_ros.ros import interface, messages
from scope_ros.ros.interface import LATCHED, RELIABLE
from scope_ros.sim import tasks
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory

EXECUTABLES = ('planner', 'mock_gripper', 'send_target', 'demo', 'benchmark')


@pytest.fixture(scope='module')
def prefix():
    try:
        return get_package_prefix('scope_ros')
    except PackageNotFoundError:
        pytest.fail('scope_ros is not in the ament index: run `make test` (colcon build, then '
                    'source install/setup.bash) so that AMENT_PREFIX_PATH holds it')


@pytest.mark.parametrize('name', EXECUTABLES)
def test_the_executables_are_where_ros2_run_looks(prefix, name):
    path = os.path.join(prefix, 'lib', 'scope_ros', name)
    assert os.path.isfile(path) and os.access(path, os.X_OK), path
    # colcon leaves a script of an earlier build in place: the installed package must name it.
    from importlib.metadata import distribution
    scripts = {entry.name for entry in distribution('scope_ros').entry_points
               if entry.group == 'console_scripts'}
    assert name in scripts, f'{path} is left from an earlier build, not installed by this one'


def test_the_package_share_holds_package_xml_the_config_and_the_launch_file():
    share = get_package_share_directory('scope_ros')
    # colcon's record of what its last build installed (a file an earlier build left stays).
    workspace = os.path.dirname(os.path.dirname(get_package_prefix('scope_ros')))
    with open(os.path.join(workspace, 'build', 'scope_ros', 'install.log'),
              encoding='utf-8') as stream:
        installed = set(stream.read().split())
    for name in ('package.xml', 'config/planner.yaml', 'config/mock_gripper.yaml',
                 'config/scope_ros.rviz',
                 'launch/scope_ros.launch.py'):
        assert os.path.isfile(os.path.join(share, name)), name
        assert os.path.join(share, name) in installed, f'{name} is not installed by this build'


def test_the_launch_file_compiles_and_names_what_is_installed(prefix):
    # launch is not on PyPI: the file is read, compiled and checked for what it names.
    share = get_package_share_directory('scope_ros')
    path = os.path.join(share, 'launch', 'scope_ros.launch.py')
    with open(path, encoding='utf-8') as stream:
        source = stream.read()
    tree = ast.parse(source, path)
    compile(tree, path, 'exec')
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)]
    nodes = [{k.arg: k.value.value for k in call.keywords if isinstance(k.value, ast.Constant)}
             for call in calls if getattr(call.func, 'id', '') == 'Node']
    assert [n['executable'] for n in nodes] == ['planner', 'mock_gripper', 'rviz2']
    for node in nodes[:2]:
        assert node['package'] == 'scope_ros'
        assert os.access(os.path.join(prefix, 'lib', 'scope_ros', node['executable']), os.X_OK)
    assert nodes[2]['package'] == 'rviz2'
    files = [node.value for node in ast.walk(tree) if isinstance(node, ast.Constant)
             and str(node.value).endswith(('.yaml', '.rviz'))]
    assert sorted(files) == ['mock_gripper.yaml', 'planner.yaml', 'scope_ros.rviz']
    for name in files:
        assert os.path.isfile(os.path.join(share, 'config', name)), name
    arguments = [call.args[0].value for call in calls
                 if getattr(call.func, 'id', '') == 'DeclareLaunchArgument']
    assert arguments == ['planner_params', 'mock_params', 'use_mock', 'rviz']


def test_the_installed_planner_comes_up_and_plans_a_target_from_send_target(ros, prefix):
    lib = os.path.join(prefix, 'lib', 'scope_ros')
    share = get_package_share_directory('scope_ros')
    planner = subprocess.Popen(
        [os.path.join(lib, 'planner'), '--ros-args', '--params-file',
         os.path.join(share, 'config', 'planner.yaml'), '-p', 'step_duration:=0.01'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        node = ros.node('installed_test')
        plans, diagnostics = Collector(), Collector()
        node.create_subscription(MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY, plans,
                                 LATCHED)
        node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, diagnostics, RELIABLE)
        start, target = tasks.task('QSW->HSW')
        current_pub = node.create_publisher(Path, interface.CURRENT_SHAPE, RELIABLE)
        path = messages.shape_to_path(start, Header(frame_id='world'))
        # Stand in for a robot's perception: the current shape at 20 Hz.
        node.create_timer(0.05, lambda: current_pub.publish(path))
        assert diagnostics.wait_for(lambda arrays: any(
            s.name == interface.STATE_STATUS and s.message == 'ready'
            for a in arrays for s in a.status)), 'the planner never had a current shape'
        sent = subprocess.run(
            [os.path.join(lib, 'send_target'), '--shape', 'HSW', '--timeout', str(WAIT)],
            capture_output=True, text=True, timeout=3 * WAIT)
        assert sent.returncode == 0, sent.stdout + sent.stderr
        assert 'send_target: planned (' in sent.stdout
        assert plans.wait_for()
        trajectory, _ = messages.trajectory_from_msg(plans.messages[-1])
        np.testing.assert_array_equal(trajectory[-1], target)
    finally:
        planner.send_signal(signal.SIGINT)
        output, _ = planner.communicate(timeout=WAIT)
    assert planner.returncode == 0, output
    assert 'target 1: planned' in output


def test_send_target_refuses_a_missing_file_before_touching_ros(prefix, tmp_path):
    sent = subprocess.run(
        [os.path.join(prefix, 'lib', 'scope_ros', 'send_target'), '--file',
         str(tmp_path / 'nowhere.csv')], capture_output=True, text=True, timeout=WAIT)
    assert sent.returncode == 1 and 'No such file' in sent.stderr
    assert 'Traceback' not in sent.stderr and sent.stderr.startswith('send_target: ')


@pytest.mark.parametrize('arguments, says', [
    (['-p', 'num_points:=2.5'], "parameter 'num_points' to '2.5' of type 'DOUBLE', expecting "
                                "type 'INTEGER'"),
    (['-p', 'step_duration:=1'], "parameter 'step_duration' to '1' of type 'INTEGER', "
                                 "expecting type 'DOUBLE'"),
    (['-p', 'num_points:=2'], 'Parameter num_points out of range. Min: 3, Max: 500'),
    (['--params-file', '{missing}'], "Couldn't parse params file"),
    (['--params-file', '{malformed}'], "Couldn't parse params file"),
    (['--params-file', '{wrong_type}'], "parameter 'num_points' to 'twenty' of type 'STRING'"),
], ids=['wrong type', 'int for a double', 'out of range', 'missing file', 'malformed file',
        'wrong type in a file'])
def test_a_planner_that_cannot_start_says_why_in_one_line(prefix, tmp_path, arguments, says):
    files = {'missing': tmp_path / 'nowhere.yaml', 'malformed': tmp_path / 'bad.yaml',
             'wrong_type': tmp_path / 'type.yaml'}
    files['malformed'].write_text('scope_planner:\n  ros__parameters:\n    num_points: [1, 2\n')
    files['wrong_type'].write_text('scope_planner:\n  ros__parameters:\n    num_points: twenty\n')
    arguments = [a.format(**{k: str(v) for k, v in files.items()}) for a in arguments]
    done = subprocess.run([os.path.join(prefix, 'lib', 'scope_ros', 'planner'), '--ros-args',
                           *arguments], capture_output=True, text=True, timeout=WAIT)
    ours = [line for line in done.stderr.splitlines() if 'cannot start' in line]
    assert done.returncode == 1, done.stderr
    assert 'Traceback' not in done.stderr and len(ours) == 1, done.stderr
    assert ours[0].startswith('PlannerNode: cannot start: ') and says in ours[0]


@pytest.mark.parametrize('presses', (1, 2))
def test_ctrl_c_during_a_long_solve_exits_at_once_without_a_traceback(ros, prefix, presses):
    planner = subprocess.Popen([os.path.join(prefix, 'lib', 'scope_ros', 'planner'),
                                '--ros-args', '-p', 'method:=energy', '-p', 'num_points:=60'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        node = ros.node(f'ctrl_c_test_{presses}')
        current = node.create_publisher(Path, interface.CURRENT_SHAPE, RELIABLE)
        targets = node.create_publisher(Path, interface.TARGET_SHAPE, interface.REQUESTS)
        diagnostics = Collector()
        node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, diagnostics,
                                 interface.REQUESTS)
        start, target = tasks.task('I->S', 60)     # the baseline at 60 nodes: many seconds

        def state(predicate):
            return any(s.name == interface.STATE_STATUS and predicate(s)
                       for array in diagnostics.messages for s in array.status)
        start_path = messages.shape_to_path(start, Header(frame_id='world'))
        assert diagnostics.wait_for(lambda _: current.publish(start_path) or state(
            lambda s: s.message == 'ready'))
        targets.publish(messages.shape_to_path(target, Header(frame_id='world')))
        assert diagnostics.wait_for(lambda _: state(lambda s: any(
            kv.key == 'solving' and kv.value == 'True' for kv in s.values)))
        began = time.monotonic()
        for _ in range(presses):
            planner.send_signal(signal.SIGINT)
        while presses == 2 and planner.poll() is None and time.monotonic() - began < WAIT:
            # Ctrl-C again while it shuts down (after the first one was taken), till it exits.
            try:
                planner.wait(timeout=0.05)
            except subprocess.TimeoutExpired:
                planner.send_signal(signal.SIGINT)
        planner.wait(timeout=WAIT)
        took = time.monotonic() - began
    finally:
        if planner.poll() is None:
            planner.kill()
        _, errors = planner.communicate(timeout=WAIT)
    print(f'Ctrl-C x{presses} during a solve: exit {planner.returncode} after {took:.2f} s')
    assert planner.returncode == 0 and 'Traceback' not in errors, errors
    # It waits at most a second for the solve, not for it to end (many seconds).
    assert took < 5.0


CAUGHT_PUBLISHING = """
import rclpy
from rclpy.node import Node
from std_msgs.msg import String
from scope_ros.ros import runner


class Caught(Node):
    def __init__(self):
        super().__init__('caught_publishing')
        self.publisher = self.create_publisher(String, 'chatter', 10)
        self.create_timer(0.01, self.tick)

    def tick(self):
        if {shut_down}:
            rclpy.shutdown()        # what rclpy's SIGINT handler does, under the callback
            self.publisher.publish(String(data='late'))
        else:
            raise ZeroDivisionError('a bug in a callback')


runner.run(Caught)
"""


@pytest.mark.parametrize('shut_down', (True, False), ids=('shut down', 'a bug'))
def test_a_callback_the_shutdown_caught_publishing_ends_the_process_quietly(shut_down):
    # Ctrl-C while a callback publishes: rclpy's signal handler shuts the context down and the
    # publish fails ("publisher's context is invalid"); that is the shutdown, exit 0 and no
    # traceback (benchmark --shutdown: 43 tracebacks in 60 Ctrl-Cs after large scope plans).
    # A callback's own bug still ends the process with its traceback.
    done = subprocess.run([sys.executable, '-c', CAUGHT_PUBLISHING.format(shut_down=shut_down)],
                          capture_output=True, text=True, timeout=WAIT)
    if shut_down:
        assert done.returncode == 0 and 'Traceback' not in done.stderr, done.stderr
    else:
        assert done.returncode != 0 and 'ZeroDivisionError' in done.stderr, done.stderr


def test_misspelt_parameter_names_are_named_in_a_warning(prefix):
    planner = subprocess.Popen([os.path.join(prefix, 'lib', 'scope_ros', 'planner'),
                                '--ros-args', '-p', 'num_point:=30', '-p', 'methd:=energy',
                                '-p', 'num_steps:=7'],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        # The warning comes before the ready line: read up to it (or to the end, if it died).
        for line in planner.stdout:
            lines.append(line)
            if 'SCOPE planner ready' in line:
                break
        planner.send_signal(signal.SIGINT)
        rest, _ = planner.communicate(timeout=WAIT)
    finally:
        if planner.poll() is None:
            planner.kill()
    output = ''.join(lines) + rest
    assert planner.returncode == 0, output
    warnings = [line for line in lines if 'unknown parameters ignored' in line]
    assert len(warnings) == 1, output
    assert 'methd (did you mean method?)' in warnings[0]
    assert 'num_point (did you mean num_points?)' in warnings[0]
    assert 'num_steps' not in warnings[0]
