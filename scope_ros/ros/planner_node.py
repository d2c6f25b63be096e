"""
The SCOPE planning node (``ros2 run scope_ros planner``): shapes in, timed plans out.

Subscribes ``current_shape`` and ``target_shape`` (nav_msgs/Path). Every target is planned from
the latest current shape; the plan goes out as ``planned_trajectory`` (latched),
``planned_shapes`` (RViz), ``gripper_trajectory``, and as waypoints streamed on
``left_gripper/waypoint`` and ``right_gripper/waypoint`` one step at a time. The outcome of every
request, planned or refused and why, goes to ``/diagnostics`` and the log.

The node converts and publishes; the queue, the solver thread and the stream's slots are
:mod:`scope_ros.ros.worker`'s, the methods :mod:`scope_ros.ros.methods`'.
"""

import dataclasses
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from scope_ros.core import guides, request, shapes
from scope_ros.core.shapes import ShapeError
from scope_ros.ros import cdr, interface, messages, runner
from scope_ros.ros.interface import LATCHED, RELIABLE
from scope_ros.ros.methods import METHODS, Methods, PLANAR_METHODS
from scope_ros.ros.parameters import declare, Spec
from scope_ros.ros.worker import Job, PlanWorker, Replan, replan_latency, Settings, Stream
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

NODE_NAME = interface.PLANNER_NODE

WARM_DISTANCE = 0.1
"""A target whose nodes are on average within this fraction of L of the last plan's target is
planned from that plan's active cones and multipliers (``warm_start``)."""

SHUTDOWN_WAIT = 1.0
"""Seconds the node waits for a solve in progress when it is shut down."""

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
         '(segment angles turned from start to target)', choices=tuple(guides.GUIDES)),
    Spec('method', 'scope', 'planning method: scope (the convex problem), scope_inextensible '
         '(SCOPE, then convex refinements to every segment at its length), scope_physical '
         '(gripper poses whose elastic-rod equilibria follow the refined plan: the shapes the '
         'cable takes; planar) or energy (the energy-based baseline, for comparison; planar, '
         'seconds per plan)', choices=METHODS),
    Spec('rod_subdivisions', 3, "scope_physical: links per cable segment of the planner's "
         'elastic rod (the mock gripper has its own)', 1, 10),
    Spec('reach_tolerance', 0.005, 'largest predicted distance (m, mean over nodes) between a '
         "plan's last shape and the target before the status says the target is not a resting "
         'shape of the cable (WARN)', 0.0, 1.0),
    Spec('solver_time_limit', 0.0, 'Clarabel time limit per plan (s); 0 = none; hitting it '
         'is a failure', 0.0, 3600.0),
    Spec('planar_tolerance', 0.001, 'largest distance (m) of any input point from the '
         "cable's plane (the current shape's z)", 0.0, 10.0),
    Spec('dimension', 2, "2: plan in the cable's plane (input z must be constant); 3: plan in "
         'space (Path z used; gripper orientation from the end tangents)', 2, 3),
    Spec('cable_length', 0.0, "the cable's length L (m) that plans keep and targets are "
         "checked against; 0 = the first current shape's, then kept (a new value or the "
         '~/reset_cable_length service renews it)', 0.0, 1000.0),
    Spec('max_compression', 0.25, 'a plan in which a shape is shorter than (1 - this) x L is '
         'refused (SCOPE compresses; scope_inextensible does not)', 0.0, 1.0),
    Spec('max_shape_age', 1.0, 'a target whose current_shape is older than this (s) is refused, '
         'and the state status warns; 0 = no limit', 0.0, 3600.0),
    Spec('replan_rate', 0.0, 'closed loop: while a plan streams, replan from the latest '
         'current_shape to its target over the remaining steps this often (Hz); 0 = off',
         0.0, 100.0),
)


class PlannerNode(Node):
    """
    Plans every target from the latest current shape and streams the grippers' waypoints.

    Threads: the executor's callbacks validate requests (so a bad one is refused at once) and
    publish; the :class:`~scope_ros.ros.worker.PlanWorker` solves on its own thread, so a long
    solve does not hold up current shapes, new targets or the state status; a quick job (a
    small ``scope`` plan) is solved in the target's callback when that thread is idle. A
    finished job comes back to the executor through a guard condition; targets, publishing
    plans and streaming their waypoints share one mutually exclusive callback group, so a
    preempted stream cannot send after its successor started.

    Parameters
    ----------
    solver : object, optional
        What solves a job: ``solver.solve(job) -> PlanResult``; :class:`Methods` by default.
        If it has ``solver.quick(job) -> bool``, a quick job is solved on the executor's
        thread when the solver thread is idle.
    **kwargs
        Passed to :class:`rclpy.node.Node` (context, parameter_overrides, cli_args ...).

    """

    def __init__(self, solver=None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        declare(self, PARAMETERS)
        self.solver = solver or Methods()
        self._lock = threading.Lock()
        self._current = None                 # (Path bytes or PointCloud2, receive time)
        self._last_points = None             # the last current shape decoded, (M, 3)
        self._kept_length = None             # L from the first current shape
        self.plan = None
        self.requests = 0
        self.plans = 0
        self.replans = 0
        self.replan_latency = None
        self._stream = None
        self._generation = 0
        self._stream_timers = []
        self._plan_group = MutuallyExclusiveCallbackGroup()

        self.trajectory_pub = self.create_publisher(
            MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY, LATCHED)
        self.gripper_pub = self.create_publisher(
            MultiDOFJointTrajectory, interface.GRIPPER_TRAJECTORY, LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, interface.PLANNED_SHAPES, LATCHED)
        self.waypoint_pubs = [self.create_publisher(PoseStamped, interface.waypoint_topic(side),
                                                    RELIABLE) for side in interface.GRIPPERS]
        self.path_pubs = [self.create_publisher(Path, interface.path_topic(side), LATCHED)
                          for side in interface.GRIPPERS]
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS,
                                                     interface.REQUESTS)
        # Best effort accepts both reliable and best-effort publishers (e.g. a perception
        # node using sensor QoS); only the latest shape matters. Paths are taken as their
        # bytes and read with numpy when planned from (rclpy's objects: 0.3 ms for 20 poses).
        self.create_subscription(Path, interface.CURRENT_SHAPE, self._on_current,
                                 qos_profile_sensor_data, raw=True)
        # A tracker's ordered points; kept as they come, decoded only when planned from.
        self.create_subscription(PointCloud2, interface.CURRENT_SHAPE_CLOUD, self._on_current,
                                 qos_profile_sensor_data)
        # In the plan group: a request solved at once publishes its plan from this callback.
        self.create_subscription(Path, interface.TARGET_SHAPE, self._on_target,
                                 interface.REQUESTS, callback_group=self._plan_group, raw=True)
        # On the steady clock: with use_sim_time and no /clock yet, ROS time stands still, and
        # the state status is what tells the user so.
        self.create_timer(1.0, self._report_state, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._solved_signal = self.create_guard_condition(self._on_solved,
                                                          callback_group=self._plan_group)
        # In the plan group: a cancel and a waypoint never interleave.
        self.create_service(Trigger, interface.CANCEL, self._on_cancel,
                            callback_group=self._plan_group)
        self.create_service(Trigger, interface.RESET_CABLE_LENGTH, self._on_reset_length)
        self.add_on_set_parameters_callback(self._on_new_length)
        self.worker = PlanWorker(self.solver.solve, self._solved_signal.trigger)
        self.get_logger().info('SCOPE planner ready: waiting for current_shape and target_shape')

    def param(self, name):
        """Return the current value of a parameter."""
        return self.get_parameter(name).value

    @property
    def streaming(self):
        """Tell whether a plan's waypoints are going out."""
        return self._stream is not None

    def current_shape(self):
        """Return the latest current shape's points (M, 3), or None before the first."""
        with self._lock:
            current = self._current
        return None if current is None else self._shape_of(current[0], remember=False).points

    def _shape_of(self, msg, remember=True):
        """
        Return a current shape as a ShapeMessage, from a Path's bytes or a tracker's cloud.

        A tracker's first point may be either end of the cable: a cloud is turned round when
        its ends are nearer the last shape's other ends, so node 0 stays at the left gripper.
        """
        if not isinstance(msg, PointCloud2):
            shape = messages.shape_from_path_bytes(msg, 'current shape')
            frame_id, points = shape.frame_id, shape.points
        else:
            frame_id = msg.header.frame_id
            points = messages.cloud_to_points(msg)
            last = self._last_points
            if last is not None and len(points) > 1:
                kept = (np.linalg.norm(points[0] - last[0])
                        + np.linalg.norm(points[-1] - last[-1]))
                turned = (np.linalg.norm(points[0] - last[-1])
                          + np.linalg.norm(points[-1] - last[0]))
                if turned < kept:
                    points = points[::-1].copy()
        if remember:
            self._last_points = points
        return messages.ShapeMessage(frame_id, points)

    def destroy_node(self):
        """Stop the solver thread, then destroy the node."""
        self.worker.close(timeout=SHUTDOWN_WAIT)
        return super().destroy_node()

    # --- inputs (executor thread) -------------------------------------------------------------

    def _on_current(self, msg):
        with self._lock:
            self._current = (msg, self.get_clock().now())

    def _on_target(self, data):
        received_at = time.perf_counter()
        with self._lock:
            self.requests += 1
            request_id = self.requests
            current = self._current
        try:
            self._check_clock()
            self._check_fresh(current)
            target = messages.shape_from_path_bytes(data, 'target shape')
            job = self._job(request_id, target, None if current is None else current[0])
        except ValueError as error:  # ShapeError included: the request cannot be planned
            self._report(request_id, DiagnosticStatus.ERROR, f'rejected: {error}')
            return
        except Exception as error:  # noqa: B902 - a bad message must not kill the planner
            self._report(request_id, DiagnosticStatus.ERROR,
                         f'rejected: cannot read the target: {type(error).__name__}: {error}')
            return
        job.received_at = received_at
        # A quick job is solved here when the solver thread is idle (see Methods.quick).
        quick = getattr(self.solver, 'quick', None)
        if quick is not None and quick(job):
            outcome = self.worker.solve_now(job)
            if outcome is not None:
                self._handle([outcome])
                return
        replaced = self.worker.submit(job)
        if replaced is not None:
            self._report_superseded(replaced)

    def _shape_age(self, current):
        """Return the age (s) of a (message, receive time) current shape."""
        return (self.get_clock().now() - current[1]).nanoseconds * 1e-9

    def _cable_length(self, points):
        """Return L: the parameter's, or the first planned-from shape's, kept until renewed."""
        given = self.param('cable_length')
        if given > 0.0:
            return given
        with self._lock:
            if self._kept_length is None:
                self._kept_length = request.prepare(
                    points, points, self.param('num_points'), 1.0,
                    self.param('planar_tolerance'), dimension=self.param('dimension')
                ).cable_length
            return self._kept_length

    def _on_new_length(self, parameters):
        if any(p.name == 'cable_length' for p in parameters):
            with self._lock:
                self._kept_length = None        # a new value renews the kept one
        return SetParametersResult(successful=True)

    def _on_reset_length(self, request_, response):
        with self._lock:
            self._kept_length = None
        response.success = True
        response.message = 'cable length renewed: the next current shape sets it'
        self.get_logger().info(response.message)
        return response

    def _waiting_for_clock(self):
        """Tell whether ROS time is simulated and no /clock message has come yet."""
        clock = self.get_clock()
        return clock.ros_time_is_active and clock.now().nanoseconds == 0

    def _check_clock(self):
        if self._waiting_for_clock():
            raise ShapeError('use_sim_time is true and no /clock message has come yet: a plan '
                             'could not be stamped or streamed; publish /clock or set '
                             'use_sim_time false')

    def _check_fresh(self, current):
        limit = self.param('max_shape_age')
        if current is not None and limit > 0.0:
            age = self._shape_age(current)
            if age > limit:
                raise ShapeError(
                    f'the current shape is {age:.2f} s old, beyond max_shape_age {limit:.2f} s: '
                    'is the cable still observed (current_shape published)?')

    def _job(self, request_id, target, current):
        """Validate a request against the current shape and snapshot the parameters for it."""
        if current is None:
            raise ShapeError('no current_shape received yet: nothing to plan from')
        dimension = self.param('dimension')
        method = self.param('method')
        if dimension == 3 and method in PLANAR_METHODS:
            raise ShapeError(f'method {method} is planar: set dimension to 2, or use scope')
        shape = self._shape_of(current)
        prepared = request.prepare(
            shape.points, target.points,
            self.param('num_points'), self.param('length_tolerance'),
            self.param('planar_tolerance'), shape.frame_id,
            target.frame_id, dimension, self._cable_length(shape.points))
        settings = Settings.from_values({spec.name: self.param(spec.name)
                                         for spec in PARAMETERS})
        return Job(request_id, prepared, settings, target.frame_id or shape.frame_id,
                   warm_start=self._warm_start(prepared))

    def _warm_start(self, prepared):
        """Return the last plan if this target is close to its target (the active set's start)."""
        plan = self.plan
        if plan is None or plan.trajectory is None:
            return None
        last = plan.trajectory[-1]
        if last.shape != prepared.target.shape:
            return None
        distance = float(np.linalg.norm(last - prepared.target, axis=1).mean())
        return plan if distance <= WARM_DISTANCE * prepared.cable_length else None

    # --- outputs (executor thread, plan group) ------------------------------------------------

    def _on_solved(self):
        self._handle(self.worker.take())

    def _handle(self, outcomes):
        for outcome in outcomes:
            try:
                if outcome.superseded:
                    self._report_superseded(outcome.job)
                elif outcome.job.is_replan:
                    self._on_replanned(outcome.job, outcome.result)
                else:
                    self._on_planned(outcome.job, outcome.result)
            except Exception as error:  # noqa: B902 - a bad plan must not stop the planner
                self._stop_stream()
                self._report(outcome.job.request_id, DiagnosticStatus.ERROR,
                             f'not published: {type(error).__name__}: {error}')

    def _on_planned(self, job, result):
        values = [('solve_time_s', f'{result.solve_time:.6f}'),
                  ('status', result.status.value), ('method', job.settings.method),
                  ('solve_path', result.solve_path), ('compiled', result.compiled),
                  ('warm_start', job.warm_start is not None)]
        if not result.success:
            self._report(job.request_id, DiagnosticStatus.ERROR,
                         f'solver failed: {result.status.value}: {result.reason}', values)
            return
        compression = self._compression(result, job)
        if compression:
            self._report(job.request_id, DiagnosticStatus.ERROR, f'rejected: {compression}',
                         values)
            return
        self._stop_stream()
        with self._lock:
            self.plan = result
            self.plans += 1
            self._generation += 1
        stamp_ns = self.get_clock().now().nanoseconds
        in_node = self._publish_plan(result, job, stamp_ns) - job.received_at
        self._stream = Stream.of(result, job, stamp_ns, self._generation)
        self._send_waypoint()
        if self._stream is not None:
            self._stream_timers.append(self.create_timer(
                job.settings.step_duration, self._send_waypoint, callback_group=self._plan_group))
            rate = self.param('replan_rate')
            if rate > 0.0:
                self._stream_timers.append(self.create_timer(
                    1.0 / rate, self._replan, callback_group=self._plan_group))
        level, message = DiagnosticStatus.OK, 'planned'
        if not result.final_error <= job.settings.reach_tolerance:      # NaN: unknown
            level, message = DiagnosticStatus.WARN, (
                'planned: the target is not a resting shape of the cable; the closest '
                f'reachable one is {1e3 * result.final_error:.1f} mm away')
        self._report(job.request_id, level, message, values + [
            ('max_length_error_m', f'{result.max_length_error:.6f}'),
            ('predicted_final_error_m', f'{result.final_error:.6f}'),
            ('node_latency_s', f'{in_node:.6f}'),
            ('smoothness', f'{result.smoothness:.6f}'),
            ('cable_length_m', f'{result.cable_length:.6f}'),
            ('num_points', result.trajectory.shape[1]),
            ('num_steps', result.trajectory.shape[0])])

    def _compression(self, result, job):
        """Return why a plan compresses the cable too much to be sent, or None."""
        lengths = shapes.length(result.trajectory)
        step = int(np.argmin(lengths))
        least = (1.0 - job.settings.max_compression) * result.cable_length
        if lengths[step] >= least:
            return None
        return (f'the plan compresses the cable to {lengths[step]:.4f} m at step {step} '
                f'({100 * lengths[step] / result.cable_length:.0f} % of its '
                f'{result.cable_length:.4f} m), beyond max_compression '
                f'{job.settings.max_compression:.2f}: SCOPE only forbids stretching; method '
                'scope_inextensible keeps every segment at its length')

    def _on_replanned(self, job, result):
        stream = self._stream
        if stream is None or job.replan.generation != stream.generation:
            return                          # a newer plan, or the stream ended: too late
        if not result.success:
            self.get_logger().warning(f'replan failed, the stream goes on: {result.reason}',
                                      throttle_duration_sec=1.0)
            return
        compression = self._compression(result, job)
        if compression:
            self.get_logger().warning(f'replan refused, the stream goes on: {compression}',
                                      throttle_duration_sec=1.0)
            return
        if not stream.replace(result, job.replan):
            return                          # solved too late to use
        with self._lock:
            self.plan = result
            self.replans += 1
            self.replan_latency = replan_latency(job.replan)
        self._publish_plan(result, job, job.replan.step0_due_ns)

    def _replan(self):
        """Queue a replan of the streaming plan from the latest current shape (closed loop)."""
        stream = self._stream
        slot = None if stream is None or self.worker.busy else stream.replan_slot()
        if slot is None:
            return                          # nothing streaming, replanned this step, or busy
        step0_due_ns, num_steps = slot
        with self._lock:
            current = self._current[0]
        active = stream.job
        prepared = active.request
        target = prepared.target
        if target.shape[1] == 2:
            target = np.column_stack([target, np.full(len(target), prepared.plane_z)])
        try:
            self._check_fresh(self._current)        # no replans from a shape gone stale
            shape = self._shape_of(current)
            replanned = request.prepare(
                shape.points, target, len(prepared.target),
                active.settings.length_tolerance, active.settings.planar_tolerance,
                shape.frame_id, active.frame_id, prepared.target.shape[1],
                cable_length=prepared.cable_length)
        except Exception as error:  # noqa: B902 - a bad current shape must not kill the node
            self.get_logger().warning(f'no replan: {error}', throttle_duration_sec=1.0)
            return
        settings = dataclasses.replace(active.settings, num_steps=num_steps)
        self.worker.offer_replan(Job(active.request_id, replanned, settings, active.frame_id,
                                     Replan(stream.generation, step0_due_ns,
                                            time.perf_counter()), warm_start=self.plan))

    def _publish_plan(self, result, job, stamp_ns):
        """Publish the plan's messages stamped ``stamp_ns``; return when the plan went out."""
        step = job.settings.step_duration
        header = Header(frame_id=job.frame_id, stamp=messages.time_from_nanoseconds(stamp_ns))
        z = job.request.plane_z
        trajectory = result.trajectory
        # The plan first, written straight as its bytes: what waits on it waits least.
        self.trajectory_pub.publish(messages.trajectory_bytes(
            trajectory, job.frame_id, stamp_ns, step, z))
        published = time.perf_counter()
        self.gripper_pub.publish(messages.gripper_trajectory_bytes(
            trajectory, job.frame_id, stamp_ns, step, z))
        self.markers_pub.publish(messages.shapes_to_markers(trajectory, header, z))
        for publisher, path in zip(self.path_pubs, messages.gripper_paths(
                trajectory, job.frame_id, stamp_ns, int(round(step * 1e9)), z)):
            publisher.publish(path)
        return published

    def _on_cancel(self, request, response):
        stream = self._stream
        if stream is None:
            response.success, response.message = False, 'nothing to cancel: no plan is streaming'
            return response
        self._stop_stream()
        job = stream.job
        response.success = True
        response.message = (f'cancelled: the waypoints of target {job.request_id} stopped after '
                            f'step {stream.next_step - 1} of {len(stream.positions) - 1}')
        self._report(job.request_id, DiagnosticStatus.WARN, response.message)
        return response

    def _stop_stream(self):
        # A new plan replaces the stream of the old one: no stale waypoint after the switch.
        for timer in self._stream_timers:
            timer.cancel()
            self.destroy_timer(timer)
        self._stream_timers = []
        self._stream = None

    def _send_waypoint(self):
        stream = self._stream
        if stream is None:
            return
        waypoint = stream.take()
        # Each waypoint is stamped with the time it is due, plan stamp + k * step_duration,
        # so a follower can tell which planned step it belongs to.
        header = Header(frame_id=stream.job.frame_id,
                        stamp=messages.time_from_nanoseconds(waypoint.due_ns))
        for j, publisher in enumerate(self.waypoint_pubs):
            publisher.publish(messages.waypoint_msg(
                waypoint.positions[j], waypoint.directions[j], header,
                stream.job.request.plane_z))
        if stream.done:
            self._stop_stream()

    # --- status -------------------------------------------------------------------------------

    def _report_superseded(self, job):
        self._report(job.request_id, DiagnosticStatus.WARN,
                     f'superseded: target {job.request_id} was replaced by a newer target '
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
        self._publish_status(interface.PLAN_STATUS, level, message,
                             [('request', request_id)] + list(values))

    def _report_state(self):
        # Like diagnostic_updater's 1 Hz status: whether the planner can plan right now.
        with self._lock:
            current = self._current
            values = [('requests', self.requests), ('plans', self.plans),
                      ('replans', self.replans),
                      ('last_replan_latency_s', 'none' if self.replan_latency is None
                       else f'{self.replan_latency:.6f}'),
                      ('solving', self.worker.busy), ('streaming', self.streaming)]
        if self._waiting_for_clock():
            self._publish_status(interface.STATE_STATUS, DiagnosticStatus.WARN,
                                 'waiting for /clock (use_sim_time is true)', values)
            return
        if current is None:
            self._publish_status(interface.STATE_STATUS, DiagnosticStatus.WARN,
                                 'waiting for current_shape', values)
            return
        age = self._shape_age(current)
        limit = self.param('max_shape_age')
        values += [('current_shape_points', _point_count(current[0])),
                   ('current_shape_age_s', f'{age:.3f}')]
        if 0.0 < limit < age:
            self._publish_status(interface.STATE_STATUS, DiagnosticStatus.WARN,
                                 f'current_shape is stale: {age:.1f} s old, beyond '
                                 f'max_shape_age {limit:.1f} s', values)
            return
        self._publish_status(interface.STATE_STATUS, DiagnosticStatus.OK, 'ready', values)

    def _publish_status(self, name, level, message, values):
        status = messages.diagnostic_status(name, level, message, values,
                                            hardware_id=self.get_fully_qualified_name())
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)


def _point_count(msg):
    if isinstance(msg, PointCloud2):
        return msg.width * msg.height
    return cdr.path_count(msg)


def main(args=None):
    """Run the planner node until shut down."""
    return runner.run(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
