"""The closed loop in-process: planner + mock gripper + a test node sending a target."""

from helpers import at_rest_within, Loop, make_planner, wait_until
import numpy as np
import pytest
from rclpy.parameter import Parameter
from scope_ros import core
from scope_ros.core import shapes
from scope_ros.core.poses import GripperPoses
from scope_ros.ros import messages
from scope_ros.ros.mock_gripper_node import MockGripperNode
from scope_ros.sim import tasks
from scope_ros.sim.cable_model import ElasticRod


def test_the_mock_gripper_is_driven_to_the_target_along_the_streamed_waypoints(ros):
    planner = make_planner(ros, step_duration=0.05)
    ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('initial_shape', value='QSW'), Parameter('publish_rate', value=100.0),
        Parameter('max_speed', value=2.0)]))
    loop = Loop(ros, 'closed_loop_test')
    start, target = tasks.task('QSW->HSW')
    assert loop.current.wait_for()
    np.testing.assert_array_equal(loop.shape(), start)
    loop.send(planner, target)

    assert loop.plans.wait_for()
    plan, _ = messages.trajectory_from_msg(loop.plans.messages[-1])
    assert loop.current.wait_for(at_rest_within(target, 1e-3)), 'the cable did not reach it'
    final = loop.shape()
    print(f'final shape error (mean, max) m: {shapes.shape_error(final, target)}')
    # The plan ends where the cable ended: the mock took the planned shapes, not a shortcut,
    # at the cable's own length (the target is 1 µm shorter than the cable).
    np.testing.assert_array_equal(final[[0, -1]], plan[-1, [0, -1]])
    assert shapes.shape_error(final, plan[-1]).worst < 1e-5
    # SCOPE's shapes are up to 1 cm shorter than the cable: the ideal cable is not.
    assert shapes.length(plan).min() < shapes.length(start) - 5e-3
    lengths = [shapes.length(messages.path_to_points(m)) for m in loop.current.messages]
    np.testing.assert_allclose(lengths, shapes.length(start), rtol=1e-12)

    for j, collector in enumerate(loop.waypoints):
        assert collector.wait_for(lambda msgs: len(msgs) >= len(plan))
        received = np.array([[m.pose.position.x, m.pose.position.y]
                             for m in collector.messages])
        np.testing.assert_allclose(received, plan[:, 0 if j == 0 else -1], atol=1e-12)
        stamps = [messages.time_nanoseconds(m.header.stamp) for m in collector.messages]
        assert np.all(np.diff(stamps) == 50_000_000)


def rod_made_shapes(num_points=20):
    """Return a slightly bowed start and a target that the elastic rod itself reaches."""
    rod = ElasticRod(np.column_stack([np.linspace(0.0, 0.7, num_points), np.zeros(num_points)]))
    for s in np.linspace(0.0, 1.0, 10)[1:]:      # bow it a little: a straight rod is unstable
        rod.update(GripperPoses.planar([[0.02 * s, 0.0], [0.7 - 0.02 * s, 0.0]],
                                       [0.25 * s, -0.25 * s]))
    start = rod.shape
    for s in np.linspace(0.0, 1.0, 30)[1:]:
        rod.update(GripperPoses.planar([[0.02 + 0.1 * s, 0.03 * s], [0.68 - 0.1 * s, 0.08 * s]],
                                       [0.25 + 0.5 * s, -0.25 - 0.3 * s]))
    return start, rod.shape


def test_closed_loop_replans_stream_from_where_a_held_back_gripper_is(ros):
    start, target = rod_made_shapes()
    step = 0.1
    nominal = core.plan(start, target, 20).trajectory
    speeds = np.linalg.norm(np.diff(nominal[:, [0, -1]], axis=0), axis=-1) / step
    # The disturbance: the grippers can go at a third of the speed the plan asks for, so they
    # fall behind it and the closed loop replans from where they are.
    max_speed = speeds.max() / 3.0
    planner = make_planner(ros, step_duration=step, replan_rate=20.0)
    ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('cable_model', value='elastic_rod'),
        Parameter('initial_points', value=start.ravel().tolist()),
        Parameter('publish_rate', value=50.0), Parameter('max_speed', value=max_speed)]))
    loop = Loop(ros, 'closed_loop_rod_test')
    loop.send(planner, target)
    assert loop.plans.wait_for()
    assert wait_until(lambda: planner.plans == 1 and not planner.streaming, timeout=60.0)

    def grippers_arrived(paths):
        ends = messages.path_to_points(paths[-1])[[0, -1], :2]
        return np.allclose(ends, target[[0, -1]], rtol=0, atol=1e-9)
    assert loop.current.wait_for(grippers_arrived, timeout=60.0), 'the grippers never arrived'
    # The rod settles in the update that brings the grippers there; a few more to be sure.
    seen = len(loop.current.messages)
    assert loop.current.wait_for(lambda msgs: len(msgs) >= seen + 5)
    closed = shapes.shape_error(loop.shape(), target)
    plans = [messages.trajectory_from_msg(msg) for msg in loop.plans.messages]
    stamps = [messages.time_nanoseconds(msg.header.stamp) for msg in loop.plans.messages]
    step_ns = int(step * 1e9)

    # Every waypoint is its slot's gripper pose in one of the plans published (slot arithmetic),
    # and the later ones come from replans: they are where the held-back grippers were sent.
    from_replans = 0
    right = loop.waypoints[1].messages
    assert len(right) >= 20
    for msg in right:
        due = messages.time_nanoseconds(msg.header.stamp)
        position = np.array([msg.pose.position.x, msg.pose.position.y])
        matches = [k for k, ((trajectory, _), stamp) in enumerate(zip(plans, stamps))
                   if (due - stamp) % step_ns == 0 and 0 <= (due - stamp) // step_ns
                   < len(trajectory) and np.allclose(trajectory[(due - stamp) // step_ns, -1],
                                                     position, rtol=0, atol=1e-12)]
        assert matches, f'waypoint due at {due} is in no published plan'
        k = (due - stamps[0]) // step_ns
        from_replans += bool(np.linalg.norm(nominal[k, -1] - position) > 5e-3)
    print(f'held-back grippers: closed loop ends {1e3 * closed[0]:.2f} mm (mean) from the '
          f'target after {planner.replans} replans; {from_replans} of {len(right)} waypoints '
          'were more than 5 mm from the first plan')
    assert planner.replans >= 5 and len(plans) == planner.replans + 1
    assert from_replans >= 5
    # Each replan starts from a shape the mock measured (SCOPE keeps its start, up to the
    # frame's rounding), and most from where the held-back grippers had got to.
    measured = np.array([messages.path_to_points(m)[:, :2] for m in loop.current.messages])
    moved = 0
    for trajectory, _ in plans[1:]:
        nearest = np.abs(measured - trajectory[0]).max(axis=(1, 2)).min()
        assert nearest <= 1e-8 * shapes.length(start), nearest
        moved += bool(np.abs(trajectory[0] - start).max() > 5e-3)
    assert moved >= 5, moved
    assert closed[0] <= 5e-3


def test_scope_physical_closed_loop_brings_the_rod_where_it_planned(ros):
    start, target = tasks.task('I->S')
    planner = make_planner(ros, step_duration=0.1, replan_rate=20.0, method='scope_physical',
                           guide='angle')
    ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('cable_model', value='elastic_rod'), Parameter('initial_shape', value='I'),
        Parameter('publish_rate', value=50.0), Parameter('max_speed', value=1.0)]))
    loop = Loop(ros, 'closed_loop_physical_test')
    assert loop.current.wait_for()
    loop.send(planner, target)
    assert loop.plans.wait_for()
    first, _ = messages.trajectory_from_msg(loop.plans.messages[0])
    assert wait_until(lambda: planner.plans == 1 and not planner.streaming, timeout=60.0)

    def grippers_arrived(paths):
        ends = messages.path_to_points(paths[-1])[[0, -1], :2]
        return np.allclose(ends, planner.plan.trajectory[-1][[0, -1]], rtol=0, atol=1e-9)
    assert loop.current.wait_for(grippers_arrived, timeout=60.0), 'the grippers never arrived'
    seen = len(loop.current.messages)
    assert loop.current.wait_for(lambda msgs: len(msgs) >= seen + 5)
    final = loop.shape()
    reached = shapes.shape_error(final, target).mean
    print(f'scope_physical closed loop on the rod: {planner.replans} replans (last '
          f'{1e3 * planner.replan_latency:.1f} ms); rest {1e3 * reached:.2f} mm (mean) from '
          f'the target, planned {1e3 * planner.plan.final_error:.2f} mm; first plan '
          f'{1e3 * shapes.shape_error(first[-1], target).mean:.2f} mm')
    assert planner.replans >= 3
    predicted = [shapes.shape_error(messages.trajectory_from_msg(m)[0][-1], target).mean
                 for m in loop.plans.messages]
    print('predicted final errors, plan by plan (mm):', np.round(1e3 * np.array(predicted), 2))
    # Replanned from shapes measured mid-motion, the cable still comes to rest as close to the
    # target as the first plan predicted, within half a millimetre, and within the 5 mm the
    # planner warns beyond.
    first_predicted = shapes.shape_error(first[-1], target).mean
    assert reached <= first_predicted + 5e-4
    assert reached <= planner.param('reach_tolerance')


def test_a_mock_started_after_a_plan_does_not_execute_it(ros):
    planner = make_planner(ros, step_duration=0.05)
    first = ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('publish_rate', value=100.0), Parameter('max_speed', value=2.0)]))
    loop = Loop(ros, 'restarted_mock_test')
    start, target = tasks.task('QSW->HSW')
    loop.send(planner, target)
    assert loop.plans.wait_for()
    assert wait_until(lambda: not planner.streaming)
    # The robot's driver restarts: its new mock gets the latched plan, from before it started.
    ros.executor.remove_node(first)
    restarted = ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('publish_rate', value=100.0), Parameter('max_speed', value=2.0)]))
    assert wait_until(lambda: restarted.ignored_plans == 1)
    assert restarted.sim.trajectory is None
    np.testing.assert_array_equal(restarted.sim.shape, start)
    # A new request is executed as usual.
    loop.send(planner, tasks.benchmark_shape('QSW', 20, 'start'))
    assert wait_until(lambda: restarted.sim.trajectory is not None)


def test_the_mock_on_mujoco_runs_a_physical_plan_to_the_rest_shape_it_planned(ros):
    # MuJoCo's cable in the loop over ROS, in time: the grippers follow the streamed
    # waypoints, the cable lags them and comes to rest in the plan's last shape.
    planner = make_planner(ros, step_duration=0.2, method='scope_physical', guide='angle')
    ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('cable_model', value='mujoco'), Parameter('initial_shape', value='QSW'),
        Parameter('publish_rate', value=50.0), Parameter('max_speed', value=1.0)]))
    loop = Loop(ros, 'mujoco_loop_test')
    start, target = tasks.task('QSW->HSW')
    assert loop.current.wait_for()
    # The mock placed its cable in the QSW and let it settle: a rest shape near it.
    assert shapes.shape_error(loop.shape(), start).mean < 1e-3
    loop.send(planner, target)
    assert loop.plans.wait_for()
    assert wait_until(lambda: planner.plans == 1 and not planner.streaming, timeout=60.0)
    planned = planner.plan.trajectory[-1]

    def at_rest(paths):
        # Ten shapes in a row (0.2 s) within 0.05 mm of each other, the grippers arrived (the
        # clamps hold the cable's end nodes to a tenth of a millimetre: MuJoCo's constraints
        # are soft).
        if len(paths) < 10:
            return False
        last = [messages.path_to_points(p)[:, :2] for p in paths[-10:]]
        return (np.allclose(last[-1][[0, -1]], planned[[0, -1]], rtol=0, atol=1e-4)
                and max(np.abs(x - last[-1]).max() for x in last) < 5e-5)
    assert loop.current.wait_for(at_rest, timeout=60.0), 'the cable did not come to rest'
    final = loop.shape()
    print(f'MuJoCo mock: rest {1e3 * shapes.shape_error(final, planned).mean:.3f} mm (mean) '
          f'from the planned last shape, {1e3 * shapes.shape_error(final, target).mean:.2f} mm '
          f'from the target (planned {1e3 * planner.plan.final_error:.2f} mm)')
    # Moved at a step every 0.2 s, not settled between, MuJoCo's cable comes to rest 0.4 mm
    # (max) from the planner's last equilibrium here (docs/testing.md: how far such a run
    # may end from a settled one).
    assert shapes.shape_error(final, planned).worst <= 2e-3


def test_the_tracker_noise_is_as_set_and_seeded():
    from scope_ros.sim.gripper_sim import MockGripper
    start, _ = tasks.task('U->QSW')
    seen = [MockGripper(start, 1.0, 'ideal', shape_noise=1e-3, seed=seed).observed()
            for seed in (7, 7, 8)]
    np.testing.assert_array_equal(seen[0], seen[1])
    assert np.abs(seen[0] - seen[2]).max() > 0.0
    quiet = MockGripper(start, 1.0, 'ideal', shape_noise=1e-3, seed=9)
    errors = np.array([quiet.observed() - quiet.model.shape for _ in range(50)])
    # 2000 samples: the standard deviation is within 5 % of the setting (four of its own
    # standard errors, 1 / sqrt(2 x 2000) = 1.6 %).
    assert errors.std() == pytest.approx(1e-3, rel=0.065)
    assert abs(errors.mean()) < 1e-4


def table_loop(ros, name, step_duration, max_speed, **planner_parameters):
    """Start a planner and the MuJoCo mock on a table (soft cable, friction, tracker noise)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from helpers import Collector
    from scope_ros.ros import interface
    planner = make_planner(ros, step_duration=step_duration, method='scope_physical',
                           guide='angle', servo_time_limit=40.0, **planner_parameters)
    mock = ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('cable_model', value='mujoco'), Parameter('table', value=True),
        Parameter('friction', value=0.5), Parameter('bend_stiffness', value=0.002),
        Parameter('linear_density', value=0.05), Parameter('initial_shape', value='QSW'),
        Parameter('shape_noise', value=3e-4), Parameter('noise_seed', value=1),
        Parameter('publish_rate', value=30.0), Parameter('max_speed', value=max_speed)]))
    loop = Loop(ros, name)
    outcomes = Collector()
    loop.node.create_subscription(
        DiagnosticArray, interface.DIAGNOSTICS,
        lambda msg: [outcomes(s) for s in msg.status if s.name == interface.OUTCOME_STATUS],
        interface.REQUESTS)
    return planner, mock, loop, outcomes


def test_a_cable_that_buckled_into_the_wrong_mode_is_planned_out_of_it(ros):
    # Jerked from waypoint to waypoint (1 m/s, 0.2 s steps), the cable on the table is held in
    # the middle by friction and buckles into a W, some 35 mm from the target: not an error to
    # correct. The planner sees it leave the plan while it runs, stops the waypoints, plans
    # again from the W once it is at rest, to the same target, runs that plan, then servoes.
    from helpers import status_values
    from scope_ros.planning.ending import RECOVERIES
    # The W forms over the last steps and passes 25 mm from the plan before they end
    # (docs/planning-methods.md); plan_deviation below that, with a margin for timing.
    planner, mock, loop, outcomes = table_loop(ros, 'recovery_loop_test', 0.2, 1.0,
                                               plan_deviation=0.015)
    _, target = tasks.task('QSW->HSW')
    assert loop.current.wait_for()
    loop.send(planner, target)
    assert outcomes.wait_for(timeout=150.0), 'no outcome status'
    values = status_values(outcomes.messages[0])
    true = shapes.shape_error(mock.sim.model.shape, target).mean
    print(f'wrong mode: {outcomes.messages[0].message}; plans {planner.plans}; true '
          f'{1e3 * true:.2f} mm')
    # The plan, one from the W, and (jerked again, it may buckle again) at most one more.
    assert 2 <= planner.plans <= 1 + RECOVERIES
    # Seen while the plan ran (not only once the cable rested): its waypoints stopped early.
    assert planner.loop.counts.departures >= 1
    assert float(values['observed_final_error_m']) <= 5e-3 and true <= 5e-3


def test_on_a_table_the_planner_servoes_the_cable_to_a_target_open_loop_misses(ros):
    # A soft cable (EI 22 times below the planner's rod) on a table with friction, observed
    # with 0.3 mm of tracker noise: the plan run open loop ends 2 mm off; the planner then
    # corrects the final poses from what it observes and reports the outcome once.
    # The grippers move on continuously (max_speed just above what the steps need): jerked
    # from waypoint to waypoint, the cable buckles into the wrong mode (the test above).
    from helpers import status_values
    planner, mock, loop, outcomes = table_loop(ros, 'servo_loop_test', 0.5, 0.03)
    _, target = tasks.task('QSW->HSW')
    assert loop.current.wait_for()
    loop.send(planner, target)
    assert outcomes.wait_for(timeout=120.0), 'no outcome status'
    outcome = outcomes.messages[0]
    values = status_values(outcome)
    print(f'servo on the table: {outcome.message} ({values["corrections"]} corrections, '
          f'{values["servo_time_s"]} s)')
    # Open loop missed (servoing starts only where the settled cable is beyond
    # servo_tolerance), corrections went out after the plan, and the cable ended nearer the
    # target as observed (filtered), and truly (the simulated cable, without the noise).
    open_loop = float(values['open_loop_error_m'])
    final = float(values['observed_final_error_m'])
    true = shapes.shape_error(mock.sim.model.shape, target).mean
    print(f'open loop {1e3 * open_loop:.2f} mm, servoed {1e3 * final:.2f} mm observed, '
          f'{1e3 * true:.2f} mm true')
    assert open_loop > 1e-3 and int(values['corrections']) > 0
    assert values['outcome'] in ('reached', 'closest')
    assert final < open_loop and true < open_loop
    assert len(outcomes.messages) == 1
