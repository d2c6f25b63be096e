"""
``scope_physical``'s plans judged on MuJoCo's cable, an engine nobody here wrote (no ROS).

MuJoCo's cable is a discrete elastic rod with inextensible edges, integrated in time: not the
planner's rod (a stiff spring in stretch, equilibria only). A plan is run as a careful robot
runs it: each step's poses reached linearly, then held until the cable is at rest.
"""

import numpy as np
import pytest
from scope_ros.core import motion, shapes
from scope_ros.core.poses import GripperPoses
from scope_ros.physical import PhysicalPlanner
from scope_ros.physical import planner as physical_planner
from scope_ros.physical.poses import PoseState
from scope_ros.rod.clamped import ClampedRod
from scope_ros.sim import execution, mujoco_cable, tasks

pytestmark = pytest.mark.numeric

MOVE, SETTLE = 0.5, 2.0
"""Seconds per step's move, and at most to settle (the benchmark's 1 s and 3 s give the same
shapes to 0.01 mm on these tasks; the suite keeps to half)."""

CASES = [(name, *tasks.task(name)) for name in tasks.TASKS] + [
    (f'random {seed}', *tasks.random_task(seed)) for seed in (0, 1, 2)]


@pytest.fixture(scope='module')
def plans():
    """Every case planned with both guides, once for the module: {(name, guide): result}."""
    out = {}
    for name, start, target in CASES:
        for guide in ('angle', 'linear'):
            out[(name, guide)] = PhysicalPlanner().plan(start, target, 20, guide)
    return out


def test_the_mujoco_cable_at_rest_in_a_planned_equilibrium_stays_in_it():
    # The engine's own check of the set-up: placed in an equilibrium of an inextensible rod,
    # the cable is at rest there (its clamps and stiffness are as the planner's rod has them).
    start, _ = tasks.task('U->QSW')
    rod = ClampedRod(20, shapes.length(start), 3, stretch_stiffness=1e7)
    rest = rod.coarse(rod.equilibrium(rod.refine(start), rod.poses_of(start)).nodes)
    cable = mujoco_cable.MujocoCable(rest)
    assert cable.speed < mujoco_cable.SETTLE_SPEED
    assert shapes.shape_error(cable.shape, rest).worst < 1e-3
    # A shape that is no equilibrium (a SCOPE plan's step, exact in length) does not stay.
    from scope_ros.core import plan_inextensible
    squeezed = plan_inextensible(*tasks.task('I->S'), 20, guide='angle').trajectory[5]
    moved = mujoco_cable.MujocoCable(squeezed)
    assert shapes.shape_error(moved.shape, squeezed).mean > 1e-3


@pytest.mark.parametrize('name', tuple(tasks.TASKS))
def test_mujoco_takes_the_planned_shapes_of_the_papers_tasks(name, plans):
    start, target = tasks.task(name)
    result = plans[(name, 'angle')]
    assert result.success, result.reason
    run = execution.on_mujoco(result.trajectory, start, target, move_time=MOVE,
                              settle_time=SETTLE)
    print(f'{name} on MuJoCo: executed vs planned {1e3 * run.planned_mean:.2f} mm mean, '
          f'{1e3 * run.planned_max:.2f} mm max; final {1e3 * run.final_mean:.2f} mm, predicted '
          f'{1e3 * result.final_error:.2f} mm; {run.engine_warnings} engine warnings')
    # The targets: a real cable and the plan part by a millimetre on average, by five
    # at the most, and the cable ends where the plan said, within half a millimetre.
    assert run.planned_mean <= 1e-3
    assert run.planned_max <= 5e-3
    assert run.final_mean == pytest.approx(result.final_error, abs=5e-4)


@pytest.mark.parametrize('guide', ('angle', 'linear'))
def test_a_straight_start_compressed_towards_an_s_keeps_to_its_planned_side(guide, plans):
    start, target = tasks.task('I->S')
    assert np.abs(start[:, 1]).max() == 0.0                        # straight, symmetric
    result = plans[('I->S', guide)]
    assert result.success, result.reason
    run = execution.on_mujoco(result.trajectory, start, target, move_time=MOVE,
                              settle_time=SETTLE)

    def side(shape):
        # Which side of the line between its ends the cable's middle lies on, and how far.
        chord = shape[-1] - shape[0]
        middle = shape[len(shape) // 2] - shape[0]
        return (chord[0] * middle[1] - chord[1] * middle[0]) / np.linalg.norm(chord)
    planned = np.array([side(shape) for shape in result.trajectory[1:]])
    executed = np.array([side(shape) for shape in run.executed[1:]])
    print(f'I->S, {guide} guide: middle off the chord, planned '
          f'{np.round(1e3 * planned[:6], 1)} mm, MuJoCo {np.round(1e3 * executed[:6], 1)} mm')
    # The plan leaves the straight line at once (its first step bends the middle by more than
    # MuJoCo's own error, 1 mm), and MuJoCo's cable goes to the same side wherever it bends.
    bent = np.abs(planned) > 1e-3
    assert bent[0]
    assert np.all(np.sign(executed[bent]) == np.sign(planned[bent]))
    assert run.planned_max <= 5e-3


NO_TURNING_POINT = ('QSW->HSW', 'U->QSW', 'QSW->L')
"""Tasks that start bent and end within max_tension's reach: nothing to turn back from."""


@pytest.mark.parametrize('name', [case[0] for case in CASES])
@pytest.mark.parametrize('guide', ('angle', 'linear'))
def test_the_grippers_move_smoothly_and_the_cable_is_not_stretched(name, guide, plans):
    result = plans[(name, guide)]
    assert result.success, result.reason
    start = next(case[1] for case in CASES if case[0] == name)
    motions = motion.gripper_motions(result.trajectory)
    for gripper in motions:
        # No step moves more than two and a half times the median step: no jump at the end.
        assert gripper.step_ratio <= 2.5, gripper
        # No wiggle: at most one turning point of each (a symmetric start needs its wrists
        # turned towards the side the cable is to buckle to, then on to the target's yaw).
        assert gripper.position_reversals <= 1 and gripper.yaw_reversals <= 1, gripper
        if name in NO_TURNING_POINT:
            assert gripper.position_reversals == 0 and gripper.yaw_reversals == 0, gripper
    # Every step keeps its stability margin (within the search's tolerance of its penalty).
    planner = PhysicalPlanner()
    scale = planner.scale(planner.rod(len(start), shapes.length(start)))        # EI / L^3
    assert result.min_stability >= 0.9 * physical_planner.MIN_STABILITY * scale
    # No planned shape longer than the cable by more than half a millimetre, no link pulled
    # harder than max_tension (within the search's tolerance of its penalty).
    assert motion.largest_stretch(result.trajectory, shapes.length(start)) <= 5e-4
    assert result.max_tension <= 1.05 * physical_planner.MAX_TENSION


def test_the_last_step_is_no_jump():
    # The final poses are chosen with the others: the last step turns each wrist at most about
    # twice as far as the step before it (plus half a degree of noise), where a separate last
    # search turned them by 8-25 degrees after steps of 1-3.
    for name, start, target in CASES[:4]:
        result = PhysicalPlanner().plan(start, target, 20)
        yaws = GripperPoses.of(result.trajectory).yaws
        turns = np.abs(np.diff(np.unwrap(yaws, axis=0), axis=0))
        assert np.all(turns[-1] <= 2.0 * turns[-2] + np.deg2rad(0.5)), (name, turns[-2:])


def test_a_lower_max_tension_is_respected_and_costs_reach():
    name, start, target = CASES[-1]
    free = PhysicalPlanner(max_tension=50.0).plan(start, target, 20)
    held = PhysicalPlanner(max_tension=1.0).plan(start, target, 20)
    assert free.success and held.success
    print(f'{name}: max tension 50 N: {free.max_tension:.2f} N, {1e3 * free.final_error:.2f} '
          f'mm; max tension 1 N: {held.max_tension:.2f} N, {1e3 * held.final_error:.2f} mm')
    assert held.max_tension <= 1.05
    assert free.max_tension > 1.05                # the limit is what held the cable back


def free_hessian(nodes, rest, clamped, h=1e-6):
    """Central differences of the rod's energy, written out here, over the free nodes."""
    from test_physical import numeric_gradient
    free = [k for k in range(len(nodes)) if k not in clamped]
    columns = []
    for k in free:
        for a in range(2):
            up, down = nodes.copy(), nodes.copy()
            up[k, a] += h
            down[k, a] -= h
            difference = (numeric_gradient(up, rest, stretch=physical_planner.STRETCH_STIFFNESS)
                          - numeric_gradient(down, rest,
                                             stretch=physical_planner.STRETCH_STIFFNESS))
            columns.append(difference[free].ravel() / (2 * h))
    matrix = np.array(columns)
    return 0.5 * (matrix + matrix.T)


def test_every_planned_step_is_stable_and_the_reported_margin_is_the_rods():
    start, target = tasks.task('I->S', 12)
    # One link per segment: the published nodes are the rod's, so its stiffness can be
    # differenced from the energy written out in test_physical.
    result = PhysicalPlanner(subdivisions=1).plan(start, target, 10)
    assert result.success, result.reason
    rest = shapes.length(start) / 11
    smallest = np.array([np.linalg.eigvalsh(free_hessian(shape, rest, {0, 1, 10, 11}))[0]
                         for shape in result.trajectory])
    print(f'I->S at N = 12: smallest stiffness of each step {np.round(smallest, 3)} N/m; '
          f'reported margin {result.min_stability:.3f} N/m')
    assert np.all(smallest > 0.0)
    # The differences' error: h^2 times the fourth derivative, of order K_s / l_r^3, over
    # the stiffness's scale; a thousandth of it, at the rod's own margin.
    assert smallest.min() == pytest.approx(result.min_stability, rel=1e-3)


def arch(rod, lift):
    """Return an equilibrium of ``rod`` arched up (lift > 0) or down, and its poses."""
    length = rod.cable_length
    straight = np.column_stack([np.linspace(0.0, length, rod.num_points),
                                np.zeros(rod.num_points)])
    nodes = rod.refine(straight)
    for a in np.linspace(0.0, 1.0, 20)[1:]:
        poses = np.array([0.07 * a, 0.0, lift * a, length - 0.07 * a, 0.0, -lift * a])
        nodes = rod.equilibrium(nodes, poses).nodes
    return nodes, poses


def claimed_state(rod, poses, first, branch_from, other):
    """
    Return a plan's state at ``poses`` that leaves the cable's branch at ``branch_from``.

    The cable's own branch from ``first`` up to step ``branch_from``, then the equilibria of
    another branch, found back from ``other``.
    """
    followed = rod.follow(first, poses[:branch_from])
    claimed = [rod.equilibrium(nodes, q) for nodes, q in zip(followed, poses[:branch_from])]
    later, nodes = [], other
    for q in poses[branch_from:][::-1]:
        later.insert(0, rod.equilibrium(nodes, q))
        nodes = later[0].nodes
    return PoseState(poses, claimed + later, np.zeros(len(poses)), None, 0.0)


def turned_arch():
    """
    Return a rod, its up and down arches and poses (20, 6) that turn the up arch's wrists down.

    Turned to -1 rad in 20 steps, the up branch ends in a fold between steps 17 and 18, where
    the cable snaps through to the down branch.
    """
    rod = ClampedRod(20, 0.69, 3, stretch_stiffness=physical_planner.STRETCH_STIFFNESS)
    up, up_poses = arch(rod, 0.6)
    down, _ = arch(rod, -0.6)
    turned = up_poses.copy()
    turned[[2, 5]] = -1.0, 1.0
    return rod, up, down, np.linspace(up_poses, turned, 20)


def test_a_plan_through_a_fold_or_onto_another_branch_is_refused():
    check = physical_planner.PhysicalPlanner.check
    rod, up, down, poses = turned_arch()
    up_poses = poses[0]
    snapped = rod.equilibrium(down, poses[-1]).nodes
    follow = check(rod, claimed_state(rod, poses, up, 18, snapped))
    print(follow.fold)
    assert follow.fold.startswith('the plan passes a fold of the rod: on its way from step 17 '
                                  'to step 18') and follow.reached == 18
    # Allowed to snap at its first move only: this one's is at step 18.
    assert check(rod, claimed_state(rod, poses, up, 18, snapped), snap_start=True).fold
    # Up to step 17 the same plan keeps to the cable's branch: it passes.
    assert check(rod, claimed_state(rod, poses[:18], up, 18, None)).fold is None
    # Turned only to -0.6 rad the up arch holds; a plan that claims the down arch's branch
    # from step 4 on claims shapes the moving cable does not come to.
    poses = np.linspace(up_poses, up_poses * [1, 1, -1, 1, 1, -1], 10)
    follow = check(rod, claimed_state(rod, poses, up, 4, down))
    print(follow.fold)
    assert follow.fold.startswith("the plan leaves the cable's branch between steps 3 and 4")
    assert follow.reached == 10 and follow.followed[-1][len(up) // 2, 1] > 0.05  # arched up


def test_a_cable_moved_past_a_fold_lands_where_the_rod_says_and_mujocos_cable_does():
    check = physical_planner.PhysicalPlanner.check
    rod, up, down, poses = turned_arch()
    followed = rod.follow(up, poses[:18])
    # The up branch ends between steps 17 and 18: the cable snaps, and lands on the down
    # branch (the down arch's equilibrium there, found from the down arch, not by the snap).
    landed = rod.snap(followed[17], poses[17], poses[18])
    print(f'snaps at {landed.fraction:.3f} of the move')
    assert 0.0 < landed.fraction < 1.0
    down_there = rod.equilibrium(down, poses[18]).nodes
    assert np.abs(landed.nodes - down_there).max() < 1e-9
    # MuJoCo's cable, moved through the same poses, snaps too and comes to rest there: within
    # the models' own difference on the way (0.3-0.7 mm on these steps).
    shapes_planned = np.array([rod.coarse(nodes) for nodes in followed]
                              + [rod.coarse(landed.nodes)])
    run = execution.on_mujoco(shapes_planned, shapes_planned[0], move_time=MOVE,
                              settle_time=SETTLE)
    print(f'MuJoCo from the planned shapes, mm: {np.round(1e3 * run.step_means, 2)}')
    assert run.step_means[-1] <= max(1e-3, run.step_means[:-1].max())
    assert shapes.shape_error(run.executed[-1], rod.coarse(down_there)).mean < 1e-3
    # A plan that starts at step 17 snaps at its first move: refused, unless allowed (a
    # recovery), and then the cable, landed, is followed on to the plan's equilibria.
    state = claimed_state(rod, poses[17:], followed[17], 1, landed.nodes)
    assert check(rod, state).fold.startswith('the plan passes a fold of the rod')
    allowed = check(rod, state, snap_start=True)
    assert allowed.fold is None and allowed.snap == landed.fraction


def test_a_cable_resting_in_a_w_is_planned_out_of_it_when_recovering():
    # A cable jerked on a table came to rest in a W (recorded: test/data). Relaxed without
    # friction, the rod's W has no fold-free way to the target's branch that the pose search
    # finds: the first plan keeps the W to the end. Planned again as a recovery, the first
    # move may snap the cable onto the plan's branch; MuJoCo's cable lands there too.
    import pathlib
    from scope_ros.core.request import prepare
    from scope_ros.planning.methods import Methods
    from scope_ros.planning.parameters import DEFAULTS
    from scope_ros.planning.settings import Settings
    from scope_ros.planning.worker import Job
    start = np.loadtxt(pathlib.Path(__file__).parent / 'data' / 'w_at_rest.csv',
                       delimiter=',')
    _, target = tasks.task('QSW->HSW')
    settings = Settings.from_values({**DEFAULTS, 'method': 'scope_physical'})
    request = prepare(*(np.column_stack([s, np.zeros(len(s))]) for s in (start, target)),
                      len(start), 1.0)
    methods = Methods()
    first = methods.solve(Job(1, request, settings, ''))
    again = methods.solve(Job(1, request, settings, '', recovery=1))
    print(f'first plan: {1e3 * first.final_error:.1f} mm ({first.warning}); as a recovery: '
          f'{1e3 * again.final_error:.2f} mm ({again.warning})')
    assert 'snaps' not in first.warning and first.final_error > 0.02
    assert again.success and again.final_error < 1e-3 and 'first move snaps' in again.warning
    run = execution.on_mujoco(again.trajectory, start, target, move_time=MOVE,
                              settle_time=SETTLE)
    print(f'MuJoCo from the W, mm: {np.round(1e3 * run.step_means, 2)}; '
          f'final {1e3 * run.final_mean:.2f}')
    # Left at step 0 where its W relaxes (not the rod's W: 21 mm apart), MuJoCo's cable lands
    # on the plan at step 1 and follows it as closely as it follows any plan.
    assert run.step_means[1:].max() < 2e-3 and run.final_mean < 1e-3


def test_a_plan_whose_margin_stays_below_min_stability_is_warned_with_its_step():
    start, target = tasks.task('U->QSW')
    result = PhysicalPlanner(min_stability=50.0).plan(start, target, 20)
    assert result.success
    assert result.warning.startswith('step ') and 'below min_stability 50.0' in result.warning
    step = int(result.warning.split()[1])
    rod = ClampedRod(20, shapes.length(start), 3)
    assert 0 <= step < 20
    assert result.min_stability / (rod.bend_stiffness / rod.cable_length ** 3) < 50.0
    assert PhysicalPlanner().plan(start, target, 20).warning == ''
