"""
The SCOPE planning node (``ros2 run scope_ros planner``): shapes in, timed plans out.

Subscribes ``current_shape`` and ``target_shape`` (nav_msgs/Path). Every target is planned from
the latest current shape; the plan goes out as ``planned_trajectory`` (latched),
``planned_shapes`` (RViz), ``gripper_trajectory``, and as waypoints streamed on
``left_gripper/waypoint`` and ``right_gripper/waypoint`` one step at a time. The outcome of every
request, planned or refused and why, goes to ``/diagnostics`` and the log.

The node is thin: it turns messages into events of the ROS-free
:class:`~scope_ros.planning.loop.ClosedLoop`, and the loop's actions
(:mod:`scope_ros.planning.actions`) into messages, timers and jobs for the solver thread
(:class:`~scope_ros.planning.worker.PlanWorker`).
"""

import dataclasses
import sys
import time

from nav_msgs.msg import Path
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from scope_ros.planning import actions as act
from scope_ros.planning.loop import ClosedLoop
from scope_ros.planning.methods import Methods
from scope_ros.planning.parameters import PARAMETERS
from scope_ros.planning.reports import Channel, Level
from scope_ros.planning.settings import Settings
from scope_ros.planning.worker import Outcome, PlanWorker
from scope_ros.ros import interface, messages, runner
from scope_ros.ros.outputs import PlannerOutputs
from scope_ros.ros.parameters import declare
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import Trigger

NODE_NAME = interface.PLANNER_NODE

SHUTDOWN_WAIT = 1.0
"""Seconds the node waits for a solve in progress when it is shut down."""

LOOK_PERIOD = 0.02
"""Seconds between looks at the latest current shape while a plan runs or ends (a tracker's
rate is 10-60 Hz)."""

CHANNELS = {Channel.PLAN: interface.PLAN_STATUS, Channel.OUTCOME: interface.OUTCOME_STATUS}
"""The status name of each of the loop's channels."""


class PlannerNode(Node):
    """
    Plans every target from the latest current shape and streams the grippers' waypoints.

    Threads: the executor's callbacks validate requests (so a bad one is refused at once) and
    publish; the :class:`~scope_ros.planning.worker.PlanWorker` solves on its own thread, so a
    long solve does not hold up current shapes, new targets or the state status; a quick job
    (a small ``scope`` plan) is solved in the target's callback when that thread is idle. A
    finished job comes back to the executor through a guard condition; targets, plans, timers
    and cancels share one mutually exclusive callback group, so a preempted stream cannot send
    after its successor started.

    Parameters
    ----------
    solver : object, optional
        What solves a job: ``solver.solve(job) -> PlanResult``;
        :class:`~scope_ros.planning.methods.Methods` by default. If it has ``solver.quick(job)
        -> bool``, a quick job is solved on the executor's thread when the solver thread is idle.
    **kwargs
        Passed to :class:`rclpy.node.Node` (context, parameter_overrides, cli_args ...).

    """

    def __init__(self, solver=None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # Settings are built once per accepted update, not read from rclpy for every target.
        self._values = declare(self, PARAMETERS)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.solver = solver or Methods()
        self.loop = ClosedLoop(messages.observed_shape, Settings.from_values(self._values))
        self._loop_timers, self._answer, self._logged = [], None, {}
        self._handlers = {act.Submit: self._do_submit, act.OfferReplan: self._do_offer_replan,
                          act.PublishPlan: self._do_publish_plan, act.SendPoses: self._do_send,
                          act.Say: self._do_say, act.Log: self._do_log,
                          act.Schedule: self._do_schedule, act.Answer: self._do_answer}
        group = self._group = MutuallyExclusiveCallbackGroup()
        self.outputs = PlannerOutputs(self)
        # Best effort accepts both reliable and best-effort publishers (e.g. a perception
        # node using sensor QoS); only the latest shape matters. Paths are taken as their
        # bytes and read with numpy when planned from (rclpy's objects: 0.3 ms for 20 poses).
        self.create_subscription(Path, interface.CURRENT_SHAPE, self._on_current,
                                 qos_profile_sensor_data, raw=True)
        self.create_subscription(PointCloud2, interface.CURRENT_SHAPE_CLOUD,
                                 lambda msg: self._on_current(msg, from_tracker=True),
                                 qos_profile_sensor_data)
        # In the plan group: a request solved at once publishes its plan from this callback.
        self.create_subscription(Path, interface.TARGET_SHAPE, self._on_target,
                                 interface.REQUESTS, callback_group=group, raw=True)
        # On the steady clock: with use_sim_time and no /clock yet, ROS time stands still, and
        # the state status is what tells the user so.
        self.create_timer(1.0, self._report_state, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._solved_signal = self.create_guard_condition(self._on_solved, callback_group=group)
        self.create_service(Trigger, interface.CANCEL, self._on_cancel, callback_group=group)
        self.create_service(Trigger, interface.RESET_CABLE_LENGTH, self._on_reset_length)
        self.worker = PlanWorker(self.solver.solve, self._solved_signal.trigger)
        self.get_logger().info('SCOPE planner ready: waiting for current_shape and target_shape')

    # --- what tests and tools read ----------------------------------------------------------

    def param(self, name):
        """Return the current value of a parameter."""
        return self.get_parameter(name).value

    plan = property(lambda self: self.loop.plan, doc='The last plan sent (or replanned).')
    plans = property(lambda self: self.loop.counts.plans, doc='Plans sent.')
    requests = property(lambda self: self.loop.counts.requests, doc='Targets received.')
    replans = property(lambda self: self.loop.counts.replans, doc='Replans streamed.')
    replan_latency = property(lambda self: self.loop.counts.replan_latency,
                              doc='Seconds the last replan took to be streamed.')
    streaming = property(lambda self: self.loop.phase.streaming,
                         doc="Whether a plan's waypoints are going out.")

    def current_shape(self):
        """Return the latest current shape's points (M, 3), or None before the first."""
        shape = self.loop.observations.shape()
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

    # --- events -------------------------------------------------------------------------------

    def _on_parameters_set(self, parameters):
        self._values.update((p.name, p.value) for p in parameters if p.name in self._values)
        self.loop.configure(Settings.from_values(self._values))
        if any(p.name == 'cable_length' for p in parameters):
            self.loop.reset_length()            # a new value renews the kept one

    def _on_current(self, msg, from_tracker=False):
        self.loop.observe(msg, self._now_ns(), from_tracker)

    def _on_target(self, data):
        received_at = time.perf_counter()
        self._act(self.loop.target(lambda: messages.shape_from_path_bytes(data, 'target shape'),
                                   self._now_ns(), received_at, not self._waiting_for_clock()))

    def _on_solved(self):
        for outcome in self.worker.take():
            self._finished(outcome)

    def _finished(self, outcome):
        try:
            self._act(self.loop.finished(outcome, self._now_ns()))
        except Exception as error:  # noqa: B902 - a bad plan must not stop the planner
            if not self.context.ok():
                raise           # shut down mid-publish (Ctrl-C): nothing can be said
            self._act(self.loop.not_published(outcome.job, error))

    def _on_cancel(self, request, response):
        self._act(self.loop.cancel(self._now_ns()))
        response.success, response.message = self._answer.success, self._answer.message
        return response

    def _on_reset_length(self, request_, response):
        self.loop.reset_length()
        response.success = True
        response.message = 'cable length renewed: the next current shape sets it'
        self.get_logger().info(response.message)
        return response

    def _waypoint_due(self):
        self._act(self.loop.waypoint_due(self._now_ns()))

    def _replan_due(self):
        self._act(self.loop.replan_due(self._now_ns(), self.worker.busy))

    def _look(self):
        self._act(self.loop.look(self._now_ns()))

    # --- actions ------------------------------------------------------------------------------

    def _act(self, actions):
        for action in actions:
            self._handlers[type(action)](action)

    def _do_submit(self, action):
        # A quick job is solved here when the solver thread is idle (see Methods.quick).
        quick = getattr(self.solver, 'quick', None)
        if quick is not None and quick(action.job):
            outcome = self.worker.solve_now(action.job)
            if outcome is not None:
                self._finished(outcome)
                return
        replaced = self.worker.submit(action.job)
        if replaced is not None:
            self._finished(Outcome(replaced, None))

    def _do_offer_replan(self, action):
        self.worker.offer_replan(action.job)

    def _do_publish_plan(self, action):
        job = action.job
        published = self.outputs.plan(action.result, job, action.stamp_ns)
        if action.announce is act.Announce.STATUS:
            self._report(job.request_id, action.report(published - job.received_at))
        elif action.announce is act.Announce.LOG:
            report = action.report(published - job.received_at)
            self.get_logger().info(f'target {job.request_id}: planned again: {report.message}')

    def _do_send(self, action):
        self.outputs.poses(action.job, action.stamp_ns, action.poses)

    def _do_say(self, action):
        self._report(action.request_id, action.report, CHANNELS[action.channel])

    def _do_log(self, action):
        if action.throttled:
            # A fault that repeats with every frame is said once a second, per kind.
            now, last = time.monotonic(), self._logged.get(action.kind)
            if last is not None and now - last < 1.0:
                return
            self._logged[action.kind] = now
        # rclpy refuses a logging call site that changes severity: one call per severity.
        if action.level is Level.OK:
            self.get_logger().info(action.text)
        elif action.level is Level.WARN:
            self.get_logger().warning(action.text)
        else:
            self.get_logger().error(action.text)

    def _do_schedule(self, action):
        # The timers asked for, each restarted now: a new plan's stream never sends a stale
        # waypoint after the switch.
        for timer in self._loop_timers:
            timer.cancel()
            self.destroy_timer(timer)
        self._loop_timers = [
            self.create_timer(period, callback, callback_group=self._group)
            for callback, period in ((self._waypoint_due, action.waypoints),
                                     (self._replan_due, action.replans),
                                     (self._look, LOOK_PERIOD if action.look else None))
            if period is not None]

    def _do_answer(self, action):
        self._answer = action

    # --- status --------------------------------------------------------------------------------

    def _report(self, request_id, report, name=interface.PLAN_STATUS):
        text = f'target {request_id}: {report.message} ' + ' '.join(
            f'{k}={v}' for k, v in report.values)
        self._do_log(act.Log(report.level, text, throttled=False))
        self.outputs.status(name, dataclasses.replace(
            report, values=(('request', request_id),) + tuple(report.values)))

    def _report_state(self):
        # Like diagnostic_updater's 1 Hz status: whether the planner can plan right now.
        self.outputs.status(interface.STATE_STATUS, self.loop.state(
            self._now_ns(), self.worker.busy, self._waiting_for_clock(), messages.point_count))


def main(args=None):
    """Run the planner node until shut down."""
    return runner.run(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
