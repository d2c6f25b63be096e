"""Shape servoing (scope_ros.physical.servo) on MuJoCo's cable lying on a table."""

import numpy as np

from scope_ros.core import shapes
from scope_ros.physical import PhysicalPlanner
from scope_ros.physical.servo import Outcome, ServoSettings, SettleDetector, ShapeServo
from scope_ros.sim import tasks
from scope_ros.sim.mujoco_cable import CableProperties, MujocoCable

# Not marked numeric: every bound here is physical (the tracker's noise, millimetres), far
# above any CPU's rounding, so a second run on the portable kernels would only cost time.

SOFT_ON_A_TABLE = CableProperties(bend_stiffness=0.002, linear_density=0.05, friction=0.5,
                                  table=True)
"""Not the planner's rod: 22 times softer, with friction and gravity (issue 19's cable)."""

NOISE = 3e-4
"""The tracker's noise (m, each coordinate)."""

RATE = 30.0
"""The tracker's rate (Hz)."""

MOVE = 0.5
"""Seconds per planned step, and per correction."""


def observe_until_settled(cable, detector, rng, clock):
    """Hold the grippers and feed noisy observations until the detector says at rest."""
    detector.reset()
    while True:
        cable.step(cable._poses, 1.0 / RATE)
        clock[0] += 1.0 / RATE
        filtered = detector.add(clock[0], cable.shape + rng.normal(0.0, NOISE, cable.shape.shape))
        if filtered is not None:
            return filtered


def plan_and_servo(start, target, seed, settings=None):
    """Plan, run the plan open loop on the table, then servo; return the errors and outcome."""
    rng = np.random.default_rng(seed)
    planner = PhysicalPlanner()
    result = planner.plan(start, target, 20)
    assert result.success, result.reason
    cable = MujocoCable(start, SOFT_ON_A_TABLE)
    positions, yaws = shapes.gripper_poses(result.trajectory)
    poses = np.concatenate([positions, yaws[..., None]], axis=-1)
    for pose in poses[1:]:
        cable.step(pose, MOVE)
    clock = [0.0]
    detector = SettleDetector()
    observed = observe_until_settled(cable, detector, rng, clock)
    open_loop = shapes.shape_error(cable.shape, target)[0]
    servo = ShapeServo(planner.rod(len(start), shapes.length(start)), target, settings)
    command = servo.start(poses[-1].ravel(), observed, clock[0], detector.resolution)
    began = clock[0]
    errors = [open_loop]
    while command.outcome is None:
        cable.step(command.poses.reshape(2, 3), MOVE)
        clock[0] += MOVE
        observed = observe_until_settled(cable, detector, rng, clock)
        errors.append(shapes.shape_error(cable.shape, target)[0])
        command = servo.settled(observed, clock[0], detector.resolution)
    return open_loop, np.array(errors), command, clock[0] - began


def test_servoing_reaches_a_target_friction_kept_the_open_loop_plan_from():
    start, target = tasks.task('QSW->HSW')
    open_loop, errors, command, took = plan_and_servo(start, target, seed=1)
    print(f'QSW->HSW on the table: open loop {1e3 * open_loop:.2f} mm, servoed '
          f'{1e3 * errors[-1]:.2f} mm in {command.corrections} corrections, {took:.1f} s')
    assert open_loop > 1e-3                        # friction kept the plan from the target
    assert command.outcome is Outcome.REACHED
    # Judged on the filtered observation: the true error is within the noise's reach of it.
    assert errors[-1] <= 1e-3 + 2e-4
    assert command.error <= 1e-3


def test_servoing_never_leaves_the_cable_worse_than_it_found_it():
    # Random 0 on the table: friction holds the cable nearer the target than its equilibrium;
    # dragged on, it lets go after about 17 s and jumps 10 mm away, unless the servo keeps the
    # rod's equilibrium at its poses as near the target as when it began.
    seed = 0
    start, target = tasks.random_task(seed)
    open_loop, errors, command, _ = plan_and_servo(
        start, target, seed, ServoSettings(time_limit=25.0))
    print(f'random {seed} on the table: open loop {1e3 * open_loop:.2f} mm, then '
          f'{np.round(1e3 * errors[1:], 2)} mm: {command.outcome.value}')
    # A correction is accepted only when the observed error falls, and none may jump: the
    # cable ends no worse than open loop left it (plus the noise of judging it).
    assert errors[-1] <= open_loop + 2e-4
    assert errors.max() <= open_loop + 1e-3


def test_noise_alone_makes_no_corrections_drift():
    # The cable at rest in a shape, and that shape as the target: nothing to correct, whatever
    # the tracker's noise says.
    start, _ = tasks.task('U->QSW')
    cable = MujocoCable(start, SOFT_ON_A_TABLE)
    rng = np.random.default_rng(3)
    clock = [0.0]
    detector = SettleDetector()
    observed = observe_until_settled(cable, detector, rng, clock)
    target = cable.shape
    rod = PhysicalPlanner().rod(len(start), shapes.length(start))
    pose = np.array(cable._poses).ravel()
    command = ShapeServo(rod, target).start(pose, observed, clock[0], detector.resolution)
    assert command.outcome is Outcome.REACHED and command.corrections == 0
    # With a tolerance below what noise lets it judge, it may try, but never drifts away.
    servo = ShapeServo(rod, target, ServoSettings(tolerance=2e-5, time_limit=10.0))
    command = servo.start(pose, observed, clock[0], detector.resolution)
    while command.outcome is None:
        cable.step(command.poses.reshape(2, 3), MOVE)
        clock[0] += MOVE
        observed = observe_until_settled(cable, detector, rng, clock)
        command = servo.settled(observed, clock[0], detector.resolution)
    assert shapes.shape_error(cable.shape, target)[0] <= 2e-4


def test_the_settle_detector_waits_for_rest_and_filters_the_noise():
    rng = np.random.default_rng(4)
    rest = np.column_stack([np.linspace(0.0, 0.7, 20), np.zeros(20)])
    detector = SettleDetector(window=0.5, motion=2e-4)
    settled_at = None
    for k in range(300):
        t = k / RATE
        moving = rest + [0.0, 0.02 * np.exp(-t / 0.5)]           # relaxing, time constant 0.5 s
        filtered = detector.add(t, moving + rng.normal(0.0, NOISE, rest.shape))
        if filtered is not None:
            settled_at = t
            break
    # Two half-windows' means within 0.2 mm: 0.02 exp(-t / 0.5) (1 - exp(-1)) < 2e-4 from about
    # t = 2.1 s, plus the noise's margin; never while it still moves faster.
    assert settled_at is not None and 1.5 < settled_at < 3.5
    # The filtered shape: 15 samples' mean, its noise NOISE / sqrt(15) per coordinate.
    assert np.abs(filtered - (rest + [0.0, 0.02 * np.exp(-settled_at / 0.5)])).max() < 4 * NOISE


def test_the_servo_learns_from_what_each_correction_did():
    # The rod's Jacobian at the start, then corrected by every correction's outcome: after a
    # correction that did something else than predicted, the Jacobian maps it to what it did.
    start, target = tasks.task('QSW->HSW')
    rod = PhysicalPlanner().rod(len(start), shapes.length(start))
    servo = ShapeServo(rod, target)
    command = servo.start(rod.poses_of(start), start, 0.0)
    assert command.outcome is None and command.corrections == 1
    dq = command.poses - rod.poses_of(start)
    observed = start + 0.5 * (servo.jacobian @ dq).reshape(-1, 2)       # half of what it said
    servo.settled(observed, 1.0)
    np.testing.assert_allclose(servo.jacobian @ dq, (observed - start).ravel(), rtol=0,
                               atol=1e-12)


def test_the_jacobian_update_reproduces_what_a_correction_did():
    start, target = tasks.task('QSW->HSW')
    rod = PhysicalPlanner().rod(len(start), shapes.length(start))
    servo = ShapeServo(rod, target)
    servo.jacobian = np.random.default_rng(5).normal(size=(2 * len(start), 6))
    dq = np.array([1e-3, -2e-3, 0.01, 0.0, 1e-3, -0.02])
    ds = np.random.default_rng(6).normal(size=(len(start), 2)) * 1e-3
    before = servo.jacobian.copy()
    servo._broyden(dq, ds)
    # Broyden's secant condition: the updated Jacobian maps the step to what it did, and it
    # changes only along the step (a rank-one update).
    np.testing.assert_allclose(servo.jacobian @ dq, ds.ravel(), rtol=0, atol=1e-12)
    assert np.linalg.matrix_rank(servo.jacobian - before, tol=1e-12) == 1
