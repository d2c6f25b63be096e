"""Shape servoing (scope_ros.physical.servo) on MuJoCo's cable lying on a table."""

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.poses import GripperPoses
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
        cable.step(cable.poses, 1.0 / RATE)
        clock[0] += 1.0 / RATE
        filtered = detector.add(clock[0], cable.shape + rng.normal(0.0, NOISE, cable.shape.shape))
        if filtered is not None:
            return filtered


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
    pose = cable.poses.vector()
    command = ShapeServo(rod, target).start(pose, observed, clock[0], detector.resolution)
    assert command.outcome is Outcome.REACHED and command.corrections == 0
    # With a tolerance below what noise lets it judge, it may try, but never drifts away.
    servo = ShapeServo(rod, target, ServoSettings(tolerance=2e-5, time_limit=10.0))
    command = servo.start(pose, observed, clock[0], detector.resolution)
    while command.outcome is None:
        cable.step(GripperPoses.from_vector(command.coordinates), MOVE)
        clock[0] += MOVE
        observed = observe_until_settled(cable, detector, rng, clock)
        command = servo.settled(observed, clock[0], detector.resolution)
    assert shapes.shape_error(cable.shape, target).mean <= 2e-4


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
    dq = command.coordinates - rod.poses_of(start)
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
