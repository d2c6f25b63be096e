"""
A cable in the air: the hanging rod, and ``scope_physical`` in 3D judged on MuJoCo (no ROS).

The judge is MuJoCo's cable hanging from two clamps under gravity (an engine nobody here wrote,
inextensible edges, integrated in time); every start and target is where it comes to rest when
its grippers are moved there (:mod:`scope_ros.sim.air`), not a shape of the planner's rod.
"""

import numpy as np
import pytest
from scipy.optimize import brentq
from scope_ros.core import motion, Planner, shapes
from scope_ros.physical import PhysicalPlanner
from scope_ros.rod.hanging import HangingRod
from scope_ros.sim import air, execution

pytestmark = pytest.mark.numeric

MOVE, SETTLE = 0.5, 2.0
"""Seconds per step's move on MuJoCo, and at most to settle (the benchmark's are 1 s and 3 s)."""

CABLE = air.Cable()
"""The default cable: 0.6 m, EI 0.02 N m^2, 0.05 kg/m (EI / (rho g L^3) = 0.19)."""

SOFT = air.Cable.of_ratio(0.05)
"""A soft cable (EI / (rho g L^3) = 0.05): its weight, more than its bending, sets its shape
(the default's, bent 0.2 m in 0.6 m, is much the weightless elastica's)."""


@pytest.fixture(scope='module')
def resting():
    """Return the resting start and target of some tasks on MuJoCo: {name: (s, t)}, once."""
    out = {name: air.task(name, CABLE, air.on_mujoco) for name in ('lift', 'swing')}
    out['soft lift'] = air.task('lift', SOFT, air.on_mujoco)
    out['soft swing'] = air.task('swing', SOFT, air.on_mujoco)
    return out


@pytest.fixture(scope='module')
def physical(resting):
    """Return ``plan(name) -> (result, run)``: scope_physical's plan and MuJoCo's run, once."""
    done = {}

    def plan(name):
        if name not in done:
            start, target = resting[name]
            cable = SOFT if name.startswith('soft') else CABLE
            result = planner(cable).plan(start, target, 20)
            run = (execution.on_mujoco(result.trajectory, start, target, air.properties(cable),
                                       move_time=MOVE, settle_time=SETTLE)
                   if result.success else None)
            done[name] = result, run
        return done[name]
    return plan


def planner(cable=CABLE):
    return PhysicalPlanner(bend_stiffness=cable.bend_stiffness,
                           linear_density=cable.linear_density)


def catenary(span, length, points):
    """Return the heavy chain (x, 0, z) from (0, 0) to (span, 0) of ``length``, at arcs."""
    a = brentq(lambda a: 2.0 * a * np.sinh(span / (2.0 * a)) - length, 1e-3, 1e3)
    s = points - 0.5 * length                       # arc length from the lowest point
    x = 0.5 * span + a * np.arcsinh(s / a)
    z = np.sqrt(a * a + s * s) - a * np.cosh(span / (2.0 * a))
    return np.column_stack([x, np.zeros_like(x), z])


def test_a_cable_of_little_stiffness_hangs_as_a_catenary():
    # A heavy chain's shape is a formula: the rod with almost no bending stiffness, its ends
    # clamped along the catenary's own end tangents, hangs on it. What is left is the clamps:
    # each holds a whole cable segment (31.6 mm) straight along the tangent, from which the
    # catenary bends away by up to kappa l^2 / 2 = 0.64 mm (0.42 mm max, 0.19 mm mean seen,
    # the same at twice the links per segment: not the lumping of the weight at the nodes).
    span, length, N = 0.4, 0.6, 20
    rod = HangingRod(N, length, 3, bend_stiffness=1e-7, linear_density=0.05)
    arc = np.linspace(0.0, length, rod.size)
    exact = catenary(span, length, arc)
    ends = np.array([exact[1] - exact[0], exact[-1] - exact[-2]])
    poses = np.concatenate([exact[0], ends[0] / np.linalg.norm(ends[0]),
                            exact[-1], ends[1] / np.linalg.norm(ends[1])])
    guess = rod.refine(air.arc(N))
    found = rod.equilibrium(guess, poses)
    error = np.linalg.norm(found.nodes - exact, axis=1)
    assert error.max() < 1e-3 and error.mean() < 3e-4, (error.max(), error.mean())
    # The weight matters: the same rod without it keeps the arc it was given, 18 mm off.
    assert np.linalg.norm(guess - exact, axis=1).mean() > 1e-2


def test_the_hanging_rods_gradient_is_its_energys():
    # The energy's derivative by central differences, at a bent and twisted shape.
    rod = HangingRod(8, 0.6, 2, bend_stiffness=0.02, linear_density=0.05)
    rng = np.random.default_rng(3)
    nodes = rod.refine(air.arc(8)) + rng.normal(scale=0.01, size=(rod.size, 3))
    step = 1e-6
    numeric = np.zeros_like(nodes)
    for p in range(rod.size):
        for a in range(3):
            moved = nodes.copy()
            moved[p, a] += step
            up = rod.energy(moved)
            moved[p, a] -= 2.0 * step
            numeric[p, a] = (up - rod.energy(moved)) / (2.0 * step)
    np.testing.assert_allclose(rod.gradient(nodes), numeric, rtol=1e-5,
                               atol=1e-6 * np.abs(numeric).max())


def test_the_weights_lever_is_the_equilibriums_change_with_the_density():
    # d(nodes)/d(rho) by one solve on the factor, against equilibria at rho -+ 1 % (central
    # differences: their error is second order, (1 %)^2 / 6 of the change here).
    poses = air.target_poses('lift')
    rho, step = 0.05, 5e-4
    found = {}
    for density in (rho - step, rho, rho + step):
        rod = HangingRod(20, 0.6, 3, bend_stiffness=0.02, linear_density=density)
        shape = air.on_rod(air.Cable(0.02, density), poses[None], air.arc(20))[0]
        found[density] = rod.equilibrium(rod.refine(shape), poses)
    rod = HangingRod(20, 0.6, 3, bend_stiffness=0.02, linear_density=rho)
    lever = rod.weight_sensitivity(found[rho])
    numeric = (found[rho + step].nodes - found[rho - step].nodes) / (2.0 * step)
    assert np.abs(numeric).max() > 5e-3                 # m per kg/m: it hangs lower
    np.testing.assert_allclose(lever, numeric, rtol=0, atol=1e-4 * np.abs(numeric).max())


@pytest.mark.parametrize('name', ('lift', 'swing', 'soft lift', 'soft swing'))
def test_mujocos_hanging_cable_takes_the_planned_shapes(name, physical):
    # The targets: executed vs planned <= 1 mm mean and <= 5 mm at any step, final
    # within 1 mm of the target and within 0.5 mm of the prediction; no reversal, largest step
    # at most 2.5 times the median. A swing of 70 degrees is where SCOPE's own poses, which
    # know no weight, tilt the ends and the cable snaps over: no snap here. The soft swing was
    # refused (its stability margin's difference quotient found no equilibrium near a fold,
    # and that ended the search).
    result, run = physical(name)
    assert result.success, result.reason
    assert 'snaps the cable' not in (result.warning or '')      # no snap: a fold is refused
    print(f'{name}: executed vs planned {1e3 * run.planned_mean:.3f} mm mean, '
          f'{1e3 * run.step_means.max():.3f} mm at worst, final {1e3 * run.final_mean:.3f} '
          f'mm, predicted {1e3 * result.final_error:.3f} mm')
    assert run.planned_mean < 1e-3 and run.step_means.max() < 5e-3, (
        run.planned_mean, run.step_means.max())
    assert run.final_mean < 1e-3 and abs(run.final_mean - result.final_error) < 5e-4, (
        run.final_mean, result.final_error)
    for gripper in motion.gripper_motions(result.trajectory):
        assert gripper.position_reversals == gripper.yaw_reversals == 0
        assert gripper.step_ratio <= 2.5


def test_a_geometric_plan_is_not_what_a_hanging_cable_does(resting):
    # The judge can fail a plan: SCOPE's shapes, which know no weight, executed the same way,
    # are millimetres from what the cable does.
    start, target = resting['lift']
    result = Planner().plan(start, target, 20, guide='angle')
    run = execution.on_mujoco(result.trajectory, start, target, air.properties(CABLE),
                              move_time=MOVE, settle_time=SETTLE)
    assert run.planned_mean > 1e-3, run.planned_mean


def test_the_weight_in_the_planners_rod_is_what_a_soft_cable_follows(resting, physical):
    # A soft cable's shape is its weight's: planned by the rod without it (the planar rod's
    # physics in space), the same plan's shapes are 0.7 mm from MuJoCo's, against 0.03 mm
    # with it (both models hang alike: what is left is their bending). At least 5 times.
    start, target = resting['soft lift']
    result, run = physical('soft lift')
    weightless = PhysicalPlanner(bend_stiffness=SOFT.bend_stiffness,
                                 linear_density=1e-6).plan(start, target, 20)
    assert result.success and weightless.success, weightless.reason
    without = execution.on_mujoco(weightless.trajectory, start, target, air.properties(SOFT),
                                  move_time=MOVE, settle_time=SETTLE).planned_mean
    assert 5.0 * run.planned_mean < without, (run.planned_mean, without)


def test_a_target_no_hanging_cable_rests_in_gets_the_closest_with_its_error_predicted(resting):
    # The resting target of the lift waved sideways 2 cm in three lobes, as a hand might
    # have drawn it: no poses hold a hanging cable there. The plan ends at the closest shape
    # the rod reaches, its distance predicted, and MuJoCo's cable ends there: as predicted
    # within 0.5 mm, and no farther from the wanted shape than the cable held at the wanted
    # shape's own end poses would rest (the obvious other answer).
    start, target = resting['lift']
    bump = 0.02 * np.sin(np.linspace(0.0, 3.0 * np.pi, len(target)))
    wanted = target + np.column_stack([np.zeros_like(bump), bump, np.zeros_like(bump)])
    result = planner().plan(start, wanted, 20)
    assert result.success, result.reason
    assert result.final_error > 5e-3
    run = execution.on_mujoco(result.trajectory, start, wanted, air.properties(CABLE),
                              move_time=MOVE, settle_time=SETTLE)
    assert abs(run.final_mean - result.final_error) < 5e-4, (run.final_mean,
                                                             result.final_error)
    held = air.on_mujoco(CABLE, HangingRod.poses_of(wanted)[None], start)[0]
    assert run.final_mean <= shapes.shape_error(held, wanted).mean + 1e-4


def test_the_planner_node_plans_a_hanging_cable_and_the_mock_in_the_air_follows(ros, resting):
    # The node and the mock over ROS: scope_physical in 3D and MuJoCo's hanging cable as the
    # mock's cable (cable_model mujoco_air). The waypoints carry the planned clamps' full
    # orientations (their x axes along the planned end directions, turned out of any plane),
    # the mock's cable follows them to the target, and the outcome judges it in 3D.
    from diagnostic_msgs.msg import DiagnosticArray
    from helpers import Collector, Loop, make_planner, status_values
    from rclpy.parameter import Parameter
    from scope_ros.ros import interface, messages
    from scope_ros.ros.mock_gripper_node import MockGripperNode
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    start, target = resting['lift']
    planner = make_planner(ros, step_duration=0.2, method='scope_physical', dimension=3,
                           bend_stiffness=CABLE.bend_stiffness,
                           linear_density=CABLE.linear_density)
    mock = ros.add(MockGripperNode(context=ros.context, parameter_overrides=[
        Parameter('cable_model', value='mujoco_air'), Parameter('dimension', value=3),
        Parameter('bend_stiffness', value=CABLE.bend_stiffness),
        Parameter('linear_density', value=CABLE.linear_density),
        Parameter('radius', value=0.003), Parameter('initial_points', value=list(start.ravel())),
        Parameter('publish_rate', value=30.0), Parameter('max_speed', value=0.5)]))
    assert mock.sim.model.cable.air                   # MuJoCo's cable, hanging
    loop = Loop(ros, 'air_loop_test')
    outcomes = Collector()
    loop.node.create_subscription(
        DiagnosticArray, interface.DIAGNOSTICS,
        lambda msg: [outcomes(s) for s in msg.status if s.name == interface.OUTCOME_STATUS],
        interface.REQUESTS)
    grippers = Collector()
    loop.node.create_subscription(MultiDOFJointTrajectory, interface.GRIPPER_TRAJECTORY,
                                  grippers, interface.LATCHED)
    assert loop.current.wait_for()
    loop.send(planner, target)
    assert outcomes.wait_for(timeout=120.0), 'no outcome status'
    assert grippers.wait_for()
    values = status_values(outcomes.messages[0])
    true = shapes.shape_error(mock.sim.model.shape, target).mean
    assert true < 1e-3 and float(values['observed_final_error_m']) < 1e-3, (
        true, values['observed_final_error_m'])
    plan = planner.plan.trajectory
    assert plan.shape[-1] == 3
    for gripper, (k0, k1) in zip(loop.waypoints, ((0, 1), (-2, -1))):
        assert gripper.wait_for(lambda msgs: len(msgs) >= len(plan))
        ends = plan[:, k1] - plan[:, k0]
        for k, msg in enumerate(gripper.messages[:len(plan)]):
            np.testing.assert_allclose(messages.quaternion_to_direction(msg.pose.orientation),
                                       ends[k] / np.linalg.norm(ends[k]), atol=1e-9)
    # gripper_trajectory (for controllers) carries the same orientations, step by step.
    points = grippers.messages[-1].points
    assert len(points) == len(plan)
    for k, point in enumerate(points):
        for j, (k0, k1) in enumerate(((0, 1), (-2, -1))):
            end = plan[k, k1] - plan[k, k0]
            np.testing.assert_allclose(
                messages.quaternion_to_direction(point.transforms[j].rotation),
                end / np.linalg.norm(end), atol=1e-9)
    turned_up = [messages.quaternion_to_direction(m.pose.orientation)[2]
                 for m in loop.waypoints[1].messages[:len(plan)]]
    assert max(turned_up) > 0.5                       # the right end turned 50 degrees up
