"""
The SCOPE planning node (``ros2 run scope_ros planner``): shapes in, timed plans out.

Subscribes ``current_shape`` and ``target_shape`` (nav_msgs/Path). Every target is planned from
the latest current shape; the plan goes out as ``planned_trajectory`` (latched),
``planned_shapes`` (RViz), ``gripper_trajectory``, and as waypoints streamed on
``left_gripper/waypoint`` and ``right_gripper/waypoint`` one step at a time. The outcome of every
request, planned or refused and why, goes to ``/diagnostics`` and the log.
"""

import collections
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile
from rclpy.qos import ReliabilityPolicy
from scope_ros import energy, messages, node_runner, request
from scope_ros.guides import GUIDES
from scope_ros.inextensible import InextensiblePlanner
from scope_ros.node_parameters import declare, Spec
from scope_ros.scope import PlanResult, ScopePlanner
from scope_ros.shapes import ShapeError
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'scope_planner'

PARAMETERS = (
    Spec('num_points', 20, 'N: nodes per shape; inputs of another size are resampled to it',
         3, 500),
    Spec('num_steps', 20, 'T: shapes per plan, start and target included', 3, 500),
    Spec('step_duration', 0.5, 'seconds between planned shapes (and streamed waypoints)',
         0.001, 60.0),
    Spec('w_smooth', 1.0, 'w1: weight of the smoothness term S', 1e-6, 1e6),
    Spec('w_guide', 0.1, 'w2: weight of the guide term M', 0.0, 1e6),
    Spec('length_tolerance', 0.01,
         'largest difference (m) between the target length and the cable length', 0.0, 1.0),
    Spec('guide', 'linear', 'SCOPE guide: linear (interpolation of every node) or angle '
         '(segment angles turned from start to target)', choices=tuple(GUIDES)),
    Spec('method', 'scope', 'planning method: scope (the convex problem), scope_inextensible '
         '(SCOPE, then convex refinements to every segment at its length) or energy (the '
         'energy-based baseline, for comparison; planar, seconds per plan)',
         choices=('scope', 'scope_inextensible', 'energy')),
    Spec('solver_time_limit', 0.0, 'Clarabel time limit per plan (s); 0 = none; hitting it '
         'is a failure', 0.0, 3600.0),
    Spec('planar_tolerance', 0.001, 'largest distance (m) of any input point from the '
         "cable's plane (the current shape's z)", 0.0, 10.0),
    Spec('dimension', 2, "2: plan in the cable's plane (input z must be constant); 3: plan in "
         'space (Path z used; gripper orientation from the end tangents)', 2, 3),
    Spec('replan_rate', 0.0, 'closed loop: while a plan streams, replan from the latest '
         'current_shape to its target over the remaining steps this often (Hz); 0 = off',
         0.0, 100.0),
)

LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)


class PlannerNode(Node):
    """
    Plans every target from the latest current shape and streams the grippers' waypoints.

    Threads: the executor's callbacks validate requests (so a bad one is refused at once) and
    publish; one worker thread solves, so a long solve does not hold up current shapes, new
    targets or the state status. A solved plan comes back to the executor through a guard
    condition; publishing it and streaming its waypoints share one mutually exclusive callback
    group, so a preempted stream cannot send after its successor started. ``self._lock``
    guards the state the two threads share.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        declare(self, PARAMETERS)
        self.scope = ScopePlanner()          # used by the worker thread only
        self.inextensible = InextensiblePlanner(self.scope)
        self._lock = threading.Condition()
        self.current = None
        self._current_stamp = None
        self.plan = None
        self.requests = 0
        self.plans = 0
        self._pending = None                 # the next job for the worker
        self._solving = None                 # the job the worker is solving
        self._solved = collections.deque()   # (job, result) pairs for the executor
        self._closing = False
        self._stream = None
        self._stream_timer = None
        self._replan_timer = None
        self._active = None                  # the job whose plan is streaming
        self._generation = 0                 # counts plans of requests: replans keep it
        self.replans = 0
        self.replan_latency = None
        self._plan_group = MutuallyExclusiveCallbackGroup()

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
        self.create_timer(1.0, self._report_state)
        self._solved_signal = self.create_guard_condition(self._on_solved,
                                                          callback_group=self._plan_group)
        self._worker = threading.Thread(target=self._work, name='scope_planner_solver',
                                        daemon=True)
        self._worker.start()
        self.get_logger().info('SCOPE planner ready: waiting for current_shape and target_shape')

    def param(self, name):
        """Return the current value of a parameter."""
        return self.get_parameter(name).value

    def destroy_node(self):
        """Stop the solver thread, then destroy the node."""
        with self._lock:
            self._closing = True
            self._lock.notify_all()
        self._worker.join(timeout=30.0)
        return super().destroy_node()

    # --- inputs (executor thread) -------------------------------------------------------------

    def _on_current(self, msg):
        with self._lock:
            self.current = msg
            self._current_stamp = self.get_clock().now()

    def _on_target(self, msg):
        with self._lock:
            self.requests += 1
            request_id = self.requests
            current = self.current
        try:
            job = self._job(request_id, msg, current)
        except ValueError as error:  # ShapeError included: the request cannot be planned
            self._report(request_id, DiagnosticStatus.ERROR, f'rejected: {error}')
            return
        except Exception as error:  # noqa: B902 - a bad message must not kill the planner
            self._report(request_id, DiagnosticStatus.ERROR,
                         f'rejected: cannot read the target: {type(error).__name__}: {error}')
            return
        with self._lock:
            superseded, self._pending = self._pending, job
            self._lock.notify_all()
        if superseded is not None and not superseded.get('replan'):
            self._report_superseded(superseded)

    def _job(self, request_id, target_msg, current):
        """Validate a request against the current shape and snapshot the parameters for it."""
        if current is None:
            raise ShapeError('no current_shape received yet: nothing to plan from')
        dimension = self.param('dimension')
        if dimension == 3 and self.param('method') == 'energy':
            raise ShapeError('method energy is planar: set dimension to 2, or use scope')
        prepared = request.prepare(
            messages.path_to_points(current), messages.path_to_points(target_msg),
            self.param('num_points'), self.param('length_tolerance'),
            self.param('planar_tolerance'), current.header.frame_id,
            target_msg.header.frame_id, dimension)
        names = ('num_steps', 'step_duration', 'w_smooth', 'w_guide', 'guide', 'method',
                 'solver_time_limit', 'length_tolerance', 'planar_tolerance')
        return {'id': request_id, 'request': prepared,
                'frame_id': target_msg.header.frame_id or current.header.frame_id,
                **{name: self.param(name) for name in names}}

    # --- solving (worker thread) --------------------------------------------------------------

    def _work(self):
        while True:
            with self._lock:
                self._lock.wait_for(lambda: self._pending is not None or self._closing)
                if self._closing:
                    return
                job, self._pending = self._pending, None
                self._solving = job
            try:
                result = self._solve(job)
            except Exception as error:  # noqa: B902 - a solver bug must not kill the planner
                result = PlanResult(None, f'solver error: {type(error).__name__}: {error}',
                                    0.0, job['request'].cable_length, 0.0)
            with self._lock:
                self._solving = None
                if self._closing:
                    return                  # the node is being destroyed: touch nothing
                pending = self._pending
                if pending is not None and pending.get('replan') and not job.get('replan'):
                    self._pending = pending = None   # a replan of the plan this one replaces
                newer = pending is not None and not pending.get('replan')
                if not newer:
                    self._solved.append((job, result))
            if newer:
                if not job.get('replan'):
                    # Computed for a target that a newer one replaced while it was solving.
                    self._report_superseded(job)
            else:
                self._solved_signal.trigger()

    def _solve(self, job):
        prepared, num_steps = job['request'], job['num_steps']
        if job['method'] == 'energy':
            return energy.plan(prepared.start, prepared.target).to_plan_result(num_steps)
        self.scope.w_smooth, self.scope.w_guide = job['w_smooth'], job['w_guide']
        options = {}
        if job['solver_time_limit'] > 0.0:
            options['time_limit'] = job['solver_time_limit']
        guide = GUIDES[job['guide']](prepared.start, prepared.target, num_steps)
        if job['method'] == 'scope_inextensible':
            return self.inextensible.plan(prepared.start, prepared.target, num_steps, guide,
                                          cable_length=prepared.cable_length, **options)
        return self.scope.plan(prepared.start, prepared.target, num_steps, guide=guide,
                               cable_length=prepared.cable_length, **options)

    # --- outputs (executor thread, plan group) ------------------------------------------------

    def _on_solved(self):
        while True:
            with self._lock:
                if not self._solved:
                    return
                job, result = self._solved.popleft()
            self._on_result(job, result)

    def _on_result(self, job, result):
        if job.get('replan'):
            self._on_replanned(job, result)
            return
        values = [('solve_time_s', f'{result.solve_time:.6f}'), ('status', result.status),
                  ('method', job['method']), ('solve_path', result.solve_path),
                  ('compiled', result.compiled)]
        if not result.success:
            self._report(job['id'], DiagnosticStatus.ERROR, f'solver failed: {result.status}',
                         values)
            return
        self._stop_stream()
        with self._lock:
            self.plan = result
            self.plans += 1
            self._generation += 1
            job['generation'] = self._generation
        self._publish(result, job)
        self._report(job['id'], DiagnosticStatus.OK, 'planned', values + [
            ('max_length_error_m', f'{result.max_length_error:.6f}'),
            ('smoothness', f'{result.smoothness:.6f}'),
            ('cable_length_m', f'{result.cable_length:.6f}'),
            ('num_points', result.trajectory.shape[1]),
            ('num_steps', result.trajectory.shape[0])])

    def _on_replanned(self, job, result):
        stream = self._stream
        if job['generation'] != self._generation or stream is None:
            return                          # a newer plan, or the stream ended: too late
        if not result.success:
            self.get_logger().warning(f'replan failed, the stream goes on: {result.status}',
                                      throttle_duration_sec=1.0)
            return
        # The replan's step 0 is the slot the grippers were heading for when it was queued;
        # the stream goes on on its own schedule with the replan's step for the next slot.
        stamp_ns = job['step0_due_ns']
        due_next = stream['stamp_ns'] + stream['next'] * stream['step_ns']
        next_step = int(round((due_next - stamp_ns) / stream['step_ns']))
        if next_step >= len(result.trajectory):
            return                          # solved too late to use
        with self._lock:
            self.plan = result
            self.replans += 1
            self.replan_latency = time.perf_counter() - job['began']
        positions, directions = self._publish_plan(result, job, stamp_ns)
        stream.update(positions=positions, directions=directions, stamp_ns=stamp_ns,
                      next=next_step, fresh=True)
        self._active = job

    def _replan(self):
        """Queue a replan of the streaming plan from the latest current shape (closed loop)."""
        stream, active = self._stream, self._active
        if stream is None or active is None or stream.get('fresh'):
            return                          # nothing streaming, or replanned this step
        remaining = len(stream['positions']) - stream['next']
        if remaining < 2:
            return                          # one step to go: nothing to gain
        with self._lock:
            current = self.current
            if (self._pending is not None or self._solving is not None
                    or len(self._solved) > 0):
                return                      # the solver is busy: requests come first
        prepared = active['request']
        target = prepared.target
        if target.shape[1] == 2:
            target = np.column_stack([target, np.full(len(target), prepared.plane_z)])
        try:
            request_ = request.prepare(
                messages.path_to_points(current), target, len(prepared.target),
                active['length_tolerance'], active['planar_tolerance'],
                current.header.frame_id, active['frame_id'], prepared.target.shape[1])
        except Exception as error:  # noqa: B902 - a bad current shape must not kill the node
            self.get_logger().warning(f'no replan: {error}', throttle_duration_sec=1.0)
            return
        job = dict(active, request=request_, num_steps=remaining + 1, replan=True,
                   began=time.perf_counter(),
                   step0_due_ns=stream['stamp_ns'] + (stream['next'] - 1) * stream['step_ns'])
        with self._lock:
            if self._pending is None and self._solving is None:
                self._pending = job
                self._lock.notify_all()

    def _publish_plan(self, result, job, stamp_ns):
        """Publish the plan's messages stamped ``stamp_ns``; return the grippers' poses."""
        step = job['step_duration']
        header = Header(frame_id=job['frame_id'],
                        stamp=messages.time_from_nanoseconds(stamp_ns))
        z = job['request'].plane_z
        trajectory = result.trajectory
        self.trajectory_pub.publish(messages.trajectory_to_msg(trajectory, header, step, z))
        self.gripper_pub.publish(
            messages.gripper_trajectory_to_msg(trajectory, header, step, z))
        self.markers_pub.publish(messages.shapes_to_markers(trajectory, header, z))
        return messages.gripper_directions(trajectory)

    def _publish(self, result, job):
        step = job['step_duration']
        stamp_ns = self.get_clock().now().nanoseconds
        positions, directions = self._publish_plan(result, job, stamp_ns)
        self._stream = {'positions': positions, 'directions': directions,
                        'frame_id': job['frame_id'],
                        'stamp_ns': stamp_ns, 'step_ns': int(round(step * 1e9)),
                        'plane_z': job['request'].plane_z, 'next': 0}
        self._active = job
        self._send_waypoint()
        if self._stream is not None:
            self._stream_timer = self.create_timer(step, self._send_waypoint,
                                                   callback_group=self._plan_group)
            rate = self.param('replan_rate')
            if rate > 0.0:
                self._replan_timer = self.create_timer(1.0 / rate, self._replan,
                                                       callback_group=self._plan_group)

    def _stop_stream(self):
        # A new plan replaces the stream of the old one: no stale waypoint after the switch.
        for timer in (self._stream_timer, self._replan_timer):
            if timer is not None:
                timer.cancel()
                self.destroy_timer(timer)
        self._stream_timer = self._replan_timer = None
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
                stream['positions'][k, j], stream['directions'][k, j], header,
                stream['plane_z']))
        stream['next'] = k + 1
        stream['fresh'] = False
        if stream['next'] >= len(stream['positions']):
            self._stop_stream()

    # --- status -------------------------------------------------------------------------------

    def _report_superseded(self, job):
        self._report(job['id'], DiagnosticStatus.WARN,
                     f'superseded: target {job["id"]} was replaced by a newer target '
                     'before its plan was published')

    def _report(self, request_id, level, message, values=()):
        text = f'target {request_id}: {message} ' + ' '.join(f'{k}={v}' for k, v in values)
        # rclpy refuses a logging call site that changes severity: one call per severity.
        if level == DiagnosticStatus.OK:
            self.get_logger().info(text)
        elif level == DiagnosticStatus.WARN:
            self.get_logger().warning(text)
        else:
            self.get_logger().error(text)
        status = messages.diagnostic_status(
            f'{NODE_NAME}: plan', level == DiagnosticStatus.OK, message,
            [('request', request_id)] + list(values),
            hardware_id=self.get_fully_qualified_name())
        status.level = level
        self._publish_diagnostics(status)

    def _report_state(self):
        # Like diagnostic_updater's 1 Hz status: whether the planner can plan right now.
        with self._lock:
            current, stamp = self.current, self._current_stamp
            values = [('requests', self.requests), ('plans', self.plans),
                      ('replans', self.replans),
                      ('last_replan_latency_s', 'none' if self.replan_latency is None
                       else f'{self.replan_latency:.6f}'),
                      ('solving', self._solving is not None or self._pending is not None),
                      ('streaming', self._stream is not None)]
        if current is None:
            status = messages.diagnostic_status(
                f'{NODE_NAME}: state', False, 'waiting for current_shape', values,
                hardware_id=self.get_fully_qualified_name())
            status.level = DiagnosticStatus.WARN
        else:
            age = (self.get_clock().now() - stamp).nanoseconds * 1e-9
            status = messages.diagnostic_status(
                f'{NODE_NAME}: state', True, 'ready', values + [
                    ('current_shape_points', len(current.poses)),
                    ('current_shape_age_s', f'{age:.3f}')],
                hardware_id=self.get_fully_qualified_name())
        self._publish_diagnostics(status)

    def _publish_diagnostics(self, status):
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)


def main(args=None):
    """Run the planner node until shut down."""
    return node_runner.run(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
