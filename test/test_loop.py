"""
The closed loop's state machine without ROS (scope_ros.planning.loop.ClosedLoop).

A small synchronous driver stands where the node (or the offline runner) stands: it feeds the
loop events (targets, outcomes of jobs it solves with the package's methods, timer ticks, the
shapes a test makes up) and records the actions it gets back. No robot: each test says what the
tracker sees, so every branch is reached on purpose.
"""

import numpy as np
import pytest
from scope_ros.core import shapes
from scope_ros.core.request import FramedShape
from scope_ros.core.result import failure, Status
from scope_ros.planning import actions as act
from scope_ros.planning.ending import RECOVERIES
from scope_ros.planning.loop import ClosedLoop, Phase
from scope_ros.planning.methods import Methods
from scope_ros.planning.parameters import DEFAULTS
from scope_ros.planning.reports import Channel, Level, Reason
from scope_ros.planning.settings import Settings
from scope_ros.planning.worker import Outcome
from scope_ros.sim import tasks

SECOND = 1_000_000_000
FRAME = SECOND // 30
"""A tracker frame (ns)."""

METHODS = Methods()
"""One registry for the module: SCOPE's problems and the rod's planners are built once."""


def xyz(points):
    return np.column_stack([points, np.zeros(len(points))])


class Driver:
    """Carries out a ClosedLoop's actions at once; holds jobs where ``hold`` says so."""

    def __init__(self, **overrides):
        values = {**DEFAULTS, 'method': 'scope_physical', 'step_duration': 0.5,
                  'max_shape_age': 0.0, **overrides}
        self.settings = Settings.from_values(values)
        self.loop = ClosedLoop(lambda o: FramedShape('world', o.message), self.settings)
        self.now = 0
        self.says, self.sent, self.logs, self.published = [], [], [], []
        self.schedule, self.answer = act.Schedule(), None
        self.held, self.hold = [], False
        self.results = {}                   # request id: result a test forces

    # --- events -------------------------------------------------------------------------------

    def target(self, shape):
        self.act(self.loop.target(lambda: FramedShape('world', xyz(shape)), self.now))

    def see(self, shape, frames=1):
        """Show ``shape`` for ``frames`` tracker frames; the loop looks at each."""
        for _ in range(frames):
            self.now += FRAME
            self.loop.observe(xyz(shape), self.now)
            if self.schedule.look:
                self.act(self.loop.look(self.now))

    def waypoints(self, count=None):
        """Let the waypoint timer tick ``count`` times (all: until the stream ends)."""
        ticks = 0
        while self.loop.phase is Phase.EXECUTING and (count is None or ticks < count):
            self.now += int(self.settings.step_duration * SECOND)
            self.act(self.loop.waypoint_due(self.now))
            ticks += 1

    def release(self):
        """Solve the jobs held so far."""
        held, self.held = self.held, []
        for job in held:
            self.solve(job)

    def solve(self, job):
        result = self.results.pop(job.request_id, None) or METHODS.solve(job)
        self.act(self.loop.finished(Outcome(job, result), self.now))

    # --- actions ------------------------------------------------------------------------------

    def act(self, actions):
        for action in actions:
            if isinstance(action, (act.Submit, act.OfferReplan)):
                if self.hold:
                    self.held.append(action.job)
                else:
                    self.solve(action.job)
            elif isinstance(action, act.PublishPlan):
                self.published.append(action)
            elif isinstance(action, act.SendPoses):
                self.sent.append(action)
            elif isinstance(action, act.Say):
                self.says.append(action)
            elif isinstance(action, act.Log):
                self.logs.append(action)
            elif isinstance(action, act.Schedule):
                self.schedule = action
            elif isinstance(action, act.Answer):
                self.answer = action

    def said(self, channel):
        return [say for say in self.says if say.channel is channel]


START, TARGET = tasks.task('U->QSW')


def executing(**overrides):
    """Return a driver whose physical U->QSW plan streams, two waypoints out."""
    driver = Driver(**overrides)
    driver.see(START)
    driver.target(TARGET)
    assert driver.loop.phase is Phase.EXECUTING
    driver.waypoints(1)
    return driver


def settled_at(driver, shape, most=600):
    """Show ``shape`` (with 0.3 mm of noise) until the loop acts on it; return what it did."""
    rng = np.random.default_rng(4)
    sent, says = len(driver.sent), len(driver.says)
    for _ in range(most):
        driver.see(shape + rng.normal(0.0, 3e-4, shape.shape))
        if (len(driver.sent) > sent or len(driver.says) > says
                or driver.loop.phase is Phase.PLANNING_AGAIN):
            return driver
    raise AssertionError(f'the loop did nothing in {most} frames; phase {driver.loop.phase}')


def test_a_target_goes_through_its_phases_to_its_outcome():
    driver = Driver()
    assert driver.loop.phase is Phase.IDLE
    driver.see(START)
    driver.hold = True
    driver.target(TARGET)
    assert driver.loop.phase is Phase.PLANNING and len(driver.held) == 1
    driver.release()
    assert driver.loop.phase is Phase.EXECUTING
    (plan,) = driver.published
    assert plan.announce is act.Announce.STATUS and driver.schedule.look   # watched
    assert driver.schedule.waypoints == 0.5 and driver.sent[0].step == 0
    driver.waypoints()
    # Every step went out in its slot, then the end is judged on what is seen.
    assert [s.step for s in driver.sent] == list(range(20))
    assert driver.loop.phase is Phase.SETTLING and driver.schedule.waypoints is None
    settled_at(driver, plan.result.trajectory[-1])
    (outcome,) = driver.said(Channel.OUTCOME)
    assert outcome.report.message.startswith('reached') and driver.loop.phase is Phase.DONE
    assert driver.schedule == act.Schedule()            # no timer left running


@pytest.mark.parametrize('offset, drift, outcome, corrected', [
    (0.0, 0.0, 'reached', False), (0.003, 0.0, 'closest', True),
    (0.0015, 0.002, 'gave up', False)])
def test_servoing_ends_reached_closest_or_gave_up(offset, drift, outcome, corrected):
    # Seen at the plan's end (reached at once), 3 mm off whatever the corrections do (two
    # rejected: the closest), or never at rest (the 3 s time limit runs out: gave up).
    driver = executing(servo_time_limit=3.0 if drift else 30.0)
    driver.waypoints()
    last = driver.published[-1].result.trajectory[-1]
    rng = np.random.default_rng(5)
    for frame in range(600):
        moved = offset + drift * frame / 30.0
        driver.see(last + [0.0, moved] + rng.normal(0.0, 3e-4, last.shape))
        if driver.said(Channel.OUTCOME):
            break
    (said,) = driver.said(Channel.OUTCOME)
    values = dict(said.report.values)
    assert values['outcome'] == outcome and driver.loop.phase is Phase.DONE
    assert (int(values['corrections']) > 0) is corrected
    if outcome == 'closest':
        # Corrections went out as poses after the plan, stamped when sent.
        assert all(s.step is None for s in driver.sent[20:]) and len(driver.sent) > 20


def test_a_departure_stops_the_plan_and_plans_again_from_where_the_cable_rests():
    driver = executing()
    driver.waypoints(2)
    shown = len(driver.sent)
    away = driver.published[0].result.trajectory[2] + [0.0, 0.04]   # 40 mm off every shape
    driver.see(away, frames=3)                                      # CONFIRM frames in a row
    assert driver.loop.phase is Phase.SETTLING and driver.loop.counts.departures == 1
    assert driver.schedule.waypoints is None and driver.logs[-1].text.count('left its plan')
    driver.waypoints()                                              # the timer was stopped
    assert len(driver.sent) == shown
    driver.hold = True
    settled_at(driver, away)
    assert driver.loop.phase is Phase.PLANNING_AGAIN
    (job,) = driver.held
    assert job.recovery == 1 and job.request_id == 1
    assert shapes.shape_error(job.request.start, away).mean < 5e-4  # from where it rests
    driver.release()
    assert driver.loop.phase is Phase.EXECUTING
    # The target has its plan status already: the plan from where it rests is only logged.
    assert [p.announce for p in driver.published] == [act.Announce.STATUS, act.Announce.LOG]


def test_a_wrong_mode_is_planned_again_at_most_the_allowed_times():
    # At rest 35 mm off its prediction, where no correction moves it (another buckling mode):
    # planned again from there, RECOVERIES times; after that its servoing ends it.
    driver = executing()
    stuck = TARGET + [0.0, 0.035]
    recoveries = []
    for _ in range(100):                    # each pass acts once: a correction, or a plan
        if driver.said(Channel.OUTCOME):
            break
        driver.waypoints()
        settled_at(driver, stuck)
        if driver.loop.phase is Phase.EXECUTING:
            recoveries.append(driver.published[-1])
    assert driver.said(Channel.OUTCOME) and len(recoveries) == RECOVERIES
    assert [p.job.recovery for p in recoveries] == list(range(1, RECOVERIES + 1))
    assert dict(driver.said(Channel.OUTCOME)[0].report.values)['planned_again'] == str(
        RECOVERIES)


def test_a_plan_again_that_fails_gives_up_with_its_reason():
    driver = executing()
    away = driver.published[0].result.trajectory[1] + [0.0, 0.04]
    driver.see(away, frames=3)
    driver.results[1] = failure(Status.NOT_CONVERGED, 'no equilibrium path', 0.69)
    settled_at(driver, away)
    (said,) = driver.said(Channel.OUTCOME)
    assert said.report.reason is Reason.RECOVERY_FAILED and driver.loop.phase is Phase.DONE
    assert 'no equilibrium path' in said.report.message


def to_phase(phase):
    """Return a driver in ``phase``, its jobs held from then on."""
    driver = Driver()
    driver.see(START)
    if phase is Phase.IDLE:
        driver.hold = True
        return driver
    if phase is Phase.PLANNING:
        driver.hold = True
        driver.target(TARGET)
        return driver
    driver.target(TARGET)
    driver.waypoints(1)
    if phase is Phase.SETTLING:
        driver.waypoints()
    elif phase is Phase.SERVOING:
        driver.waypoints()
        settled_at(driver, driver.published[0].result.trajectory[-1] + [0.0, 0.003])
    elif phase is Phase.PLANNING_AGAIN:
        away = driver.published[0].result.trajectory[1] + [0.0, 0.04]
        driver.see(away, frames=3)
        driver.hold = True
        settled_at(driver, away)
    elif phase is Phase.DONE:
        driver.waypoints()
        settled_at(driver, driver.published[0].result.trajectory[-1])
    assert driver.loop.phase is phase
    driver.hold = True
    return driver


CANCELS = {Phase.IDLE: None, Phase.PLANNING: Channel.PLAN, Phase.EXECUTING: Channel.PLAN,
           Phase.SETTLING: Channel.OUTCOME, Phase.SERVOING: Channel.OUTCOME,
           Phase.PLANNING_AGAIN: Channel.OUTCOME, Phase.DONE: None}
"""Where each phase's cancel is said (None: nothing to cancel)."""


@pytest.mark.parametrize('phase', list(Phase), ids=lambda p: p.value)
def test_cancel_in_every_phase_stops_what_runs_and_says_so(phase):
    driver = to_phase(phase)
    says, sent = len(driver.says), len(driver.sent)
    driver.act(driver.loop.cancel(driver.now))
    channel = CANCELS[phase]
    assert driver.answer.success is (channel is not None)
    if channel is None:
        assert len(driver.says) == says
        return
    (said,) = driver.says[says:]
    assert said.channel is channel and said.report.reason is Reason.CANCELLED
    assert said.report.message == driver.answer.message
    assert driver.loop.phase is Phase.DONE and driver.schedule == act.Schedule()
    # Nothing that was under way moves the robot afterwards: no tick, no frame, no late plan.
    driver.waypoints()
    driver.see(TARGET, frames=60)
    driver.hold = False
    driver.release()
    assert len(driver.sent) == sent and driver.loop.phase is Phase.DONE


@pytest.mark.parametrize('phase', list(Phase), ids=lambda p: p.value)
def test_a_new_target_in_every_phase_takes_over_once_its_plan_is_accepted(phase):
    driver = to_phase(phase)
    running = driver.loop.phase
    driver.target(START)                                # back to where it began
    (job,) = driver.held[-1:]
    assert job.request_id == driver.loop.counts.requests
    # Until its plan is accepted, what ran goes on as it was.
    assert driver.loop.phase is (Phase.PLANNING if running in (Phase.IDLE, Phase.DONE)
                                 else running)
    for earlier in driver.held[:-1]:                    # what the worker would supersede
        driver.act(driver.loop.finished(Outcome(earlier, None), driver.now))
    driver.held = []
    driver.hold = False
    driver.solve(job)
    assert driver.loop.phase is Phase.EXECUTING and driver.published[-1].job is job
    assert driver.loop.stream.job is job
    # The first target, superseded before its plan was published, was told so.
    if phase is Phase.PLANNING:
        assert [s.report.reason for s in driver.said(Channel.PLAN)] == [Reason.SUPERSEDED]
    assert driver.published[-1].announce is act.Announce.STATUS


def test_a_failed_replan_leaves_the_stream_going():
    driver = executing(replan_rate=2.0)
    driver.waypoints(2)
    driver.see(driver.published[0].result.trajectory[2])
    actions = driver.loop.replan_due(driver.now, solver_busy=False)
    (offer,) = actions
    driver.results[1] = failure(Status.NOT_CONVERGED, 'no equilibrium path', 0.69)
    driver.act(actions)
    assert driver.logs[-1].text.startswith('replan failed, the stream goes on')
    assert driver.loop.counts.replans == 0 and driver.loop.phase is Phase.EXECUTING
    step = driver.loop.stream.next_step
    driver.waypoints(1)
    assert driver.sent[-1].step == step                 # the first plan's next step
    # A replan of a plan no longer streaming is dropped without a word.
    driver.act(driver.loop.cancel(driver.now))
    logs = len(driver.logs)
    driver.act(driver.loop.finished(Outcome(offer.job, driver.published[0].result),
                                    driver.now))
    assert len(driver.logs) == logs and driver.loop.counts.replans == 0


def test_a_replan_streams_in_place_of_its_plan():
    driver = executing(replan_rate=2.0)
    driver.waypoints(2)
    driver.see(driver.published[0].result.trajectory[2])
    driver.act(driver.loop.replan_due(driver.now, solver_busy=False))
    assert driver.loop.counts.replans == 1 and driver.published[-1].announce is act.Announce.NONE
    assert driver.loop.replan_due(driver.now, solver_busy=False) == []   # once per step
    driver.waypoints(1)
    replan, sent = driver.published[-1], driver.sent[-1]
    # Seen at step 2 with steps 0-3 out: the replan starts at slot 2; slot 4 is its step 2.
    assert (sent.stamp_ns - replan.stamp_ns) == 2 * driver.settings.step_duration * SECOND
    np.testing.assert_array_equal(sent.poses.positions, replan.result.trajectory[2][[0, -1]])


@pytest.mark.parametrize('event, reason', [
    ('no shape', Reason.NO_CURRENT_SHAPE), ('no clock', Reason.NO_CLOCK),
    ('unreadable', Reason.UNREADABLE), ('stale', Reason.STALE_SHAPE)])
def test_a_refused_target_says_why_as_a_reason_and_changes_nothing(event, reason):
    driver = Driver(max_shape_age=1.0)
    if event != 'no shape':
        driver.see(START)
    if event == 'stale':
        driver.now += 2 * SECOND
    read = (lambda: 1 / 0) if event == 'unreadable' else (
        lambda: FramedShape('world', xyz(TARGET)))
    driver.act(driver.loop.target(read, driver.now, clock_ready=event != 'no clock'))
    (said,) = driver.says
    assert said.report.level is Level.ERROR and said.report.reason is reason
    assert driver.loop.phase is Phase.IDLE and not driver.published


def test_a_refused_plan_leaves_what_ran_as_it_was():
    # Nothing runs: a first plan that fails is said, and the loop is done with it.
    driver = Driver()
    driver.see(START)
    driver.results[1] = failure(Status.NOT_CONVERGED, 'no equilibrium path', 0.69)
    driver.target(TARGET)
    (said,) = driver.said(Channel.PLAN)
    assert said.report.reason is Reason.SOLVER_FAILED and driver.loop.phase is Phase.DONE
    assert not driver.published and not driver.sent
    # A plan runs: a newer target's failed plan leaves it streaming, step after step.
    driver = executing()
    step = driver.loop.stream.next_step
    driver.results[2] = failure(Status.NOT_CONVERGED, 'no equilibrium path', 0.69)
    driver.target(START)
    assert driver.said(Channel.PLAN)[-1].report.reason is Reason.SOLVER_FAILED
    assert driver.loop.phase is Phase.EXECUTING and len(driver.published) == 1
    driver.waypoints(1)
    assert driver.sent[-1].step == step
