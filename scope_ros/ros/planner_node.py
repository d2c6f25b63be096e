"""
The SCOPE planning node (``ros2 run scope_ros planner``): shapes in, timed plans out.

Subscribes ``current_shape`` and ``target_shape`` (nav_msgs/Path). Every target is planned from
the latest current shape; the plan goes out as ``planned_trajectory`` (latched),
``planned_shapes`` (RViz), ``gripper_trajectory``, and as waypoints streamed on
``left_gripper/waypoint`` and ``right_gripper/waypoint`` one step at a time. The outcome of every
request, planned or refused and why, goes to ``/diagnostics`` and the log.

The node receives, converts, calls and publishes: the decisions are
:class:`~scope_ros.ros.session.PlanningSession`'s, the queue and the solver thread
:mod:`scope_ros.ros.worker`'s, the methods :mod:`scope_ros.ros.methods`'.
"""

import sys
import time

from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from scope_ros.core.request import FramedShape
from scope_ros.core.shapes import ShapeError
from scope_ros.ros import cdr, interface, messages, runner
from scope_ros.ros.methods import Methods
from scope_ros.ros.outputs import PlannerOutputs
from scope_ros.ros.parameters import declare
from scope_ros.ros.planner_parameters import PARAMETERS
from scope_ros.ros.session import (ending_report, Level, planned_report, PlanningSession,
                                   Report)
from scope_ros.ros.worker import PlanWorker
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import Trigger

NODE_NAME = interface.PLANNER_NODE

SHUTDOWN_WAIT = 1.0
"""Seconds the node waits for a solve in progress when it is shut down."""

ENDING_PERIOD = 0.02
"""Seconds between looks at the latest current shape once a plan has gone out (a tracker's
rate is 10-60 Hz)."""


def decode(observation):
    """Return a received current shape (a Path's bytes, or a tracker's cloud) as points."""
    msg = observation.message
    if observation.from_tracker:
        return FramedShape(msg.header.frame_id, messages.cloud_to_points(msg))
    return messages.shape_from_path_bytes(msg, 'current shape')


def point_count(msg):
    """Return how many points a received current shape holds."""
    return msg.width * msg.height if isinstance(msg, PointCloud2) else cdr.path_count(msg)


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
        # Read for every target: kept here, renewed once an update is accepted (26 lookups
        # through rclpy took 50 us of the answer).
        self._values = declare(self, PARAMETERS)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.solver = solver or Methods()
        self.session = PlanningSession(decode)
        self._stream_timers = []
        self._ending_timer = None
        group = self._plan_group = MutuallyExclusiveCallbackGroup()
        self.outputs = PlannerOutputs(self)
        # Best effort accepts both reliable and best-effort publishers (e.g. a perception
        # node using sensor QoS); only the latest shape matters. Paths are taken as their
        # bytes and read with numpy when planned from (rclpy's objects: 0.3 ms for 20 poses).
        self.create_subscription(Path, interface.CURRENT_SHAPE, self._on_current,
                                 qos_profile_sensor_data, raw=True)
        # A tracker's ordered points; kept as they come, decoded only when planned from.
        self.create_subscription(PointCloud2, interface.CURRENT_SHAPE_CLOUD,
                                 lambda msg: self._on_current(msg, from_tracker=True),
                                 qos_profile_sensor_data)
        # In the plan group: a request solved at once publishes its plan from this callback.
        self.create_subscription(Path, interface.TARGET_SHAPE, self._on_target,
                                 interface.REQUESTS, callback_group=group, raw=True)
        # On the steady clock: with use_sim_time and no /clock yet, ROS time stands still, and
        # the state status is what tells the user so.
        self.create_timer(1.0, self._report_state, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._solved_signal = self.create_guard_condition(
            lambda: self._handle(self.worker.take()), callback_group=group)
        # In the plan group: a cancel and a waypoint never interleave.
        self.create_service(Trigger, interface.CANCEL, self._on_cancel, callback_group=group)
        self.create_service(Trigger, interface.RESET_CABLE_LENGTH, self._on_reset_length)
        self.add_on_set_parameters_callback(self._on_new_length)
        self.worker = PlanWorker(self.solver.solve, self._solved_signal.trigger)
        self.get_logger().info('SCOPE planner ready: waiting for current_shape and target_shape')

    def param(self, name):
        """Return the current value of a parameter."""
        return self.get_parameter(name).value

    def values(self):
        """Return every planner parameter's value now, by name."""
        return dict(self._values)

    def _on_parameters_set(self, parameters):
        self._values.update((p.name, p.value) for p in parameters if p.name in self._values)

    plan = property(lambda self: self.session.plan, doc='The last plan sent (or replanned).')
    plans = property(lambda self: self.session.plans, doc='Plans sent.')
    requests = property(lambda self: self.session.requests, doc='Targets received.')
    replans = property(lambda self: self.session.replans, doc='Replans streamed.')
    replan_latency = property(lambda self: self.session.replan_latency,
                              doc='Seconds the last replan took to be streamed.')
    streaming = property(lambda self: self.session.stream is not None,
                         doc="Whether a plan's waypoints are going out.")

    def current_shape(self):
        """Return the latest current shape's points (M, 3), or None before the first."""
        shape = self.session.current_shape()
        return None if shape is None else shape.points

    def destroy_node(self):
        """Stop the solver thread, then destroy the node."""
        self.worker.close(timeout=SHUTDOWN_WAIT)
        return super().destroy_node()

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _waiting_for_clock(self):
        """Tell whether ROS time is simulated and no /clock message has come yet."""
        clock = self.get_clock()
        return clock.ros_time_is_active and clock.now().nanoseconds == 0

    # --- inputs --------------------------------------------------------------------------------

    def _on_current(self, msg, from_tracker=False):
        self.session.observe(msg, self._now_ns(), from_tracker)

    def _on_target(self, data):
        received_at = time.perf_counter()
        request_id = self.session.new_request()
        values = self.values()
        try:
            if self._waiting_for_clock():
                raise ShapeError('use_sim_time is true and no /clock message has come yet: a '
                                 'plan could not be stamped or streamed; publish /clock or set '
                                 'use_sim_time false')
            self.session.check_fresh(values['max_shape_age'], self._now_ns())
            target = messages.shape_from_path_bytes(data, 'target shape')
            job = self.session.job(request_id, target, values, received_at)
        except ValueError as error:  # ShapeError included: the request cannot be planned
            self._report(request_id, Report(Level.ERROR, f'rejected: {error}'))
            return
        except Exception as error:  # noqa: B902 - a bad message must not kill the planner
            self._report(request_id, Report(Level.ERROR, f'rejected: cannot read the target: '
                                            f'{type(error).__name__}: {error}'))
            return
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

    def _on_new_length(self, parameters):
        if any(p.name == 'cable_length' for p in parameters):
            self.session.renew_length()         # a new value renews the kept one
        return SetParametersResult(successful=True)

    def _on_reset_length(self, request_, response):
        self.session.renew_length()
        response.success = True
        response.message = 'cable length renewed: the next current shape sets it'
        self.get_logger().info(response.message)
        return response

    # --- outputs (plan group) ------------------------------------------------------------------

    def _handle(self, outcomes):
        for outcome in outcomes:
            job = outcome.job
            try:
                if outcome.superseded:
                    self._report_superseded(job)
                elif job.is_replan:
                    self._on_replanned(job, outcome.result)
                else:
                    self._on_planned(job, outcome.result)
            except Exception as error:  # noqa: B902 - a bad plan must not stop the planner
                if not self.context.ok():
                    raise           # shut down mid-publish (Ctrl-C): nothing can be said
                self._stop_stream()
                self._report(job.request_id, Report(
                    Level.ERROR, f'not published: {type(error).__name__}: {error}'))

    def _on_planned(self, job, result):
        refusal = self.session.refusal(job, result)
        if refusal is not None and job.recovery:
            self._report(job.request_id, Report(
                Level.WARN, f'gave up: the cable left its plan, and the plan from where it is '
                f'failed: {refusal.message}'), interface.OUTCOME_STATUS)
            return
        if refusal is not None:
            self._report(job.request_id, refusal)
            return
        self._stop_stream()
        self._stop_ending()
        self.session.accept(result)
        stamp_ns = self._now_ns()
        in_node = self.outputs.plan(result, job, stamp_ns) - job.received_at
        self.session.stream_plan(job, result, stamp_ns)
        self._send_waypoint()
        if self.session.stream is not None:
            self._stream_timers.append(self.create_timer(
                job.settings.step_duration, self._send_waypoint, callback_group=self._plan_group))
            rate = self.param('replan_rate')
            if rate > 0.0:
                self._stream_timers.append(self.create_timer(
                    1.0 / rate, self._replan, callback_group=self._plan_group))
            if self.session.watch is not None:
                self._stream_timers.append(self.create_timer(
                    ENDING_PERIOD, self._watch_plan, callback_group=self._plan_group))
        report = planned_report(job, result, in_node)
        if job.recovery:
            # The target has its plan status already; its outcome comes after this plan.
            self.get_logger().info(f'target {job.request_id}: planned again: {report.message}')
        else:
            self._report(job.request_id, report)

    def _on_replanned(self, job, result):
        use = self.session.accept_replan(job, result)
        if use.warning:
            self.get_logger().warning(use.warning, throttle_duration_sec=1.0)
        if use.used:
            self.outputs.plan(result, job, job.replan.step0_due_ns)

    def _replan(self):
        """Queue a replan of the streaming plan from the latest current shape (closed loop)."""
        if self.worker.busy:
            return
        try:
            job = self.session.replan_job(self.values(), self._now_ns())
        except Exception as error:  # noqa: B902 - a bad current shape must not kill the node
            self.get_logger().warning(f'no replan: {error}', throttle_duration_sec=1.0)
            return
        if job is not None:
            self.worker.offer_replan(job)

    def _on_cancel(self, request, response):
        stream = self._stop_stream()
        ending = self._stop_ending() if stream is None else None
        if ending is not None:
            response.success = True
            response.message = (f'cancelled: servoing of target {ending.job.request_id} '
                                f'stopped after {ending.end.corrections} corrections')
            self._report(ending.job.request_id, Report(Level.WARN, response.message),
                         interface.OUTCOME_STATUS)
            return response
        if stream is None:
            response.success, response.message = False, 'nothing to cancel: no plan is streaming'
            return response
        response.success, response.message = True, self.session.cancel_message(stream)
        self._report(stream.job.request_id, Report(Level.WARN, response.message))
        return response

    def _stop_stream(self):
        # A new plan replaces the stream of the old one: no stale waypoint after the switch.
        for timer in self._stream_timers:
            timer.cancel()
            self.destroy_timer(timer)
        self._stream_timers = []
        return self.session.stop()

    def _send_waypoint(self):
        stream = self.session.stream
        if stream is None:
            return
        self.outputs.waypoint(stream, stream.take())
        if stream.done:
            self._stop_stream()
            # The plan has gone out: judge where the cable comes to rest, and servo it.
            self._start_ending(stream)

    def _start_ending(self, stream, departure=None):
        self.session.end_plan(stream, self._now_ns(), departure)
        self._ending_timer = self.create_timer(
            ENDING_PERIOD, self._end_plan, callback_group=self._plan_group)

    def _watch_plan(self):
        """Stop a running plan the cable has left; once at rest it is planned again."""
        try:
            departure = self.session.watch_step()
        except Exception as error:  # noqa: B902 - a bad current shape must not kill the node
            self.get_logger().warning(f'watching the plan: {error}', throttle_duration_sec=1.0)
            return
        if departure is None:
            return
        stream = self._stop_stream()
        if stream is None:
            return
        self.get_logger().warning(
            f'target {stream.job.request_id}: the cable left its plan on the way to step '
            f'{departure.step} of {len(stream.positions) - 1}: '
            f'{1e3 * departure.deviation:.1f} mm from every planned shape so far, beyond '
            f'plan_deviation {1e3 * stream.job.settings.plan_deviation:.1f} mm; the grippers '
            'stop, and once the cable is at rest it is planned again from there')
        self._start_ending(stream, departure)

    def _end_plan(self):
        ending = self.session.ending
        try:
            step = self.session.ending_step()
        except Exception as error:  # noqa: B902 - a bad current shape must not kill the node
            self.get_logger().warning(f'servoing: {error}', throttle_duration_sec=1.0)
            return
        if ending is None or step is None:
            return
        if step.replan:
            self._stop_ending()
            try:
                job = self.session.recovery_job(ending)
            except ValueError as error:
                self._report(ending.job.request_id, Report(
                    Level.WARN, f'gave up: the cable left its plan and cannot be planned from: '
                    f'{error}'), interface.OUTCOME_STATUS)
                return
            if ending.departure is None:
                self.get_logger().warning(
                    f'target {job.request_id}: servoed, the cable stays {1e3 * step.error:.1f} '
                    f'mm from the target, predicted {1e3 * ending.predicted:.1f} mm: it left '
                    'the plan (another buckling mode?); planning again from where it is')
            else:
                self.get_logger().info(
                    f'target {job.request_id}: the cable is at rest {1e3 * step.error:.1f} mm '
                    'from the target: planning again from where it is')
            replaced = self.worker.submit(job)
            if replaced is not None:
                self._report_superseded(replaced)
            return
        if step.poses is not None:
            self.outputs.poses(ending.job, self._now_ns(), step.poses)
        if step.outcome is not None:
            self._stop_ending()
            self._report(ending.job.request_id, ending_report(ending, step),
                         interface.OUTCOME_STATUS)

    def _stop_ending(self):
        if self._ending_timer is not None:
            self._ending_timer.cancel()
            self.destroy_timer(self._ending_timer)
            self._ending_timer = None
        return self.session.stop_ending()

    # --- status --------------------------------------------------------------------------------

    def _report_superseded(self, job):
        self._report(job.request_id, Report(
            Level.WARN, f'superseded: target {job.request_id} was replaced by a newer target '
            'before its plan was published'))

    def _report(self, request_id, report, name=interface.PLAN_STATUS):
        text = f'target {request_id}: {report.message} ' + ' '.join(
            f'{k}={v}' for k, v in report.values)
        # rclpy refuses a logging call site that changes severity: one call per severity.
        if report.level is Level.OK:
            self.get_logger().info(text)
        elif report.level is Level.WARN:
            self.get_logger().warning(text)
        else:
            self.get_logger().error(text)
        self.outputs.status(name, Report(
            report.level, report.message, (('request', request_id),) + tuple(report.values)))

    def _report_state(self):
        # Like diagnostic_updater's 1 Hz status: whether the planner can plan right now.
        self.outputs.status(interface.STATE_STATUS, self.session.state_report(
            self._now_ns(), self.param('max_shape_age'), self.worker.busy,
            self._waiting_for_clock(), point_count))


def main(args=None):
    """Run the planner node until shut down."""
    return runner.run(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
