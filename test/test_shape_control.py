"""Closed-loop shape control without ROS: the plan monitor, and feedback on MuJoCo's table."""

import numpy as np
import pytest

from scope_ros.core import shapes
from scope_ros.physical.monitor import CONFIRM, LAG_STEPS, PlanMonitor
from scope_ros.sim import tasks

# Not marked numeric: every bound here is physical (millimetres of lag, noise and friction),
# far above any CPU's rounding.

STEP = 0.5
"""Seconds per planned step."""

RATE = 30.0
"""The tracker's rate (Hz)."""


def mirrored(shape):
    """Return a shape reflected across the chord between its ends (the other buckling side)."""
    chord = shape[-1] - shape[0]
    normal = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
    offset = (shape - shape[0]) @ normal
    return shape - 2.0 * offset[:, None] * normal


def a_plan():
    """Return the shapes of a plan from U to QSW (T = 20), each an interpolation."""
    start, target = tasks.task('U->QSW')
    return np.array([start + s * (target - start) for s in np.linspace(0.0, 1.0, 20)])


def test_a_cable_that_trails_its_plan_has_not_left_it():
    # The cable two steps behind the plan (what friction does), seen with 0.3 mm of noise.
    plan = a_plan()
    threshold = 0.01
    # Two steps behind is beyond the threshold from the plan's shape of the moment: only the
    # allowance for lag keeps it on the plan.
    assert max(shapes.shape_error(plan[k - LAG_STEPS], plan[k])[0]
               for k in range(LAG_STEPS, len(plan))) > 2 * threshold
    monitor = PlanMonitor(plan, 0.0, STEP, threshold)
    rng = np.random.default_rng(1)
    for now in np.arange(0.0, len(plan) * STEP, 1.0 / RATE):
        behind = max(0, int(np.ceil(now / STEP)) - LAG_STEPS)
        seen = plan[behind] + rng.normal(0.0, 3e-4, plan[0].shape)
        assert monitor.observe(now, seen) is None, f'a departure at {now:.2f} s'
    # What it measured is the tracker's noise (mean node distance of 0.3 mm per coordinate).
    assert 2e-4 < monitor.largest < 1e-3


def test_a_cable_on_the_other_side_has_left_its_plan_and_one_bad_frame_has_not():
    plan = a_plan()
    threshold = 0.01
    # Mirrored, the bump is on the other side: far beyond the threshold from every shape.
    assert shapes.shape_error(mirrored(plan[6]), plan[6])[0] > 5 * threshold
    monitor = PlanMonitor(plan, 0.0, STEP, threshold)
    now = 5.6 * STEP                     # heading for step 6
    # One frame the tracker got wrong, between good ones, is not a departure.
    for seen in (plan[5], mirrored(plan[6]), plan[6]):
        now += 1.0 / RATE
        assert monitor.observe(now, seen) is None
    # CONFIRM frames in a row are, and it names the step the grippers were heading for.
    for k in range(CONFIRM):
        now += 1.0 / RATE
        departure = monitor.observe(now, mirrored(plan[6]))
        assert (departure is None) == (k < CONFIRM - 1)
    assert departure.step == 6
    assert departure.deviation == pytest.approx(
        min(shapes.shape_error(mirrored(plan[6]), shape)[0] for shape in plan[4:8]))


def test_a_plan_stopped_because_the_cable_left_it_is_planned_again_not_servoed():
    # The cable at rest where its target is: servoed, it is reached at once. Had its plan been
    # stopped because the cable left it, it is planned again from there instead (the poses
    # the grippers were stopped at are not the plan's last, which the servo corrects).
    from scope_ros.physical import PhysicalPlanner
    from scope_ros.physical.servo import EndOfPlan, Outcome
    start, target = tasks.task('U->QSW')
    rod = PhysicalPlanner().rod(len(target), shapes.length(target))
    positions, yaws = shapes.gripper_poses(target[None])
    poses = np.concatenate([positions[0], yaws[0][:, None]], axis=-1).ravel()
    rng = np.random.default_rng(2)
    for departed, outcome, replan in ((False, Outcome.REACHED, False), (True, None, True)):
        end = EndOfPlan(target, poses, 0.0, rod, predicted=0.0, deviation=0.005,
                        departed=departed)
        for now in np.arange(0.0, 3.0, 1.0 / RATE):
            step = end.observe(now, target + rng.normal(0.0, 3e-4, target.shape))
            if step.outcome is not None or step.replan:
                break
        assert (step.outcome, step.replan) == (outcome, replan)
        assert step.corrections == 0
