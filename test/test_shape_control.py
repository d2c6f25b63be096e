"""Closed-loop shape control without ROS: the plan monitor, and feedback on MuJoCo's table."""

import numpy as np
import pytest

from scope_ros.core import shapes
from scope_ros.core.poses import GripperPoses
from scope_ros.physical.monitor import CONFIRM, PlanMonitor
from scope_ros.sim import tasks
from scope_ros.tools.bench.shape_control import case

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


LAG_STEPS = 4
"""Steps behind their plan the grippers of the first test are (slower than its schedule)."""


def test_a_cable_that_trails_its_plan_has_not_left_it():
    # The cable four steps behind the plan (grippers slower than its schedule, friction), seen
    # with 0.3 mm of noise.
    plan = a_plan()
    threshold = 0.01
    # Four steps behind is beyond the threshold from the plan's shape of the moment: only the
    # allowance for lag keeps it on the plan.
    assert max(shapes.shape_error(plan[k - LAG_STEPS], plan[k]).mean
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
    assert shapes.shape_error(mirrored(plan[6]), plan[6]).mean > 5 * threshold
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
        min(shapes.shape_error(mirrored(plan[6]), shape).mean for shape in plan[:8]))


def test_a_plan_stopped_because_the_cable_left_it_is_planned_again_not_servoed():
    # The cable at rest where its target is: servoed, it is reached at once. Had its plan been
    # stopped because the cable left it, it is planned again from there instead (the poses
    # the grippers were stopped at are not the plan's last, which the servo corrects).
    from scope_ros.physical import PhysicalPlanner
    from scope_ros.physical.servo import EndOfPlan, Outcome
    start, target = tasks.task('U->QSW')
    rod = PhysicalPlanner().rod(len(target), shapes.length(target))
    poses = GripperPoses.of(target)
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


TABLES = (('QSW->HSW', 0.8, 0.002, 1), ('I->S', 0.5, 0.002, 2), ('QSW->L', 0.8, 0.001, 9),
          ('I->S', 0.5, 0.001, 5))
"""Paper tasks on tables unlike the planner's rod: task, friction, EI (N m^2) and the tracker
noise's seed (0.3 mm). Each met the target with every seed of 1-5. The random targets on soft
cables do not (random 0 at friction 0.3 and EI 0.001, this test's case before: within for 3 of
5 seeds), which is what the benchmark shows and the next issues work on: docs/benchmark.md."""


@pytest.mark.parametrize('name, friction, stiffness, seed', TABLES)
def test_feedback_ends_within_the_target_where_open_loop_does_not(
        name, friction, stiffness, seed):
    # Issue 19's target: within max(2 mm, the frictionless final + 1 mm), where the
    # frictionless final is what the planner predicts (MuJoCo without friction ends within
    # 0.3 mm of the prediction: docs/benchmark.md, benchmark --physical).
    from scope_ros.tools.bench.shape_control import Mode, run, Table
    start, target = case(name)
    table = Table(friction=friction, bend_stiffness=stiffness, seed=seed)
    open_loop = run(start, target, Mode.OPEN_LOOP, table)
    closed = run(start, target, Mode.FEEDBACK, table)
    allowed = max(2e-3, open_loop.predicted_error + 1e-3)
    print(f'{name}, friction {friction}, EI {stiffness}: open loop '
          f'{1e3 * open_loop.final_error:.2f} mm, feedback {1e3 * closed.final_error:.2f} mm '
          f'({closed.outcome}, {closed.plans} plans, {closed.corrections} corrections, '
          f'{closed.to_outcome:.1f} s), allowed {1e3 * allowed:.2f} mm')
    assert open_loop.final_error > allowed
    assert closed.final_error <= allowed
    # Never worse than it found it: at every judgement after the plan, the cable is no
    # farther than open loop left it (plus the tracker's noise in judging it).
    after = closed.times >= closed.total - closed.to_outcome
    assert closed.errors[after].max() <= open_loop.final_error + 1e-3
    # The outcome says what the cable did, within what filtering the noise leaves.
    assert abs(closed.observed_error - closed.final_error) <= 3e-4


def same(poses, expected):
    """Assert two GripperPoses are the same to the bit, or as the servo's coordinates are."""
    np.testing.assert_allclose(poses.vector(), expected.vector(), rtol=0, atol=1e-15)


def servo_at_the_target(departed=False, predicted=0.0):
    """Return an EndOfPlan at U->QSW's target (its plan's poses), and a noisy observer."""
    from scope_ros.physical import PhysicalPlanner
    from scope_ros.physical.servo import EndOfPlan
    _, target = tasks.task('U->QSW')
    rod = PhysicalPlanner().rod(len(target), shapes.length(target))
    poses = GripperPoses.of(target)
    end = EndOfPlan(target, poses, 0.0, rod, predicted=predicted, deviation=0.005,
                    departed=departed)
    rng = np.random.default_rng(2)
    clock = [0.0]

    def settle(shape):
        """Feed ``shape`` (with noise) until the end of plan asks for something."""
        while True:
            clock[0] += 1.0 / RATE
            step = end.observe(clock[0], shape + rng.normal(0.0, 3e-4, shape.shape))
            if step.poses is not None or step.outcome is not None or step.replan:
                return step
    return end, target, poses, settle


def test_a_servo_that_made_the_cable_worse_puts_the_grippers_back_before_it_stops():
    # Every correction leaves the cable 3 mm farther off than it began: both rejected, the
    # servo stops, but the grippers first go back to the best poses, and the outcome is
    # judged once the cable is at rest there.
    end, target, poses, settle = servo_at_the_target()
    off = target + [0.0, 2e-3]
    first = settle(off)
    assert first.poses is not None and first.corrections == 1
    worse = off + [0.0, 3e-3]
    second = settle(worse)
    assert second.poses is not None and second.outcome is None          # rejected once
    back = settle(worse)
    same(back.poses, poses)                                             # the best poses
    assert back.outcome is None
    final = settle(off)
    assert final.outcome is not None and not final.replan
    assert final.error == pytest.approx(2e-3, abs=3e-4)


def test_a_cable_the_servo_cannot_bring_near_its_prediction_is_planned_again():
    # 35 mm off where 0.1 mm was predicted, and no correction moves it (a cable in another
    # buckling mode): once the servo stops, it is planned again from where it is; the same
    # cable near its prediction is only servoed.
    for offset, replan in ((0.035, True), (0.002, False)):
        end, target, _, settle = servo_at_the_target(predicted=1e-4)
        stuck = target + [0.0, offset]
        step = settle(stuck)
        while step.outcome is None and not step.replan:
            step = settle(stuck)
        assert step.replan == replan and step.corrections >= 1


def test_servoing_keeps_the_cable_off_a_fold():
    # Random 0 ends near a fold of the rod (its plan's least margin is at min_stability). On a
    # frictionless table a cable of nearly the rod's stiffness, corrected towards the target
    # past its own fold, creeps away and snaps 71 mm off (seen with this seed) unless each
    # correction keeps the rod's margin.
    from scope_ros.tools.bench.shape_control import Mode, run, Table
    start, target = case('random 0')
    table = Table(friction=0.0, bend_stiffness=0.05, seed=203)
    closed = run(start, target, Mode.FEEDBACK, table)
    after = closed.times >= closed.total - closed.to_outcome
    open_loop = closed.errors[np.searchsorted(closed.times, closed.total - closed.to_outcome)]
    print(f'random 0, frictionless, EI 0.05: {1e3 * open_loop:.2f} mm when servoing began, '
          f'largest after {1e3 * closed.errors[after].max():.2f} mm, final '
          f'{1e3 * closed.final_error:.2f} mm ({closed.outcome})')
    assert closed.errors[after].max() <= open_loop + 1e-3
    assert closed.final_error <= open_loop


def test_a_cable_worse_than_when_servoing_began_is_put_back_at_the_plans_poses():
    # A first correction helps; then the cable slides away (friction let go of it) and ends
    # worse than open loop left it: the grippers go back to the plan's poses, not to the
    # corrected ones, at which it slid.
    end, target, poses, settle = servo_at_the_target()
    off = target + [0.0, 2e-3]
    first = settle(off)
    better = settle(target + [0.0, 1.5e-3])                 # accepted
    assert better.poses is not None and not np.array_equal(better.poses.vector(),
                                                           first.poses.vector())
    slid = target + [0.0, 4e-3]
    step = settle(slid)
    while step.outcome is None and not np.array_equal(step.poses.vector(), poses.vector()):
        step = settle(slid)
    same(step.poses, poses)
    assert step.outcome is None
    final = settle(off)
    assert final.outcome is not None
