"""
The closed loop as one state machine: events in, actions out, one phase at a time (no ROS).

:class:`ClosedLoop` makes every decision of the planner between a target and its outcome: it
takes events (a target, a job's outcome, a tick of a timer, cancel) and returns the actions that
follow (:mod:`scope_ros.planning.actions`: submit this job, publish this plan, send these
poses, say this, run these timers). The planner node turns messages into events and actions
into messages and owns the timers; the offline runner (:mod:`scope_ros.planning.simulation`)
drives the same class with a simulated clock, so no sequencing is written twice.

Phases (:class:`Phase`): a target is PLANNING while its first plan is solved and nothing
runs; its plan is EXECUTING while its waypoints stream (watched, where the method's shapes are
the rod's); once the last waypoint is out (or the cable left the plan and the grippers stopped)
it is SETTLING until the cable rests, then SERVOING while a physical plan's final poses are
corrected; a cable at rest off its plan is PLANNING_AGAIN from where it is (at most RECOVERIES
times), then executes that plan; DONE once its outcome is said. A new target does not stop what
runs until its plan is accepted; a plan refused leaves the running one as it was.
"""

import dataclasses
import enum
import typing

from scope_ros.planning import reports
from scope_ros.planning.actions import (Announce, Answer, Log, OfferReplan, PublishPlan,
                                        Say, Schedule, SendPoses, Submit)
from scope_ros.planning.ending import Ending, ending_of, Watch, watch_of
from scope_ros.planning.observations import Observations
from scope_ros.planning.reports import Channel, Counts, Level, Reason, Report
from scope_ros.planning.requests import compression, refusal, Requests, why_refused
from scope_ros.planning.stream import Stream


class Phase(enum.Enum):
    """What the loop is doing (see the module's docstring)."""

    IDLE = 'idle'
    PLANNING = 'planning'
    EXECUTING = 'executing'
    SETTLING = 'settling'
    SERVOING = 'servoing'
    PLANNING_AGAIN = 'planning again'
    DONE = 'done'

    @property
    def streaming(self):
        """Tell whether waypoints are going out."""
        return self is Phase.EXECUTING

    @property
    def ending(self):
        """Tell whether a plan's end is judged (and servoed)."""
        return self in (Phase.SETTLING, Phase.SERVOING)


class ClosedLoop:
    """
    The planner's state and decisions, from each target to its outcome.

    Parameters
    ----------
    decode : callable
        ``decode(observation) -> FramedShape``: reads a received current shape.
    settings : scope_ros.planning.settings.Settings
        The parameters now (:meth:`configure` renews them).

    Attributes
    ----------
    phase : Phase
        What the loop is doing.
    plan : scope_ros.core.PlanResult or None
        The last plan sent (or replanned).
    stream : Stream or None
        The plan whose waypoints are going out (EXECUTING).
    ending : Ending or None
        The plan whose end is judged (SETTLING, SERVOING).
    counts : scope_ros.planning.reports.Counts
        Targets, plans, replans, departures so far; the last replan's latency.

    """

    def __init__(self, decode, settings):
        self.observations = Observations(decode)
        self.requests = Requests(self.observations)
        self.settings = settings
        self.phase = Phase.IDLE
        self.plan = None
        self.stream: typing.Optional[Stream] = None
        self.watch: typing.Optional[Watch] = None
        self.ending: typing.Optional[Ending] = None
        self.counts = Counts()
        self._generation = 0
        self._unanswered = None         # the last request submitted whose plan is not yet said
        self._cancelled_through = 0     # results of requests up to this one are dropped
        self._recovering = None         # the recovery job being solved (PLANNING_AGAIN)

    # --- events: configuration and observations ---------------------------------------------

    def configure(self, settings):
        """Plan the next requests with ``settings`` (an accepted parameter update)."""
        self.settings = settings

    def observe(self, message, received_ns, from_tracker=False):
        """Keep the latest current shape (read when planned from or compared with a plan)."""
        self.observations.observe(message, received_ns, from_tracker)

    def reset_length(self):
        """Forget the cable's kept length: the next current shape planned from sets it."""
        self.requests.renew_length()

    # --- events: targets and outcomes ---------------------------------------------------------

    def target(self, read, now_ns, received_at=0.0, clock_ready=True):
        """Take a target, which ``read`` returns as a FramedShape: its job, or its refusal."""
        self.counts = self.counts.plus(requests=1)
        request_id = self.counts.requests
        settings = self.settings
        try:
            if not clock_ready:
                raise reports.Refused(
                    'use_sim_time is true and no /clock message has come yet: a plan could not '
                    'be stamped or streamed; publish /clock or set use_sim_time false',
                    Reason.NO_CLOCK)
            self.observations.check_fresh(settings.request.max_shape_age, now_ns)
            job = self.requests.job(request_id, read(), settings, received_at, self.plan)
        except ValueError as error:  # ShapeError included: the request cannot be planned
            return [Say(request_id, why_refused(error).report(), Channel.PLAN)]
        except Exception as error:  # noqa: B902 - a bad message must not kill the planner
            return [Say(request_id, reports.Refused(
                f'cannot read the target: {type(error).__name__}: {error}',
                Reason.UNREADABLE).report(), Channel.PLAN)]
        self._unanswered = request_id
        if self.phase in (Phase.IDLE, Phase.DONE):
            self.phase = Phase.PLANNING
        return [Submit(job)]

    def finished(self, outcome, now_ns):
        """Take a job's outcome (a result, or superseded by a newer request)."""
        job = outcome.job
        if outcome.superseded:
            return self._superseded(job)
        if job.is_replan:
            return self._replanned(job, outcome.result)
        if job.request_id <= self._cancelled_through:
            return []                   # cancelled while it was solved: already said
        return self._planned(job, outcome.result, now_ns)

    def not_published(self, job, error):
        """Take a plan whose messages could not go out: stop it and say why."""
        self._stop_run()
        self._rest()
        return [Schedule(), Say(job.request_id, Report(
            Level.ERROR, f'not published: {type(error).__name__}: {error}',
            (('reason', Reason.NOT_PUBLISHED.value),)), Channel.PLAN)]

    def _superseded(self, job):
        if job.is_recovery:
            if self._recovering is not job:
                return []
            self._recovering = None
            self._rest()
            return [Say(job.request_id, reports.gave_up_report(
                'superseded: a newer target was sent while the cable was planned again',
                Reason.SUPERSEDED), Channel.OUTCOME)]
        self._answered(job.request_id)
        return [Say(job.request_id, reports.superseded_report(job), Channel.PLAN)]

    def _planned(self, job, result, now_ns):
        if job.is_recovery and self._recovering is not job:
            return []                   # its target was cancelled or replaced meanwhile
        refused = refusal(job, result)
        if refused is not None and job.is_recovery:
            self._recovering = None
            self._rest()
            return [Say(job.request_id, reports.gave_up_report(
                f'the cable left its plan, and the plan from where it is failed: '
                f'{refused.message}', Reason.RECOVERY_FAILED), Channel.OUTCOME)]
        if refused is not None:
            self._answered(job.request_id)
            if self.phase is Phase.PLANNING:
                self._rest()
            return [Say(job.request_id, refused, Channel.PLAN)]
        self._stop_run()
        self._recovering = None
        if not job.is_recovery:
            self._answered(job.request_id)
        self.plan = result
        self.counts = self.counts.plus(plans=1)
        self._generation += 1
        self.stream = Stream.of(result, job, now_ns, self._generation)
        self.watch = watch_of(job, result, now_ns)
        self.phase = Phase.EXECUTING
        announce = Announce.LOG if job.is_recovery else Announce.STATUS
        actions = [PublishPlan(job, result, now_ns, announce)] + self._send_waypoint(now_ns)
        if self.stream is not None:
            loop = job.settings.loop
            actions.append(Schedule(job.settings.step_duration,
                                    None if loop.replan_rate is None else 1.0 / loop.replan_rate,
                                    look=self.watch is not None))
        return actions

    def _replanned(self, job, result):
        """Stream a replan in place of its plan if it is still wanted."""
        stream = self.stream
        if stream is None or job.replan.generation != stream.generation:
            return []                   # a newer plan, or the stream ended: too late
        if not result.success:
            return [Log.fault('replan failed, the stream goes on', result.reason)]
        reason = compression(result, job.settings)
        if reason:
            return [Log.fault('replan refused, the stream goes on', reason)]
        if not stream.replace(result, job.replan):
            return []                   # solved too late to use
        if self.watch is not None:
            self.watch = watch_of(stream.job, result, job.replan.step0_due_ns)
        self.plan = result
        self.counts = dataclasses.replace(self.counts.plus(replans=1),
                                          replan_latency=job.replan.latency())
        return [PublishPlan(job, result, job.replan.step0_due_ns, Announce.NONE)]

    # --- events: timers -----------------------------------------------------------------------

    def waypoint_due(self, now_ns):
        """Send the streaming plan's next waypoint; once its last is out, judge its end."""
        if self.stream is None:
            return []
        return self._send_waypoint(now_ns)

    def replan_due(self, now_ns, solver_busy):
        """Offer a replan of the streaming plan from the latest current shape (replan_rate)."""
        if self.stream is None or solver_busy:
            return []
        try:
            job = self.requests.replan_job(self.stream, self.plan, now_ns,
                                           self.settings.request.max_shape_age)
        except Exception as error:  # noqa: B902 - a bad current shape must not kill the node
            return [Log.fault('no replan', error)]
        return [] if job is None else [OfferReplan(job)]

    def look(self, now_ns):
        """Compare the latest current shape, if new, with the running plan or its end."""
        if self.phase is Phase.EXECUTING and self.watch is not None:
            return self._watch_step(now_ns)
        if self.phase.ending:
            return self._ending_step(now_ns)
        return []

    def cancel(self, now_ns):
        """Stop what runs, and drop a request being solved; say what was stopped."""
        actions = []
        if self.phase is Phase.EXECUTING:
            stream = self.stream
            actions.append(self._cancelled(stream.job, Channel.PLAN, (
                f'cancelled: the waypoints of target {stream.job.request_id} stopped after '
                f'step {stream.next_step - 1} of {stream.steps - 1}')))
        elif self.phase.ending:
            ending = self.ending
            actions.append(self._cancelled(ending.job, Channel.OUTCOME, (
                f'cancelled: servoing of target {ending.job.request_id} stopped after '
                f'{ending.end.corrections} corrections')))
        elif self.phase is Phase.PLANNING_AGAIN:
            job = self._recovering
            actions.append(self._cancelled(job, Channel.OUTCOME, (
                f'cancelled: target {job.request_id} was being planned again from where its '
                'cable rests; that plan will not run')))
        if self._unanswered is not None:
            request_id = self._unanswered
            self._cancelled_through = request_id
            self._answered(request_id)
            actions.append(Say(request_id, reports.cancelled_report(
                f'cancelled: target {request_id} before its plan was published'),
                Channel.PLAN))
        if not actions:
            return [Answer(False, 'nothing to cancel: no plan is streaming')]
        self._stop_run()
        self._recovering = None
        self._rest()
        return [Answer(True, actions[0].report.message), Schedule()] + actions

    # --- the state ----------------------------------------------------------------------------

    def state(self, now_ns, solving, waiting_for_clock, point_count):
        """Return the 1 Hz state status (``point_count(message)`` counts a shape's points)."""
        latest = self.observations.latest
        return reports.state_report(
            self.counts, self.phase, self.observations.age(now_ns),
            self.settings.request.max_shape_age, solving, waiting_for_clock,
            None if latest is None else point_count(latest.message))

    # --- inside -------------------------------------------------------------------------------

    def _answered(self, request_id):
        if self._unanswered == request_id:
            self._unanswered = None

    def _rest(self):
        """Nothing runs any more: PLANNING while a newer target is solved, else DONE."""
        self.phase = Phase.DONE if self._unanswered is None else Phase.PLANNING

    @staticmethod
    def _cancelled(job, channel, message):
        return Say(job.request_id, reports.cancelled_report(message), channel)

    def _stop_run(self):
        """Stop the stream or the ending that runs (a new plan replaces it), without a word."""
        self.stream = self.watch = self.ending = None

    def _send_waypoint(self, now_ns):
        stream = self.stream
        waypoint = stream.take()
        actions = [SendPoses(stream.job, waypoint.due_ns, waypoint.poses, waypoint.step)]
        if stream.done:
            # The plan has gone out: judge where the cable comes to rest, and servo it.
            actions += self._end_stream(now_ns, departed=False)
        return actions

    def _end_stream(self, now_ns, departed):
        """Stop the stream; judge (and servo) its plan's end once the cable rests."""
        stream, self.stream, self.watch = self.stream, None, None
        self.ending = ending_of(stream, self.plan, self.observations.latest, now_ns, departed)
        self.phase = Phase.SETTLING
        return [Schedule(look=True)]

    def _new_shape(self, record, like, kind):
        """
        Return ((time s, points), []) of the latest current shape if ``record`` has not seen it.

        (None, []) when none is new; (None, [a Log of ``kind``]) when it cannot be read.
        """
        latest = self.observations.newer_than(record.seen_ns)
        if latest is None:
            return None, []
        record.seen_ns = latest.received_ns
        try:
            return (latest.received_ns * 1e-9, self.observations.points(like)), []
        except Exception as error:  # noqa: B902 - a bad current shape must not kill the node
            return None, [Log.fault(kind, error)]

    def _watch_step(self, now_ns):
        """Stop a running plan the cable has left; once at rest it is planned again."""
        watch = self.watch
        seen, said = self._new_shape(watch, watch.monitor.trajectory[0], 'watching the plan')
        if seen is None:
            return said
        departure = watch.monitor.observe(*seen)
        if departure is None:
            return []
        self.counts = self.counts.plus(departures=1)
        stream = self.stream
        log = Log(Level.WARN, (
            f'target {stream.job.request_id}: the cable left its plan on the way to step '
            f'{departure.step} of {stream.steps - 1}: {1e3 * departure.deviation:.1f} mm from '
            'every planned shape so far, beyond plan_deviation '
            f'{1e3 * stream.job.settings.loop.plan_deviation:.1f} mm; the grippers stop, and '
            'once the cable is at rest it is planned again from there'), throttled=False)
        return [log] + self._end_stream(now_ns, departed=True)

    def _ending_step(self, now_ns):
        """Feed the ending the latest current shape if it is new; act on its step."""
        ending = self.ending
        seen, said = self._new_shape(ending, ending.end.target, 'servoing')
        if seen is None:
            return said
        step = ending.end.observe(*seen)
        if step.replan:
            return self._plan_again(ending, step)
        self.phase = Phase.SERVOING if ending.end.judged else Phase.SETTLING
        actions = []
        if step.poses is not None:
            actions.append(SendPoses(ending.job, now_ns, step.poses, None))
        if step.outcome is not None:
            self.ending = None
            self._rest()
            actions += [Schedule(), Say(ending.job.request_id,
                                        reports.ending_report(ending, step), Channel.OUTCOME)]
        return actions

    def _plan_again(self, ending, step):
        """Plan the target again from where its cable, off its plan, came to rest."""
        self.ending = None
        try:
            job = self.requests.recovery_job(ending.job)
        except ValueError as error:
            self._rest()
            return [Schedule(), Say(ending.job.request_id, reports.gave_up_report(
                f'the cable left its plan and cannot be planned from: {error}',
                Reason.RECOVERY_FAILED), Channel.OUTCOME)]
        if ending.departed:
            text = (f'target {job.request_id}: the cable is at rest {1e3 * step.error:.1f} mm '
                    'from the target: planning again from where it is')
            log = Log(Level.OK, text, throttled=False)
        else:
            log = Log(Level.WARN, (
                f'target {job.request_id}: servoed, the cable stays {1e3 * step.error:.1f} mm '
                f'from the target, predicted {1e3 * ending.predicted:.1f} mm: it left the plan '
                '(another buckling mode?); planning again from where it is'), throttled=False)
        self._recovering = job
        self.phase = Phase.PLANNING_AGAIN
        return [Schedule(), log, Submit(job)]
