"""
The SCOPE planning node (``ros2 run scope_ros planner``): shapes in, timed plans out.

Subscribes ``current_shape`` and ``target_shape`` (nav_msgs/Path). Every target is planned from
the latest current shape; the plan goes out as ``planned_trajectory`` (latched),
``planned_shapes`` (RViz), ``gripper_trajectory``, and as waypoints streamed on
``left_gripper/waypoint`` and ``right_gripper/waypoint`` one step at a time. The outcome of every
request, planned or refused and why, goes to ``/diagnostics`` and the log.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile
from rclpy.qos import ReliabilityPolicy
from scope_ros import energy, messages, node_runner, request
from scope_ros.guides import GUIDES
from scope_ros.node_parameters import declare, Spec
from scope_ros.scope import ScopePlanner
from scope_ros.shapes import ShapeError
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'scope_planner'

PARAMETERS = (
    Spec('num_points', 20, 'N: nodes per shape; both input shapes are resampled to it', 3, 500),
    Spec('num_steps', 20, 'T: shapes per plan, start and target included', 3, 500),
    Spec('step_duration', 0.5, 'seconds between planned shapes (and streamed waypoints)',
         0.001, 60.0),
    Spec('w_smooth', 1.0, 'w1: weight of the smoothness term S', 1e-6, 1e6),
    Spec('w_guide', 0.1, 'w2: weight of the guide term M', 0.0, 1e6),
    Spec('length_tolerance', 0.01,
         'largest difference (m) between the target length and the cable length', 0.0, 1.0),
    Spec('guide', 'linear', 'SCOPE guide: linear (interpolation of every node) or angle '
         '(segment angles turned from start to target)', choices=tuple(GUIDES)),
    Spec('method', 'scope', 'planning method: scope (the convex problem) or energy (the '
         'energy-based baseline, for comparison; planar, seconds per plan)',
         choices=('scope', 'energy')),
    Spec('solver_time_limit', 0.0, 'Clarabel time limit per plan (s); 0 = none', 0.0, 3600.0),
)

LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)


class PlannerNode(Node):
    """Plans every target from the latest current shape and streams the grippers' waypoints."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        declare(self, PARAMETERS)
        self.scope = ScopePlanner()
        self.current = None
        self.plan = None
        self.requests = 0
        self.plans = 0
        self._stream = None
        self._stream_timer = None

        self.trajectory_pub = self.create_publisher(
            MultiDOFJointTrajectory, 'planned_trajectory', LATCHED)
        self.gripper_pub = self.create_publisher(
            MultiDOFJointTrajectory, 'gripper_trajectory', LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, 'planned_shapes', LATCHED)
        self.waypoint_pubs = {
            side: self.create_publisher(PoseStamped, f'{side}/waypoint', RELIABLE)
            for side in (messages.LEFT_GRIPPER, messages.RIGHT_GRIPPER)}
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        # Best effort accepts both reliable and best-effort publishers (e.g. a perception
        # node using sensor QoS); only the latest shape matters.
        self.create_subscription(Path, 'current_shape', self._on_current,
                                 qos_profile_sensor_data)
        self.create_subscription(Path, 'target_shape', self._on_target, RELIABLE)
        self._current_stamp = None
        self.create_timer(1.0, self._report_state)
        self.get_logger().info('SCOPE planner ready: waiting for current_shape and target_shape')

    def param(self, name):
        """Return the current value of a parameter."""
        return self.get_parameter(name).value

    def _on_current(self, msg):
        self.current = msg
        self._current_stamp = self.get_clock().now()

    def _report_state(self):
        # Like diagnostic_updater's 1 Hz status: whether the planner can plan right now.
        values = [('requests', self.requests), ('plans', self.plans),
                  ('streaming', self._stream is not None)]
        if self.current is None:
            status = messages.diagnostic_status(
                f'{NODE_NAME}: state', False, 'waiting for current_shape', values,
                hardware_id=self.get_fully_qualified_name())
            status.level = status.WARN
        else:
            age = (self.get_clock().now() - self._current_stamp).nanoseconds * 1e-9
            status = messages.diagnostic_status(
                f'{NODE_NAME}: state', True, 'ready', values + [
                    ('current_shape_points', len(self.current.poses)),
                    ('current_shape_age_s', f'{age:.3f}')],
                hardware_id=self.get_fully_qualified_name())
        self._publish_diagnostics(status)

    def _on_target(self, msg):
        self.requests += 1
        try:
            prepared, result, frame_id = self._solve(msg)
        except ValueError as error:  # ShapeError included: the request cannot be planned
            self._report(False, f'rejected: {error}')
            return
        values = [('solve_time_s', f'{result.solve_time:.6f}'), ('status', result.status),
                  ('method', self.param('method')), ('solve_path', result.solve_path),
                  ('compiled', result.compiled)]
        if not result.success:
            self._report(False, f'solver failed: {result.status}', values)
            return
        self.plan = result
        self.plans += 1
        self._publish(result, prepared, frame_id)
        self._report(True, 'planned', values + [
            ('max_length_error_m', f'{result.max_length_error:.6f}'),
            ('smoothness', f'{result.smoothness:.6f}'),
            ('cable_length_m', f'{result.cable_length:.6f}'),
            ('num_points', result.trajectory.shape[1]),
            ('num_steps', result.trajectory.shape[0])])

    def _solve(self, target_msg):
        """Validate and solve a request: (request, result, frame); ValueError if invalid."""
        current = self.current
        if current is None:
            raise ShapeError('no current_shape received yet: nothing to plan from')
        prepared = request.prepare(
            messages.path_to_points(current), messages.path_to_points(target_msg),
            self.param('num_points'), self.param('length_tolerance'))
        num_steps = self.param('num_steps')
        if self.param('method') == 'energy':
            result = energy.plan(prepared.start, prepared.target).to_plan_result(num_steps)
            return prepared, result, target_msg.header.frame_id or current.header.frame_id
        self.scope.w_smooth, self.scope.w_guide = self.param('w_smooth'), self.param('w_guide')
        options = {}
        if self.param('solver_time_limit') > 0.0:
            options['time_limit'] = self.param('solver_time_limit')
        guide = GUIDES[self.param('guide')](prepared.start, prepared.target, num_steps)
        result = self.scope.plan(prepared.start, prepared.target, num_steps, guide=guide,
                                 cable_length=prepared.cable_length, **options)
        return prepared, result, target_msg.header.frame_id or current.header.frame_id

    def _publish(self, result, prepared, frame_id):
        step = self.param('step_duration')
        stamp_ns = self.get_clock().now().nanoseconds
        header = Header(frame_id=frame_id, stamp=messages.time_from_nanoseconds(stamp_ns))
        z = prepared.plane_z
        trajectory = result.trajectory
        self.trajectory_pub.publish(messages.trajectory_to_msg(trajectory, header, step, z))
        self.gripper_pub.publish(
            messages.gripper_trajectory_to_msg(trajectory, header, step, z))
        self.markers_pub.publish(messages.shapes_to_markers(trajectory, header, z))
        positions, yaws = messages.gripper_poses(trajectory)
        self._start_stream(positions, yaws, frame_id, stamp_ns, step, z)

    def _start_stream(self, positions, yaws, frame_id, stamp_ns, step, plane_z):
        # A new plan replaces the stream of the old one: no stale waypoint after the switch.
        self._stop_stream()
        self._stream = {'positions': positions, 'yaws': yaws, 'frame_id': frame_id,
                        'stamp_ns': stamp_ns, 'step_ns': int(round(step * 1e9)),
                        'plane_z': plane_z, 'next': 0}
        self._send_waypoint()
        if self._stream is not None:
            self._stream_timer = self.create_timer(step, self._send_waypoint)

    def _stop_stream(self):
        if self._stream_timer is not None:
            self._stream_timer.cancel()
            self.destroy_timer(self._stream_timer)
        self._stream_timer = None
        self._stream = None

    def _send_waypoint(self):
        stream = self._stream
        if stream is None:
            return
        k = stream['next']
        # Each waypoint is stamped with the time it is due, plan stamp + k * step_duration,
        # so a follower can tell which planned step it belongs to.
        header = Header(frame_id=stream['frame_id'], stamp=messages.time_from_nanoseconds(
            stream['stamp_ns'] + k * stream['step_ns']))
        for j, side in enumerate((messages.LEFT_GRIPPER, messages.RIGHT_GRIPPER)):
            self.waypoint_pubs[side].publish(messages.waypoint_msg(
                stream['positions'][k, j], stream['yaws'][k, j], header, stream['plane_z']))
        stream['next'] = k + 1
        if stream['next'] >= len(stream['positions']):
            self._stop_stream()

    def _report(self, ok, message, values=()):
        values = [('request', self.requests)] + list(values)
        text = f'target {self.requests}: {message} ' + ' '.join(
            f'{k}={v}' for k, v in values[1:])
        # rclpy refuses a logging call site that changes severity: one call per severity.
        if ok:
            self.get_logger().info(text)
        else:
            self.get_logger().error(text)
        self._publish_diagnostics(messages.diagnostic_status(
            f'{NODE_NAME}: plan', ok, message, values,
            hardware_id=self.get_fully_qualified_name()))

    def _publish_diagnostics(self, status):
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)


def main(args=None):
    """Run the planner node until shut down."""
    return node_runner.run(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
