"""
The mock gripper (``ros2 run scope_ros mock_gripper``): a simulated two-gripper robot.

Holds a cable, follows the planner's streamed waypoints at a bounded speed, and publishes the
cable's shape on ``current_shape`` at a fixed rate, closing the loop with the planner.
"""

import sys

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from scope_ros.core import request
from scope_ros.planning.parameters import Spec
from scope_ros.ros import interface, messages, runner
from scope_ros.ros.interface import LATCHED, RELIABLE
from scope_ros.ros.parameters import declare
from scope_ros.sim import tasks
from scope_ros.sim.cables import CABLE_MODELS
from scope_ros.sim.gripper_sim import MockGripper, SIDES
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory

NODE_NAME = interface.MOCK_GRIPPER_NODE

PARAMETERS = (
    Spec('initial_shape', 'QSW', 'benchmark shape the cable starts in (ignored if '
         'initial_points is set)', choices=tasks.SHAPE_NAMES),
    Spec('initial_placement', 'start', "placement of the benchmark shape: 'start' (mirrored "
         "in y), 'target' (shifted +0.1 m in x) or 'none'",
         choices=('start', 'target', 'none')),
    Spec('initial_points', [0.0], 'initial shape as a flat list x0, y0, x1, y1, ... (m; '
         'x0, y0, z0, ... with dimension 3); [0.0] = use initial_shape'),
    Spec('dimension', 2, '2: a planar cable at plane_z; 3: a cable in space (the ideal model '
         'or mujoco_air)', 2, 3),
    Spec('num_points', 20, 'nodes of the benchmark shape', 3, 500),
    Spec('max_speed', 0.2, 'largest gripper speed (m/s)', 1e-4, 10.0),
    Spec('publish_rate', 20.0, 'rate (Hz) of the simulation and of current_shape', 0.1, 1000.0),
    Spec('frame_id', 'world', 'frame of the published current_shape'),
    Spec('plane_z', 0.0, 'z (m) of the plane the cable lies in', -100.0, 100.0),
    Spec('cable_model', 'ideal', "ideal (the cable takes the planned shape at the grippers' "
         'progress), elastic_rod (a quasi-static discrete elastic rod clamped by the grippers) '
         "mujoco (MuJoCo's elastic cable, inextensible, in time: the independent physics) or "
         'mujoco_air (that cable in the air, hanging under gravity from the grippers; '
         'dimension 3)',
         choices=tuple(CABLE_MODELS)),
    Spec('stretch_stiffness', 4.8491e3, "elastic rod: K_s * l_s (N), the baseline's by default",
         1e-3, 1e9),
    Spec('bend_stiffness', 0.0447, "elastic rod and mujoco: the cable's EI (N m^2), the "
         "baseline's by default (thin cables: 1e-3 to 5e-3)", 1e-9, 1e6),
    Spec('rod_subdivisions', 3, 'elastic rod and mujoco: links per cable segment (1: the '
         "baseline's rod; more: a finer, truer cable)", 1, 10),
    Spec('table', False, 'mujoco: the cable lies on a table, with gravity and friction (false: '
         'planar, frictionless, no gravity)'),
    Spec('friction', 0.5, "mujoco on the table: the table's sliding friction coefficient",
         0.0, 5.0),
    Spec('linear_density', 0.1, "mujoco: the cable's mass per length (kg/m; the planner's "
         'own in the air is 0.05)', 1e-4, 10.0),
    Spec('radius', 0.005, "mujoco: the cable's radius (m)", 1e-4, 0.1),
    Spec('damping', 0.03, "mujoco: the cable's bending damping (s)", 0.0, 10.0),
    Spec('shape_noise', 0.0, 'standard deviation (m) of the noise added to each published '
         "coordinate, as a tracker's; 0 = none", 0.0, 0.1),
    Spec('noise_seed', 0, "the noise's seed (0: a fresh one each start)", 0, 2 ** 31 - 1),
    Spec('workspace', [-10.0, 10.0, -10.0, 10.0], 'reachable box of the grippers: xmin, xmax, '
         'ymin, ymax (m); waypoints outside are clamped, with a warning'),
)


ENGINE_REPORT_NS = 10_000_000_000
"""MuJoCo's warnings are logged at most this often (ns), with their count."""


def initial_shape(initial_points, name, placement, num_points, dimension=2, plane_z=0.0):
    """Return the cable's initial shape (N, d) from the node's parameters."""
    if len(initial_points) > 1:
        return request.points_from_flat(initial_points, dimension, 'initial_points')
    shape = tasks.benchmark_shape(name, num_points, placement)
    if dimension == 3:
        shape = np.column_stack([shape, np.full(len(shape), plane_z)])
    return shape


def cable_options(values):
    """Return the cable model's options from the node's parameter values."""
    model = values['cable_model']
    if model == 'elastic_rod':
        return {'stretch_stiffness': values['stretch_stiffness'],
                'bend_stiffness': values['bend_stiffness'],
                'subdivisions': values['rod_subdivisions']}
    if model == 'mujoco':
        return {name: values[name] for name in ('bend_stiffness', 'linear_density', 'radius',
                                                'damping', 'friction', 'table')} | {
            'subdivisions': values['rod_subdivisions']}
    if model == 'mujoco_air':
        return {name: values[name] for name in ('bend_stiffness', 'linear_density', 'radius',
                                                'damping')} | {
            'subdivisions': values['rod_subdivisions']}
    return {}


class MockGripperNode(Node):
    """Simulates two grippers and the cable they hold; publishes ``current_shape``."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        values = declare(self, PARAMETERS)
        if (values['cable_model'] == 'mujoco_air') != (values['dimension'] == 3) and (
                values['cable_model'] != 'ideal'):
            raise ValueError(f'cable_model {values["cable_model"]} takes dimension '
                             f'{3 if values["cable_model"] == "mujoco_air" else 2}, got '
                             f'{values["dimension"]}')
        shape = initial_shape(values['initial_points'], values['initial_shape'],
                              values['initial_placement'], values['num_points'],
                              values['dimension'], values['plane_z'])
        workspace = request.points_from_flat(values['workspace'], 2, 'workspace')
        if workspace.shape != (2, 2) or np.any(workspace[:, 0] >= workspace[:, 1]):
            raise ValueError(f'workspace must be xmin, xmax, ymin, ymax with min < max, got '
                             f'{values["workspace"]}')
        if shape.shape[1] == 3:     # the box bounds x and y; z is free
            workspace = np.vstack([workspace, [-np.inf, np.inf]])
        self.sim = MockGripper(shape, values['max_speed'], values['cable_model'], workspace,
                               values['shape_noise'], values['noise_seed'] or None,
                               **cable_options(values))
        self.shape_pub = self.create_publisher(Path, interface.CURRENT_SHAPE, RELIABLE)
        self.create_subscription(MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY,
                                 self._on_plan, LATCHED)
        for side in SIDES:
            self.create_subscription(
                PoseStamped, interface.waypoint_topic(side),
                lambda msg, side=side: self._on_waypoint(side, msg),
                QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self._last_tick = self.get_clock().now()
        self.started_ns = self._last_tick.nanoseconds
        self.ignored_plans = 0
        self._engine_seen, self._engine_logged_ns = 0, -ENGINE_REPORT_NS
        self.timer = self.create_timer(1.0 / values['publish_rate'], self._tick)
        self.get_logger().info(
            f'mock gripper holding a {shape.shape[0]}-node cable, model '
            f'{values["cable_model"]}, max speed {values["max_speed"]} m/s')

    def _on_plan(self, msg):
        stamp = messages.time_nanoseconds(msg.header.stamp)
        if stamp < self.started_ns:
            # A latched plan from before this mock started (a restarted driver): the robot
            # must not execute a motion nobody asked it for now.
            self.ignored_plans += 1
            self.get_logger().warning(
                f'plan ignored: stamped {(self.started_ns - stamp) * 1e-9:.1f} s before this '
                'mock gripper started')
            return
        trajectory, times = messages.trajectory_from_msg(msg, self.sim.shape.shape[1])
        try:
            self.sim.set_plan(trajectory, messages.time_nanoseconds(msg.header.stamp), times)
        except ValueError as error:
            self.get_logger().error(f'plan ignored: {error}')

    def _on_waypoint(self, side, msg):
        if messages.time_nanoseconds(msg.header.stamp) < self.started_ns:
            return                          # of a plan from before this mock started
        position = [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z]
        q = msg.pose.orientation
        self.sim.add_waypoint(side, position[:self.sim.shape.shape[1]], [q.x, q.y, q.z, q.w],
                              messages.time_nanoseconds(msg.header.stamp))

    def _report_engine(self, now_ns):
        """Log MuJoCo's own warnings (kept, not printed, by the sim), at most every 10 s."""
        from scope_ros.sim.mujoco_cable import ENGINE_MESSAGES
        fresh = len(ENGINE_MESSAGES) - self._engine_seen
        if fresh > 0 and now_ns - self._engine_logged_ns >= ENGINE_REPORT_NS:
            message = ENGINE_MESSAGES[-1].splitlines()[0]
            self.get_logger().warning(f'MuJoCo warned {fresh} times, last: {message}')
            self._engine_seen, self._engine_logged_ns = len(ENGINE_MESSAGES), now_ns

    def _tick(self):
        now = self.get_clock().now()
        dt = (now - self._last_tick).nanoseconds * 1e-9
        self._last_tick = now
        self.sim.advance(max(dt, 0.0))
        shape = self.sim.observed()
        for warning in self.sim.warnings:
            self.get_logger().warning(warning)
        self.sim.warnings.clear()
        self._report_engine(now.nanoseconds)
        header = Header(frame_id=self.get_parameter('frame_id').value, stamp=now.to_msg())
        self.shape_pub.publish(
            messages.shape_to_path(shape, header, self.get_parameter('plane_z').value))


def main(args=None):
    """Run the mock gripper until shut down."""
    return runner.run(MockGripperNode, args)


if __name__ == '__main__':
    sys.exit(main())
