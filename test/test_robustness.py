"""Robustness of the planner node: big inputs, preemption, failures, parameters, a storm."""

import collections
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from helpers import Client, Collector, GatedSolver, make_planner, status_values, WAIT
from helpers import wait_until
from hypothesis import given, HealthCheck, settings, strategies as st
from nav_msgs.msg import Path
import numpy as np
from rclpy.parameter import Parameter
from scope_ros import core
from scope_ros.core import shapes
from scope_ros.ros import interface, messages
from scope_ros.ros.interface import LATCHED, RELIABLE
from scope_ros.sim import tasks
from std_srvs.srv import Trigger


def test_a_target_in_another_frame_is_refused(ros):
    planner = make_planner(ros)
    client = Client(ros)
    start, target = tasks.task('I->S')
    status = client.send(planner, start, target, frame='world', target_frame='camera')
    assert status.level == DiagnosticStatus.ERROR
    assert "target shape is in frame 'camera' but the current shape in 'world'" in status.message


def test_a_target_of_100000_poses_is_resampled_and_planned(ros):
    planner = make_planner(ros)
    client = Client(ros)
    start, target = tasks.task('QSW->HSW')
    dense = shapes.resample(target, 100_000)
    status = client.send(planner, start, dense)
    assert status.level == DiagnosticStatus.OK, status.message
    assert planner.plan.trajectory.shape == (20, 20, 2)
    np.testing.assert_allclose(planner.plan.trajectory[-1], target, atol=1e-6)


def streaming_planner(ros):
    """Return a planner of 0.1 s steps, a client, and the left gripper's waypoints."""
    planner = make_planner(ros, step_duration=0.1)
    client = Client(ros)
    left = Collector()
    client.node.create_subscription(PoseStamped, interface.waypoint_topic('left_gripper'), left,
                                    RELIABLE)
    return planner, client, left


def test_a_new_target_preempts_the_streaming_plan(ros):
    planner, client, left = streaming_planner(ros)
    arrivals = []                           # (received, due) of every left waypoint, in ns
    client.node.create_subscription(
        PoseStamped, interface.waypoint_topic('left_gripper'),
        lambda m: arrivals.append((time.time_ns(), messages.time_nanoseconds(m.header.stamp))),
        RELIABLE)
    start, first_target = tasks.task('QSW->HSW')
    assert client.send(planner, start, first_target).level == DiagnosticStatus.OK
    assert client.trajectories.wait_for()
    assert left.wait_for(lambda msgs: len(msgs) >= 3)
    # The cable has moved: the second plan must start from where it is now.
    first_plan = messages.trajectory_from_msg(client.trajectories.messages[0])[0]
    moved = first_plan[3]
    second_target = tasks.benchmark_shape('S', 20, 'target')
    client.set_current(planner, moved)
    assert client.send(planner, None, second_target).level == DiagnosticStatus.OK
    assert client.trajectories.wait_for(lambda msgs: len(msgs) >= 2)
    second = client.trajectories.messages[1]
    second_plan = messages.trajectory_from_msg(second)[0]
    np.testing.assert_allclose(second_plan[0], moved, atol=1e-5)
    switch = messages.time_nanoseconds(second.header.stamp)
    assert left.wait_for(lambda msgs: sum(
        messages.time_nanoseconds(m.header.stamp) >= switch for m in msgs) >= 20)
    stamps = [messages.time_nanoseconds(m.header.stamp) for m in left.messages]
    first_new = next(i for i, stamp in enumerate(stamps) if stamp >= switch)
    assert all(stamp >= switch for stamp in stamps[first_new:]), 'stale waypoint after switch'
    assert first_new < 20, 'the first stream was not cut short'
    received = np.array([[m.pose.position.x, m.pose.position.y]
                         for m in left.messages[first_new:]])
    np.testing.assert_allclose(received, second_plan[:, 0], atol=1e-12)
    # One stream at a time, each waypoint in its slot: none goes out before it is due.
    early = [(due - at) * 1e-9 for at, due in arrivals if at < due]
    assert not early, f'waypoints sent before their slot (s early): {early}'


def test_a_solver_time_limit_hit_is_a_failure_and_nothing_is_published(ros):
    planner = make_planner(ros, guide='angle', w_guide=10.0, solver_time_limit=1e-6)
    client = Client(ros)
    start, target = tasks.task('I->S')
    status = client.send(planner, start, target)
    assert status.level == DiagnosticStatus.ERROR
    assert status.message == 'solver failed: time_limit: a solver limit, time_limit, was hit'
    values = status_values(status)
    assert values['status'] == 'time_limit'
    # The limit ends the plan: auto does not start the conic fallback with a fresh budget.
    assert values['solve_path'] == 'active_set'
    assert planner.plan is None and client.trajectories.messages == []
    planner.set_parameters([Parameter('solver_time_limit', value=0.0)])
    status = client.send(planner, None, target)
    assert status.level == DiagnosticStatus.OK
    # The same request, solved: it needs Clarabel (the closed form does not certify).
    assert status_values(status)['solve_path'] in ('active_set', 'interior', 'conic')


def test_parameter_changes_apply_to_the_next_plan_and_compile_once(ros):
    planner = make_planner(ros)
    client = Client(ros)
    start, target = tasks.task('U->QSW')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    compilations = planner.solver.planner
    assert compilations.compilations == 1
    refused = planner.set_parameters([Parameter('num_steps', value=1)])[0]
    assert not refused.successful and planner.param('num_steps') == 20
    assert planner.set_parameters([Parameter('num_steps', value=9)])[0].successful
    for _ in range(3):
        assert client.send(planner, None, target).level == DiagnosticStatus.OK
        assert planner.plan.trajectory.shape[0] == 9
    assert compilations.compilations == 2
    planner.set_parameters([Parameter('w_guide', value=0.5)])
    client.send(planner, None, target)
    client.send(planner, None, target)
    assert compilations.compilations == 3


def held_first_target(ros):
    """Return (solver, planner, client, target, status count) with target 1 held solving."""
    solver = GatedSolver()
    planner = make_planner(ros, solver)
    client = Client(ros)
    start, target = tasks.task('QSW->HSW')
    client.set_current(planner, start)
    count = client.publish_target(target)
    assert solver.held.wait_for()                        # the solver thread is busy with it
    return solver, planner, client, target, count


def test_a_long_solve_does_not_hold_up_the_other_callbacks(ros):
    solver, planner, client, target, slow = held_first_target(ros)
    bad = target.copy()
    bad[3, 0] = np.nan
    client.publish_target(bad)
    # The refusal comes while the first target is still being solved.
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) >= slow + 1)
    first = client.statuses()[slow]
    assert first.level == DiagnosticStatus.ERROR and 'non-finite' in first.message
    assert status_values(first)['request'] == '2' and planner.plan is None
    solver.release()
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) >= slow + 2)
    second = client.statuses()[slow + 1]
    assert second.level == DiagnosticStatus.OK and status_values(second)['request'] == '1'


def storm_messages():
    """Hypothesis strategy: (kind, points, frame) of valid and malformed targets."""
    shapes_ = [tasks.benchmark_shape(name, 20, 'target') for name in ('HSW', 'S', 'U', 'L')]

    @st.composite
    def message(draw):
        base = shapes_[draw(st.integers(0, len(shapes_) - 1))]
        angle = draw(st.floats(-np.pi, np.pi))
        rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        points = base @ rotation.T + draw(st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
        points = np.column_stack([points, np.zeros(len(points))])
        kind = draw(st.sampled_from(['valid', 'valid', 'empty', 'few', 'nan', 'inf',
                                     'duplicate', 'short', 'frame', 'off plane']))
        i = draw(st.integers(0, len(points) - 1))
        frame = 'world'
        if kind == 'empty':
            points = points[:0]
        elif kind == 'few':
            points = points[:draw(st.integers(1, 2))]
        elif kind in ('nan', 'inf'):
            points[i, draw(st.integers(0, 2))] = np.nan if kind == 'nan' else -np.inf
        elif kind == 'duplicate':
            points = np.insert(points, i, points[i], axis=0)
        elif kind == 'short':
            points = points[:draw(st.integers(3, len(points) - 2))]
        elif kind == 'frame':
            frame = draw(st.sampled_from(['map', 'camera', 'base_link']))
        elif kind == 'off plane':
            points[i, 2] = draw(st.sampled_from([-1, 1])) * draw(st.floats(0.002, 10.0))
        return kind, points, frame

    return st.lists(message(), min_size=1, max_size=6)


def test_a_storm_of_malformed_and_valid_targets(ros):
    # Targets turned anywhere: SCOPE's interpolation may squeeze the cable to half its length
    # on the way, which max_compression refuses (its own test): here every turn is planned.
    planner = make_planner(ros, max_compression=1.0)
    client = Client(ros)
    start = tasks.benchmark_shape('QSW', 20, 'start')
    client.set_current(planner, start)
    counts = collections.Counter()

    @settings(max_examples=50, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow])
    @given(storm_messages())
    def storm(batch):
        for kind, points, frame in batch:
            last_plan = planner.plan
            status = client.send(planner, None, points, target_frame=frame)
            counts['sent'] += 1
            if kind == 'valid':
                assert status.level == DiagnosticStatus.OK, status.message
                counts['plans'] += 1
            else:
                assert status.level == DiagnosticStatus.ERROR, (kind, status.message)
                assert status.message.startswith('rejected: '), status.message
                assert planner.plan is last_plan          # the last good plan is kept
                counts['errors'] += 1
                counts[kind] += 1

    storm()
    target = tasks.benchmark_shape('HSW', 20, 'target')
    final = client.send(planner, None, target)
    counts['sent'] += 1
    print(f'storm: {counts["sent"]} messages sent, {counts["errors"]} errors reported, '
          f'{counts["plans"] + 1} plans made; by kind: '
          f'{ {k: v for k, v in counts.items() if k not in ("sent", "errors", "plans")} }')
    assert final.level == DiagnosticStatus.OK
    expected = core.plan(start, target, 20, guide='angle').trajectory   # the node's default
    np.testing.assert_allclose(planner.plan.trajectory, expected, rtol=0, atol=1e-12)
    # Exactly one status per message: nothing doubled, nothing lost.
    statuses = client.statuses()
    assert len(statuses) == counts['sent']
    assert sum(s.level == DiagnosticStatus.ERROR for s in statuses) == counts['errors']
    assert planner.requests == counts['sent'] and planner.plans == counts['plans'] + 1
    assert client.diagnostics.wait_for(lambda _: any(
        s.message == 'ready' for s in client.statuses(interface.STATE_STATUS)), WAIT)


def test_back_to_back_targets_each_get_exactly_one_status(ros):
    solver, planner, client, _, before = held_first_target(ros)
    client.publish_target(tasks.benchmark_shape('S', 20, 'target'))
    client.publish_target(tasks.benchmark_shape('U', 20, 'target'))
    # Target 3 replaces target 2, which waited: 2 is superseded at once.
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) >= before + 1)
    solver.release()
    # Target 1 finishes while 3 waits: superseded too; then 3 is planned.
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) >= before + 3)
    outcomes = [(status_values(s)['request'], s.level) for s in client.statuses()[before:]]
    assert outcomes == [('2', DiagnosticStatus.WARN), ('1', DiagnosticStatus.WARN),
                        ('3', DiagnosticStatus.OK)]
    assert client.trajectories.wait_for()
    np.testing.assert_array_equal(messages.trajectory_from_msg(
        client.trajectories.messages[-1])[0][-1], tasks.benchmark_shape('U', 20, 'target'))


def test_a_slow_request_during_a_replanning_stream_is_planned_not_superseded(ros):
    solver = GatedSolver(hold=lambda job: not job.is_replan and job.request_id == 2)
    planner = make_planner(ros, solver, step_duration=0.1, replan_rate=50.0)
    client = Client(ros)
    left = Collector()
    client.node.create_subscription(PoseStamped, interface.waypoint_topic('left_gripper'), left,
                                    RELIABLE)
    start, target = tasks.task('QSW->HSW')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    assert wait_until(lambda: planner.replans >= 1)          # replans are running
    count = client.publish_target(tasks.benchmark_shape('S', 20, 'target'))
    assert solver.held.wait_for()                            # request 2 is being solved
    assert planner.streaming                                 # while plan 1 streams
    # Held over a few of plan 1's steps: replan slots open meanwhile, and must not be used.
    seen = len(left.messages)
    assert left.wait_for(lambda msgs: len(msgs) >= seen + 3)
    solver.release()
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) > count)
    status = client.statuses()[count]
    assert status.level == DiagnosticStatus.OK, status.message
    assert status_values(status)['request'] == '2' and planner.plans == 2


def test_a_replan_overtaken_by_a_request_is_dropped_and_the_request_planned(ros):
    solver = GatedSolver(hold=lambda job: job.is_replan)
    planner = make_planner(ros, solver, step_duration=0.1, replan_rate=50.0)
    client = Client(ros)
    start, target = tasks.task('QSW->HSW')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    assert solver.held.wait_for()                            # a replan of plan 1 is solved
    count = client.publish_target(tasks.benchmark_shape('S', 20, 'target'))
    # The state status comes from a callback after the target's: request 2 is queued.
    assert client.diagnostics.wait_for(lambda _: any(
        status_values(s)['requests'] == '2' for s in client.statuses(interface.STATE_STATUS)))
    solver.release()
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) > count)
    status = client.statuses()[count]
    assert status.level == DiagnosticStatus.OK, status.message
    assert status_values(status)['request'] == '2' and planner.replans == 0


def test_a_burst_of_500_targets_in_a_second_gets_500_statuses(ros):
    planner = make_planner(ros)
    client = Client(ros)
    start = tasks.benchmark_shape('QSW', 20, 'start')
    client.set_current(planner, start)
    targets = [client.path(tasks.benchmark_shape(name, 20, 'target'))
               for name in ('HSW', 'S', 'U', 'L')]
    before = client.publish_target(tasks.benchmark_shape('HSW', 20, 'target'))
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) > before)
    began = time.monotonic()
    for k in range(500):
        client.target_pub.publish(targets[k % 4])
    sent_in = time.monotonic() - began
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) >= before + 501,
                                       timeout=60.0)
    ids = collections.Counter(int(status_values(s)['request'])
                              for s in client.statuses()[before + 1:])
    print(f'burst: 500 targets sent in {sent_in:.2f} s; {len(ids)} statuses, '
          f'{sum(s.level == DiagnosticStatus.WARN for s in client.statuses()[before + 1:])} '
          'of them superseded')
    assert sent_in < 1.0
    # Both ends of the statuses keep a burst: the planner's writer too (not only this reader).
    assert planner.outputs.diagnostics.qos_profile == interface.REQUESTS
    assert sorted(ids) == list(range(2, 502)) and set(ids.values()) == {1}


def test_cancel_stops_the_stream_and_says_so(ros):
    planner, client, left = streaming_planner(ros)
    cancel = client.node.create_client(Trigger, f'/{interface.PLANNER_NODE}/cancel')
    assert cancel.wait_for_service(timeout_sec=WAIT)
    assert call(cancel).success is False                     # nothing streams yet
    start, target = tasks.task('QSW->HSW')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    assert left.wait_for(lambda msgs: len(msgs) >= 3)
    count = len(client.statuses())
    response = call(cancel)
    assert response.success and response.message.startswith('cancelled: the waypoints of '
                                                            'target 1 stopped after step ')
    assert not planner.streaming
    assert client.diagnostics.wait_for(lambda _: len(client.statuses()) > count)
    status = client.statuses()[count]
    assert status.level == DiagnosticStatus.WARN and status.message == response.message
    sent = len(left.messages)
    # A whole state period later (1 s, ten steps) no waypoint has followed.
    states = len(client.statuses(interface.STATE_STATUS))
    assert client.diagnostics.wait_for(
        lambda _: len(client.statuses(interface.STATE_STATUS)) >= states + 2)
    assert len(left.messages) == sent < 20


def test_each_gripper_gets_its_planned_path_stamped_step_by_step(ros):
    planner = make_planner(ros, step_duration=0.25)
    client = Client(ros)
    start, target = tasks.task('U->QSW')
    assert client.send(planner, start, target).level == DiagnosticStatus.OK
    paths = [Collector(), Collector()]
    late = ros.node('path_subscriber')
    for side, collector in zip(interface.GRIPPERS, paths):
        late.create_subscription(Path, interface.path_topic(side), collector, LATCHED)
    assert all(collector.wait_for() for collector in paths)
    plan = planner.plan.trajectory
    stamp = messages.time_nanoseconds(client.trajectories.messages[-1].header.stamp)
    for node, collector in zip((0, -1), paths):
        path = collector.messages[-1]
        assert path.header.frame_id == 'world' and len(path.poses) == len(plan)
        np.testing.assert_array_equal(messages.path_to_points(path)[:, :2], plan[:, node])
        assert [messages.time_nanoseconds(p.header.stamp) for p in path.poses] == [
            stamp + k * 250_000_000 for k in range(len(plan))]


def call(client):
    """Call a Trigger service and wait for its response."""
    future = client.call_async(Trigger.Request())
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(WAIT)
    return future.result()
