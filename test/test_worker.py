"""The planner's queue and waypoint stream without ROS (scope_ros.planning.worker, .stream)."""

import threading

from helpers import Collector, WAIT
import numpy as np
import pytest
from scope_ros.core import plan, prepare, Status
from scope_ros.planning.parameters import DEFAULTS
from scope_ros.planning.settings import Settings
from scope_ros.planning.stream import Stream
from scope_ros.planning.worker import Job, PlanWorker, Replan
from scope_ros.sim import tasks

SETTINGS = Settings.from_values({**DEFAULTS, 'num_steps': 6, 'step_duration': 0.1,
                                 'guide': 'linear', 'method': 'scope'})


def job(request_id, replan=None):
    start, target = tasks.task('QSW->HSW', 8)
    return Job(request_id, prepare(start, target, 8, 0.01), SETTINGS, 'world', replan)


class Gate:
    """A solver that holds every job until released, and records what it solved."""

    def __init__(self):
        self.entered = Collector()
        self.release = threading.Event()

    def solve(self, job):
        self.entered(job)
        assert self.release.wait(WAIT)
        request = job.request
        return plan(request.start, request.target, job.settings.num_steps)


@pytest.fixture
def gate():
    return Gate()


@pytest.fixture
def worker(gate):
    done = threading.Event()
    worker = PlanWorker(gate.solve, done.set)
    worker.done = done
    yield worker
    gate.release.set()
    worker.close(WAIT)


def test_a_request_waiting_behind_a_solve_is_replaced_by_a_newer_one(worker, gate):
    assert worker.submit(job(1)) is None
    assert gate.entered.wait_for()                      # 1 is being solved
    assert worker.submit(job(2)) is None                # 2 waits
    replaced = worker.submit(job(3))                    # 3 replaces it
    assert replaced.request_id == 2
    gate.release.set()
    assert worker.done.wait(WAIT)
    outcomes = []
    while len(outcomes) < 2:
        assert worker.done.wait(WAIT)
        worker.done.clear()
        outcomes += worker.take()
    # 1 finished while 3 waited: superseded; 3 is planned.
    assert [(o.job.request_id, o.superseded) for o in outcomes] == [(1, True), (3, False)]
    assert outcomes[1].result.status is Status.OPTIMAL


def test_a_job_is_solved_on_the_callers_thread_only_when_the_solver_is_idle(worker, gate):
    gate.release.set()
    solved = worker.solve_now(job(1))
    assert not solved.superseded and solved.result.status is Status.OPTIMAL
    assert gate.entered.messages[-1].request_id == 1 and not worker.busy
    gate.release.clear()
    worker.submit(job(2))
    assert gate.entered.wait_for(lambda jobs: len(jobs) == 2)      # 2 on the solver thread
    assert worker.solve_now(job(3)) is None                        # busy: nothing solved
    assert len(gate.entered.messages) == 2


def test_a_request_submitted_during_a_solve_on_the_callers_thread_waits_and_supersedes(
        worker, gate):
    outcome = []
    caller = threading.Thread(target=lambda: outcome.append(worker.solve_now(job(1))))
    caller.start()
    assert gate.entered.wait_for()                      # 1 is solved on the caller's thread
    assert worker.submit(job(2)) is None                # 2 waits: one solve at a time
    # Absence can only be seen over a while: 2 must not start within 50 ms of being queued.
    assert not gate.entered.wait_for(lambda jobs: len(jobs) > 1, timeout=0.05)
    gate.release.set()
    caller.join(WAIT)
    assert outcome[0].job.request_id == 1 and outcome[0].superseded
    assert worker.done.wait(WAIT)
    assert [(o.job.request_id, o.superseded) for o in worker.take()] == [(2, False)]


def test_a_replan_is_queued_only_when_the_solver_is_idle(worker, gate):
    replan = job(1, Replan(generation=1, step0_due_ns=0, queued_at=0.0))
    worker.submit(job(1))
    assert gate.entered.wait_for()
    assert worker.busy and not worker.offer_replan(replan)
    gate.release.set()
    assert worker.done.wait(WAIT)
    # An outcome not yet taken counts as busy too: a replan must not overtake it.
    assert not worker.offer_replan(replan)
    assert [o.job.request_id for o in worker.take()] == [1]
    assert worker.offer_replan(replan)


def test_a_replan_overtaken_by_a_request_is_dropped_without_a_report(worker, gate):
    assert worker.offer_replan(job(1, Replan(generation=1, step0_due_ns=0, queued_at=0.0)))
    assert gate.entered.wait_for()                      # the replan is being solved
    assert worker.submit(job(2)) is None
    gate.release.set()
    outcomes = []
    while not outcomes:
        assert worker.done.wait(WAIT)
        worker.done.clear()
        outcomes += worker.take()
    assert [(o.job.request_id, o.job.is_replan, o.superseded) for o in outcomes] == [
        (2, False, False)]


def test_a_request_replaces_a_waiting_replan_without_a_report(worker, gate):
    gate.release.set()
    with worker._lock:                  # the solver thread cannot take the replan meanwhile
        assert worker.offer_replan(job(1, Replan(generation=1, step0_due_ns=0, queued_at=0.0)))
        assert worker.submit(job(2)) is None
    assert worker.done.wait(WAIT)
    assert [(o.job.request_id, o.job.is_replan, o.superseded) for o in worker.take()] == [
        (2, False, False)]


def test_a_solver_exception_becomes_a_solver_error_result():
    done = threading.Event()

    def broken(_):
        raise np.linalg.LinAlgError('singular matrix')
    worker = PlanWorker(broken, done.set)
    try:
        worker.submit(job(7))
        assert done.wait(WAIT)
        (outcome,) = worker.take()
        assert outcome.result.status is Status.SOLVER_ERROR
        assert outcome.result.reason == 'LinAlgError: singular matrix'
    finally:
        worker.close(WAIT)


def stream(num_steps=6, step_ns=100):
    trajectory = plan(*tasks.task('QSW->HSW', 8), num_steps).trajectory
    result = plan(*tasks.task('QSW->HSW', 8), num_steps)
    return Stream.of(result, job(1), stamp_ns=1000, generation=1), trajectory


def test_a_stream_sends_each_step_in_its_slot():
    s, trajectory = stream()
    sent = []
    while not s.done:
        sent.append(s.take())
    assert [w.step for w in sent] == list(range(6))
    assert [w.due_ns for w in sent] == [1000 + k * 100_000_000 for k in range(6)]
    np.testing.assert_array_equal([w.poses.positions[1] for w in sent], trajectory[:, -1])


def test_a_replan_continues_the_stream_in_its_slots():
    s, trajectory = stream()
    for _ in range(3):
        s.take()                                        # steps 0, 1, 2 are out
    # The grippers head for step 2, and the cable is seen there: the replan starts there,
    # over the 4 steps left.
    slot = s.replan_slot(s.reached(trajectory, trajectory[2]))
    assert slot.step0_due_ns == 1000 + 2 * 100_000_000 and slot.num_steps == 4
    moved = plan(*tasks.task('QSW->HSW', 8), 4)
    assert s.replace(moved, Replan(1, slot.step0_due_ns, 0.0))
    assert s.fresh and not s.replannable                # one replan per step
    waypoint = s.take()
    # Slot 3 gets the replan's step 1.
    assert waypoint.due_ns == 1000 + 3 * 100_000_000
    np.testing.assert_array_equal(waypoint.poses.positions[1], moved.trajectory[1, -1])


def test_a_replan_of_a_cable_a_step_behind_its_grippers_starts_where_the_cable_is():
    # A driver that moves to each waypoint once it is sent (the mock gripper) has the cable a
    # step behind the last waypoint: the replan starts at that step, with one step more, and
    # the next slot gets its step 2 (the grippers already head for its step 1).
    s, trajectory = stream()
    for _ in range(3):
        s.take()
    step = s.reached(trajectory, 0.9 * trajectory[1] + 0.1 * trajectory[2])
    slot = s.replan_slot(step)
    assert step == 1 and slot.step0_due_ns == 1000 + 100_000_000 and slot.num_steps == 5
    moved = plan(*tasks.task('QSW->HSW', 8), 5)
    assert s.replace(moved, Replan(1, slot.step0_due_ns, 0.0))
    waypoint = s.take()
    assert waypoint.due_ns == 1000 + 3 * 100_000_000
    np.testing.assert_array_equal(waypoint.poses.positions[1], moved.trajectory[2, -1])


def test_a_replan_solved_after_its_last_slot_is_not_used():
    s, trajectory = stream()
    for _ in range(2):
        s.take()
    step0_due = s.replan_slot(s.reached(trajectory, trajectory[1])).step0_due_ns
    for _ in range(3):
        s.take()                                        # the stream went on meanwhile
    late = plan(*tasks.task('QSW->HSW', 8), 3)          # covers only slots 1..3 from step0
    assert not s.replace(late, Replan(1, step0_due, 0.0))
    # The next slot is 5, the replan's step 4: a plan of 4 steps ends just before it.
    assert not s.replace(plan(*tasks.task('QSW->HSW', 8), 4), Replan(1, step0_due, 0.0))
    assert s.replace(plan(*tasks.task('QSW->HSW', 8), 5), Replan(1, step0_due, 0.0))
