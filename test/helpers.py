"""Helpers the test modules share: waiting, collecting messages, a client of the planner."""

import threading
import time

import numpy as np

WAIT = 20.0
"""Seconds any test waits for a condition before failing (a bound, never a sleep)."""


def wait_until(predicate, timeout=WAIT):
    """Wait for a condition another thread makes true; return whether it held in time."""
    deadline = time.monotonic() + timeout
    poll = threading.Event()
    while not predicate():
        if time.monotonic() >= deadline:
            return bool(predicate())
        poll.wait(0.005)
    return True


class Collector:
    """Collects messages of one topic; tests wait on a predicate over what has arrived."""

    def __init__(self):
        self.messages = []
        self._condition = threading.Condition()

    def __call__(self, msg):
        with self._condition:
            self.messages.append(msg)
            self._condition.notify_all()

    def wait_for(self, predicate=lambda messages: len(messages) > 0, timeout=WAIT):
        """Wait until ``predicate(messages)`` holds; return whether it did."""
        with self._condition:
            return self._condition.wait_for(lambda: predicate(self.messages), timeout)


def random_shape(rng, num_points, segment_length):
    """Return a random planar chain (N, 2) with every segment ``segment_length`` long."""
    turns = np.cumsum(rng.normal(0.0, 0.3, num_points - 1)) + rng.uniform(-np.pi, np.pi)
    steps = segment_length * np.column_stack([np.cos(turns), np.sin(turns)])
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)]) + rng.normal(0.0, 0.1, 2)


def status_values(status):
    """Return a DiagnosticStatus's key-value pairs as a dict."""
    return {kv.key: kv.value for kv in status.values}


def make_planner(ros, solver=None, **overrides):
    """Add a planner node to the harness with parameter overrides (step_duration 0.01 s)."""
    from rclpy.parameter import Parameter
    from scope_ros.ros.planner_node import PlannerNode
    overrides.setdefault('step_duration', 0.01)
    # Tests publish a current shape once and plan from it for a while: no age limit unless
    # the test is about it.
    overrides.setdefault('max_shape_age', 0.0)
    return ros.add(PlannerNode(solver=solver, context=ros.context, parameter_overrides=[
        Parameter(name, value=value) for name, value in overrides.items()]))


def at_rest_within(target, tolerance):
    """Predicate on Path messages: the last two shapes are equal and within ``tolerance``."""
    from scope_ros.core import shapes
    from scope_ros.ros import messages

    def check(paths):
        if len(paths) < 2:
            return False
        last, previous = (messages.path_to_points(p)[:, :2] for p in paths[-2:])
        return (last.shape == target.shape and np.array_equal(last, previous)
                and shapes.shape_error(last, target).worst <= tolerance)
    return check


class Client:
    """A test node that publishes shapes and collects what the planner publishes."""

    def __init__(self, ros):
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Path
        from scope_ros.ros import interface
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        self.node = ros.node('planner_test_client')
        self.current_pub = self.node.create_publisher(Path, interface.CURRENT_SHAPE,
                                                      interface.RELIABLE)
        self.target_pub = self.node.create_publisher(Path, interface.TARGET_SHAPE,
                                                     interface.REQUESTS)
        self.diagnostics = Collector()
        self.trajectories = Collector()
        self.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self.diagnostics,
                                      interface.REQUESTS)
        self.node.create_subscription(MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY,
                                      self.trajectories, interface.LATCHED)

    def statuses(self, name=None):
        """Return every status of one name (the per-request plan status by default)."""
        from scope_ros.ros import interface
        name = name or interface.PLAN_STATUS
        return [s for array in self.diagnostics.messages for s in array.status
                if s.name == name]

    def path(self, points, frame='world'):
        """Return points (M, 2) or (M, 3) as a Path in ``frame``."""
        from scope_ros.ros import messages
        from std_msgs.msg import Header
        return messages.shape_to_path(np.asarray(points, dtype=float), Header(frame_id=frame))

    def set_current(self, planner, current, frame='world'):
        """Publish the current shape until the planner holds exactly these points."""
        assert wait_until(lambda: self.current_pub.get_subscription_count() > 0)
        path = self.path(current, frame)
        expected = np.asarray(current, dtype=float)

        def held():
            self.current_pub.publish(path)
            now = planner.current_shape()
            return now is not None and np.array_equal(now[:, :expected.shape[1]], expected)
        assert wait_until(held), 'the planner did not take the current shape'

    def publish_target(self, target, frame='world'):
        """Publish a target (points (M, 2) or (M, 3)) once; return the status count before."""
        assert wait_until(lambda: self.target_pub.get_subscription_count() > 0)
        count = len(self.statuses())
        self.target_pub.publish(self.path(target, frame))
        return count

    def send(self, planner, current=None, target=None, frame='world', target_frame=None):
        """Publish the current shape (if given), then the target; return its outcome."""
        if current is not None:
            self.set_current(planner, current, frame)
        count = self.publish_target(target, frame if target_frame is None else target_frame)
        assert self.diagnostics.wait_for(
            lambda _: len(self.statuses()) > count), 'no outcome on /diagnostics'
        return self.statuses()[count]


class GatedSolver:
    """
    Solves with the package's methods, but holds the jobs ``hold(job)`` picks until released.

    Stands in for a slow solve (the energy baseline takes about a second, or thirty on a loaded
    machine) without depending on how long anything takes.
    """

    def __init__(self, hold=lambda job: True):
        from scope_ros.planning.methods import Methods
        self.methods = Methods()
        self.hold = hold
        self.held = Collector()
        self._release = threading.Event()

    def solve(self, job):
        """Hold the job if it is picked, then plan it."""
        if self.hold(job):
            self.held(job)
            assert self._release.wait(WAIT), 'the test never released the solver'
        return self.methods.solve(job)

    def release(self):
        """Let every held job, and every later one, through."""
        self._release.set()


class Loop:
    """A test node watching the loop: shapes, plans and both grippers' waypoints."""

    def __init__(self, ros, name):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path
        from rclpy.qos import qos_profile_sensor_data
        from scope_ros.ros import interface
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        self.node = ros.node(name)
        self.current, self.plans = Collector(), Collector()
        self.waypoints = [Collector() for _ in interface.GRIPPERS]
        self.node.create_subscription(Path, interface.CURRENT_SHAPE, self.current,
                                      qos_profile_sensor_data)
        self.node.create_subscription(MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY,
                                      self.plans, interface.LATCHED)
        for side, collector in zip(interface.GRIPPERS, self.waypoints):
            self.node.create_subscription(PoseStamped, interface.waypoint_topic(side),
                                          collector, interface.RELIABLE)
        self.target_pub = self.node.create_publisher(Path, interface.TARGET_SHAPE,
                                                     interface.RELIABLE)

    def send(self, planner, target):
        """Publish the target once the planner has a current shape."""
        from scope_ros.ros import messages
        from std_msgs.msg import Header
        assert wait_until(lambda: planner.current_shape() is not None
                          and self.target_pub.get_subscription_count() > 0)
        self.target_pub.publish(messages.shape_to_path(target, Header(frame_id='world')))

    def shape(self):
        """Return the last shape the mock published, (N, 2)."""
        from scope_ros.ros import messages
        return messages.path_to_points(self.current.messages[-1])[:, :2]
