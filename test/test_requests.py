"""Requests, refusals and reports without ROS (scope_ros.planning: requests, reports)."""

import numpy as np
import pytest
from scope_ros import core
from scope_ros.core import plan, shapes, Status
from scope_ros.core.request import FramedShape
from scope_ros.core.shapes import Fault
from scope_ros.planning.observations import Observations, oriented, StaleShape
from scope_ros.planning.parameters import DEFAULTS
from scope_ros.planning.reports import Counts, Level, planned_report, Reason, Refused
from scope_ros.planning.requests import inexact, refusal, Requests, WARM_DISTANCE
from scope_ros.planning.settings import Settings
from scope_ros.planning.stream import Stream
from scope_ros.sim import tasks

SECOND = 1_000_000_000


def values(**overrides):
    """Return the planner's settings: its defaults, some changed (step_duration 0.1 s)."""
    return Settings.from_values({**DEFAULTS, 'step_duration': 0.1, **overrides})


class Session:
    """The requests and the current shape, whose messages are the points themselves."""

    def __init__(self):
        self.observations = Observations(lambda observation: FramedShape(
            'world', np.asarray(observation.message, dtype=float)))
        self.requests = Requests(self.observations)
        self.plan = None

    def observe(self, points, received_ns, from_tracker=False):
        self.observations.observe(points, received_ns, from_tracker)

    def job(self, request_id, target, settings):
        return self.requests.job(request_id, target, settings, last_plan=self.plan)


def session():
    """Return a session whose received messages are the points themselves, in 'world'."""
    return Session()


def xyz(points):
    return np.column_stack([points, np.zeros(len(points))])


def planned(s, start, target, request_id=1, **overrides):
    """Observe ``start``, make the job of ``target`` and plan it; return (job, result)."""
    s.observe(xyz(start), 0)
    job = s.job(request_id, FramedShape('world', xyz(target)), values(**overrides))
    request = job.request
    return job, plan(request.start, request.target, job.settings.num_steps,
                     cable_length=request.cable_length, warm_start=job.warm_start)


def test_a_trackers_cloud_listed_from_the_other_end_is_turned_round():
    start, _ = tasks.task('I->S')
    points = xyz(start)
    np.testing.assert_array_equal(oriented(points[::-1], points), points)
    np.testing.assert_array_equal(oriented(points, points), points)
    np.testing.assert_array_equal(oriented(points[::-1], None), points[::-1])
    # Only a tracker's cloud is turned round: a Path is the cable's own order.
    s = session()
    s.observe(points, 0)
    assert s.job(1, FramedShape('world', points), values()) is not None    # remembers it
    s.observe(points[::-1], 0, from_tracker=True)
    np.testing.assert_array_equal(s.observations.shape().points, points)
    s.observe(points[::-1], 0)
    np.testing.assert_array_equal(s.observations.shape().points, points[::-1])


def test_a_request_is_refused_without_a_current_shape_and_a_physical_one_in_space_is_taken():
    s = session()
    start, target = tasks.task('QSW->HSW')
    with pytest.raises(Refused) as refused:
        s.job(1, FramedShape('world', xyz(target)), values())
    assert refused.value.reason is Reason.NO_CURRENT_SHAPE
    s.observe(xyz(start), 0)
    # scope_physical plans in space too (a hanging cable): its job keeps the z coordinates.
    job = s.job(1, FramedShape('world', xyz(target)), values(dimension=3, method='scope_physical'))
    assert job.request.target.shape == (len(target), 3)
    assert job.settings.rod.linear_density > 0.0 and not job.settings.servoed
    # A shape that cannot be planned from says what is wrong with it, as a kind.
    with pytest.raises(Refused) as refused:
        s.job(1, FramedShape('world', xyz(1.5 * target)), values())
    assert (refused.value.reason, refused.value.fault) == (Reason.INVALID_SHAPE, Fault.LENGTH)
    report = refused.value.report()
    assert report.reason is Reason.INVALID_SHAPE and dict(report.values)['fault'] == 'length'
    with pytest.raises(Refused) as refused:
        s.job(1, FramedShape('camera', xyz(target)), values())
    assert refused.value.fault is Fault.FRAME


def test_a_stale_current_shape_is_refused_with_its_age():
    s = session()
    s.observe(xyz(tasks.task('QSW->HSW')[0]), 0)
    s.observations.check_fresh(1.0, SECOND)
    with pytest.raises(StaleShape, match=r'is 1\.50 s old, beyond max_shape_age 1\.00 s'):
        s.observations.check_fresh(1.0, 3 * SECOND // 2)
    s.observations.check_fresh(None, 100 * SECOND)                          # None: no limit


def test_the_cable_keeps_its_first_length_until_renewed_or_set():
    s = session()
    start, target = tasks.task('QSW->HSW')
    length = shapes.length(start)
    requests = s.requests
    assert requests.cable_length(xyz(start), values()) == pytest.approx(length, rel=1e-12)
    squeezed = start[0] + 0.9 * (start - start[0])
    assert requests.cable_length(xyz(squeezed), values()) == pytest.approx(length, rel=1e-12)
    requests.renew_length()
    renewed = requests.cable_length(xyz(squeezed), values())
    assert renewed == pytest.approx(0.9 * length, rel=1e-12)
    assert requests.cable_length(xyz(squeezed), values(cable_length=2.0)) == 2.0


def test_a_target_near_the_last_plans_target_starts_warm_and_a_far_one_cold():
    s = session()
    start, target = tasks.task('I->S')
    job, result = planned(s, start, target)
    s.plan = result
    near = s.job(2, FramedShape('world', xyz(target + [0.002, 0.0])), values())
    assert near.warm_start is result
    far_by = 1.01 * WARM_DISTANCE * shapes.length(start)
    assert s.job(3, FramedShape('world', xyz(target + [far_by, 0.0])),
                 values()).warm_start is None
    assert s.job(4, FramedShape('world', xyz(target)),
                 values(num_points=12)).warm_start is None          # another size


def test_a_plan_that_collapses_the_cable_is_refused_and_one_beyond_reach_warned():
    s = session()
    line = np.column_stack([np.linspace(0.0, 0.69, 20), np.zeros(20)])
    job, result = planned(s, line, line[::-1], num_steps=21)
    refused = refusal(job, result)
    assert refused.level is Level.ERROR and refused.reason is Reason.COMPRESSED
    assert refused.message.startswith('rejected: the plan compresses the cable to 0.0000 m at '
                                      'step 10 (0 % of its 0.6900 m)')
    job, result = planned(s, *tasks.task('QSW->HSW'))
    assert refusal(job, result) is None
    assert planned_report(job, result, 0.001, inexact(job, result)).level is Level.OK
    result.final_error = 0.006                                      # as scope_physical says
    report = planned_report(job, result, 0.001, inexact(job, result))
    assert report.level is Level.WARN and 'closest reachable one is 6.0 mm away' in report.message


def test_a_replan_is_due_once_per_step_and_plans_the_remaining_steps_from_what_is_seen():
    s = session()
    start, target = tasks.task('QSW->HSW')
    job, result = planned(s, start, target)
    stream = Stream.of(result, job, 0, 1)

    def replan(now_ns, max_age=None):
        return s.requests.replan_job(stream, result, now_ns, max_age)
    assert replan(0) is None                                         # no waypoint out yet
    stream.take()
    stream.take()
    s.observe(xyz(result.trajectory[0]), 0)
    assert replan(0) is None                 # the cable has not gone along the plan yet
    s.observe(xyz(result.trajectory[1]), 0)
    again = replan(0)
    # Its step 0 is the slot the cable is seen at; it ends in the plan's last slot.
    assert again.replan.step0_due_ns == stream.due_ns(1)
    assert again.settings.num_steps == len(result.trajectory) - 1
    np.testing.assert_array_equal(again.request.start, result.trajectory[1])
    np.testing.assert_array_equal(again.request.target, target)
    assert again.warm_start is result and again.request.cable_length == result.cable_length
    with pytest.raises(StaleShape, match='old, beyond max_shape_age'):
        replan(10 * SECOND, max_age=1.0)                             # from a stale shape: none


def test_the_state_says_whether_the_planner_can_plan():
    from scope_ros.planning.loop import ClosedLoop, Phase
    from scope_ros.planning.reports import state_report
    s = session()

    def state(now_ns, limit=1.0, waiting=False):
        latest = s.observations.latest
        return state_report(Counts(), Phase.IDLE, s.observations.age(now_ns), limit or None,
                            False, waiting, None if latest is None else len(latest.message))
    assert ClosedLoop(None, values()).state(0, False, True, len).message == (
        'waiting for /clock (use_sim_time is true)')
    assert (state(0, waiting=True).level, state(0, waiting=True).message) == (
        Level.WARN, 'waiting for /clock (use_sim_time is true)')
    assert state(0).message == 'waiting for current_shape'
    s.observe(xyz(tasks.task('QSW->HSW')[0]), 0)
    ready = state(SECOND // 2)
    assert ready.level is Level.OK and ready.message == 'ready'
    assert dict(ready.values)['current_shape_points'] == 20
    stale = state(2 * SECOND)
    assert stale.level is Level.WARN and stale.message.startswith('current_shape is stale')
    assert state(2 * SECOND, limit=0.0).level is Level.OK


def test_an_inexact_inextensible_plan_is_sent_with_a_warning_within_its_tolerance_only():
    s = session()
    start, target = tasks.task('I->S')
    s.observe(xyz(start), 0)
    job = s.job(1, FramedShape('world', xyz(target)), values(method='scope_inextensible'))
    request = job.request
    # Two refinement steps: short of exact, the last iterate kept (as the node's method asks).
    result = core.plan_inextensible(request.start, request.target, job.settings.num_steps,
                                    cable_length=request.cable_length, max_iterations=2,
                                    keep_last=True)
    assert result.status is Status.NOT_CONVERGED and result.trajectory is not None
    # The error the status names, measured here from the shapes themselves.
    rest = request.cable_length / (len(request.start) - 1)
    error = np.abs(shapes.segment_lengths(result.trajectory[1:-1]) - rest).max()
    assert result.segment_error == pytest.approx(error, rel=1e-12) and error > 1e-5
    within = s.job(2, FramedShape('world', xyz(target)), values(
        method='scope_inextensible', segment_tolerance=1.01 * error))
    assert refusal(within, result) is None
    report = planned_report(within, result, 0.001, inexact(within, result))
    assert report.level is Level.WARN and report.message.startswith('planned, inexact')
    assert f'{1e3 * error:.3f} mm from L / (N - 1)' in report.message
    beyond = s.job(3, FramedShape('world', xyz(target)), values(
        method='scope_inextensible', segment_tolerance=0.99 * error))
    refused = refusal(beyond, result)
    assert refused.level is Level.ERROR and 'beyond segment_tolerance' in refused.message
    assert refused.reason is Reason.INEXACT
    # Another method's unconverged plan is never sent, whatever the tolerance.
    other = s.job(4, FramedShape('world', xyz(target)), values(segment_tolerance=0.1))
    assert refusal(other, result).reason is Reason.SOLVER_FAILED
