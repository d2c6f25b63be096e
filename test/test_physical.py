"""The clamped elastic rod and ``method: scope_physical`` (no ROS)."""

import numpy as np
import pytest
from scope_ros.core import plan, plan_inextensible, shapes, Status
from scope_ros.physical import PhysicalPlanner
from scope_ros.physical import planner as physical_planner
from scope_ros.rod.clamped import ClampedRod
from scope_ros.sim import execution, tasks

pytestmark = pytest.mark.numeric

STRETCH, BEND = 4.8491e3, 0.0447
"""The baseline's rod (the package's ClampedRod default)."""

PLANNED = physical_planner.STRETCH_STIFFNESS
"""scope_physical's rod in stretch."""


def force_tolerance(shape):
    """Return the planner's force tolerance: 1e-7 EI / L^2 on any free node (its rule)."""
    return 1e-7 * BEND / shapes.length(shape) ** 2


def rod_energy(nodes, rest, stretch=STRETCH):
    """Return the rod's energy, written out node by node: stretch and squared turning angles."""
    stretch_stiffness, stretch, bend = stretch, 0.0, 0.0
    for i in range(len(nodes) - 1):
        stretch += (np.hypot(*(nodes[i + 1] - nodes[i])) - rest) ** 2
    for i in range(1, len(nodes) - 1):
        a, b = nodes[i] - nodes[i - 1], nodes[i + 1] - nodes[i]
        bend += np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b) ** 2
    return 0.5 * stretch_stiffness / rest * stretch + 0.5 * BEND / rest * bend


def numeric_gradient(nodes, rest, h=1e-7, stretch=STRETCH):
    """Central differences of :func:`rod_energy`."""
    gradient = np.zeros_like(nodes)
    for index in np.ndindex(nodes.shape):
        up, down = nodes.copy(), nodes.copy()
        up[index] += h
        down[index] -= h
        gradient[index] = (rod_energy(up, rest, stretch)
                           - rod_energy(down, rest, stretch)) / (2 * h)
    return gradient


def test_the_rods_gradient_is_that_of_its_energy():
    start, _ = tasks.task('U->QSW', 10)
    rod = ClampedRod(10, shapes.length(start), 2)
    nodes = rod.refine(start) + np.random.default_rng(4).normal(0.0, 1e-3, (rod.size, 2))
    expected = numeric_gradient(nodes, rod.rest)
    assert rod.energy(nodes) == pytest.approx(rod_energy(nodes, rod.rest), rel=1e-12)
    np.testing.assert_allclose(rod.gradient(nodes), expected, rtol=0,
                               atol=1e-6 * np.abs(expected).max())


def test_the_sensitivity_to_the_poses_is_that_of_the_equilibria():
    start, _ = tasks.task('QSW->HSW', 12)
    rod = ClampedRod(12, shapes.length(start), 3)
    poses = rod.poses_of(start)
    equilibrium = rod.equilibrium(rod.refine(start), poses)
    direction = np.array([0.01, -0.005, 0.05, -0.01, 0.004, -0.08])
    h = 1e-5
    ahead = rod.equilibrium(equilibrium.nodes, poses + h * direction).nodes
    behind = rod.equilibrium(equilibrium.nodes, poses - h * direction).nodes
    numeric = (ahead - behind) / (2 * h)
    predicted = rod.sensitivity(equilibrium) @ direction
    np.testing.assert_allclose(predicted, numeric, rtol=0, atol=1e-6 * np.abs(numeric).max())


@pytest.mark.parametrize('name', ('QSW->HSW', 'I->S'))
def test_every_planned_shape_is_an_equilibrium_under_its_poses(name):
    start, target = tasks.task(name, 12)
    # One link per segment: every node of the planner's rod is published.
    result = PhysicalPlanner(subdivisions=1).plan(start, target, 10)
    assert result.success and result.status is Status.CONVERGED, result.reason
    rest = shapes.length(start) / 11
    squeezed = numeric_gradient(0.95 * result.trajectory[5], rest, stretch=PLANNED)[2:-2]
    # The differences' own error: the energy's rounding over the step, eps E / h, and their
    # truncation, h^2 / 6 times a third derivative of order K_s / l_r (both far below 1e-7 N).
    energy = max(rod_energy(shape, rest, PLANNED) for shape in result.trajectory)
    rounding = np.finfo(float).eps * energy / 1e-7 + 1e-14 * PLANNED / rest ** 2
    for t, shape in enumerate(result.trajectory):
        # The grippers clamp nodes 0, 1 and N-2, N-1: the others must feel no force. The
        # bound is the tolerance the planner states, plus the differences' own error.
        force = np.abs(numeric_gradient(shape, rest, stretch=PLANNED)[2:-2]).max()
        assert force < force_tolerance(start) + rounding, (t, force)
    assert np.abs(squeezed).max() > 1.0                # what a non-equilibrium looks like
    # The grippers hold the start's ends and end directions.
    np.testing.assert_array_equal(result.trajectory[0][[0, -1]], start[[0, -1]])
    for ends in ((0, 1), (-2, -1)):
        planned, held = (np.diff(shape[list(ends)], axis=0)[0] for shape in
                         (result.trajectory[0], start))
        cross = planned[0] * held[1] - planned[1] * held[0]
        assert cross == pytest.approx(0.0, abs=1e-15) and planned @ held > 0


@pytest.mark.parametrize('name', tuple(tasks.TASKS))
def test_the_rod_takes_the_planned_shapes_when_the_poses_are_executed(name):
    start, target = tasks.task(name)
    result = PhysicalPlanner(subdivisions=3).plan(start, target, 20)
    assert result.success, result.reason
    executed = execution.on_rod(result.trajectory, target, start=start,
                                stretch_stiffness=PLANNED)
    print(f'{name}: executed vs planned {1e3 * executed.planned_mean:.4f} mm (mean), '
          f'final vs target {1e3 * executed.final_mean:.2f} mm, planned '
          f'{1e3 * result.final_error:.2f} mm')
    # The same rod, continued along the same poses: the same equilibria, each within its
    # force tolerance over the rod's least stiffness (the plan's margin) of the other.
    free = 2 * ((len(start) - 1) * 3 + 1 - 8)
    bound = 2 * force_tolerance(start) * np.sqrt(free) / result.min_stability
    assert executed.planned_max <= bound
    assert executed.final_mean == pytest.approx(result.final_error, abs=bound)


def test_the_last_poses_bring_the_cable_closer_to_a_target_it_cannot_rest_in():
    start, target = tasks.task('QSW->L')
    physical = PhysicalPlanner(subdivisions=3).plan(start, target, 20)
    # Ending at the target's own poses, as every other method does.
    at_target_poses = execution.on_rod(
        plan_inextensible(start, target, 20, guide='angle').trajectory, target, start=start)
    print(f'QSW->L final error: {1e3 * physical.final_error:.2f} mm with the chosen last '
          f"poses, {1e3 * at_target_poses.final_mean:.2f} mm at the target's own poses")
    assert at_target_poses.final_mean > 8e-3                 # the target is not a rest shape
    assert physical.final_error < 0.8 * at_target_poses.final_mean


def test_a_replan_warm_started_from_the_plan_continues_it():
    start, target = tasks.task('U->QSW')
    planner = PhysicalPlanner(subdivisions=3)
    first = planner.plan(start, target, 20)
    # Replan from step 5 of the plan, as the cable is there, over the 15 steps left.
    replan = planner.plan(first.trajectory[5], target, 15, warm_start=first,
                          cable_length=first.cable_length)
    assert replan.success, replan.reason
    # The replan's objective is the plan's own over its steps (the accelerations about its
    # start, the directions of reversal): it goes on from where the plan's search stopped,
    # which stops when an iteration gains less than a thousandth, so it may move on a little.
    # A millimetre is the mean gap the plans must keep to a real cable.
    np.testing.assert_allclose(replan.trajectory, first.trajectory[5:], rtol=0, atol=1e-3)
    assert replan.final_error <= first.final_error + 1e-4


def independent_execution(trajectory, start, subdivisions=3, substeps=10, stretch=PLANNED):
    """
    Execute a plan's gripper poses on a rod simulated here, apart from the package.

    Nodes are complex numbers, turning angles the angles of consecutive segments' ratios, and
    each quasi-static increment is a quasi-Newton minimisation (L-BFGS-B) of the energy over
    the free nodes from the last shape, polished at each planned step by Newton's method on a
    Hessian of central differences of the gradient: another formulation and other solvers
    than the planner's banded Newton.

    Returns
    -------
    tuple
        The shapes (T, N, 2) at every step; for each step, how far (m) its answer may be from
        the equilibrium it approximates, |gradient| / the Hessian's smallest eigenvalue
        (the energy is strongly convex near a stable equilibrium); and that eigenvalue (N/m).

    """
    from scipy.optimize import minimize
    s = subdivisions
    size = (len(start) - 1) * s + 1
    rest = shapes.length(start) / (size - 1)
    k_s, k_b = stretch / rest, BEND / rest
    fraction = np.arange(s) / s
    z = np.concatenate([(start[:-1, None, 0] + 1j * start[:-1, None, 1])
                        + fraction * np.diff(start[:, 0] + 1j * start[:, 1])[:, None],
                        [[start[-1, 0] + 1j * start[-1, 1]]]], axis=None)
    free_nodes = slice(s + 1, size - s - 1)

    def clamp(z, left, left_yaw, right, right_yaw):
        z = z.copy()
        z[:s + 1] = left + rest * np.arange(s + 1) * np.exp(1j * left_yaw)
        z[size - 1 - s:] = right - rest * np.arange(s, -1, -1) * np.exp(1j * right_yaw)
        return z

    def energy(free, z):
        z = z.copy()
        z[free_nodes] = free[0::2] + 1j * free[1::2]
        e = np.diff(z)
        stretch = np.abs(e) - rest
        turn = np.angle(e[1:] / e[:-1])
        # d|e|/de and d(angle of e)/de as complex numbers (x + i y components).
        d_e = k_s * stretch * e / np.abs(e)
        d_angle = 1j * e / np.abs(e) ** 2
        d_e[1:] += k_b * turn * d_angle[1:]
        d_e[:-1] -= k_b * turn * d_angle[:-1]
        grad = np.zeros(size, complex)
        grad[:-1] -= d_e
        grad[1:] += d_e
        grad = grad[free_nodes]
        value = 0.5 * k_s * stretch @ stretch + 0.5 * k_b * turn @ turn
        return value, np.column_stack([grad.real, grad.imag]).ravel()

    def hessian(free, z, h=1e-8):
        columns = []
        for k in range(len(free)):
            step = np.zeros(len(free))
            step[k] = h
            columns.append((energy(free + step, z)[1] - energy(free - step, z)[1]) / (2 * h))
        matrix = np.array(columns)
        return 0.5 * (matrix + matrix.T)

    def polished(free, z):
        # Newton on the differenced Hessian until the force stops falling.
        force = np.linalg.norm(energy(free, z)[1])
        for _ in range(4):
            trial = free - np.linalg.solve(hessian(free, z), energy(free, z)[1])
            trial_force = np.linalg.norm(energy(trial, z)[1])
            if not trial_force < force:
                break
            free, force = trial, trial_force
        return free, force, float(np.linalg.eigvalsh(hessian(free, z))[0])

    ends = np.stack([trajectory[:, 0], trajectory[:, -1]], axis=1)
    ends = ends[..., 0] + 1j * ends[..., 1]
    yaws = np.angle(np.stack([trajectory[:, 1] - trajectory[:, 0],
                              trajectory[:, -1] - trajectory[:, -2]], axis=1) @ [1, 1j])
    yaws = np.unwrap(yaws, axis=0)
    executed, bounds, stiffness = [], [], []
    for t in range(len(trajectory)):
        for k in range(1 if t == 0 else substeps):
            a = 1.0 if t == 0 else (k + 1) / substeps
            pose = (ends[max(t - 1, 0)] * (1 - a) + ends[t] * a,
                    yaws[max(t - 1, 0)] * (1 - a) + yaws[t] * a)
            z = clamp(z, pose[0][0], pose[1][0], pose[0][1], pose[1][1])
            free = np.column_stack([z.real, z.imag])[free_nodes].ravel()
            free = minimize(energy, free, args=(z,), jac=True, method='L-BFGS-B',
                            options={'gtol': 1e-5, 'ftol': 1e-12, 'maxiter': 5000}).x
            z[free_nodes] = free[0::2] + 1j * free[1::2]
        free, force, smallest = polished(free, z)
        z[free_nodes] = free[0::2] + 1j * free[1::2]
        executed.append(np.column_stack([z.real, z.imag])[::s])
        bounds.append(force / smallest if smallest > 0.0 else np.inf)
        stiffness.append(smallest)
    return np.array(executed), np.array(bounds), np.array(stiffness)


def test_an_independently_simulated_rod_takes_the_planned_shapes():
    start, target = tasks.task('I->S')
    result = PhysicalPlanner(subdivisions=3).plan(start, target, 20)
    executed, bounds, stiffness = independent_execution(result.trajectory, start, substeps=2)
    distance = np.linalg.norm(executed - result.trajectory, axis=-1).max(axis=1)
    # Each answer is within its bound of the equilibrium it approximates (judged at ten
    # times it), the planner's within its force tolerance over the same stiffness.
    free = 2 * ((len(start) - 1) * 3 + 1 - 2 * 4)
    planned = force_tolerance(start) * np.sqrt(free) / stiffness
    # The refined SCOPE plan's first steps, for contrast: the rod does not take them.
    scope_plan = plan_inextensible(start, target, 20, guide='angle').trajectory[:4]
    scope_distance = np.linalg.norm(independent_execution(scope_plan, start, substeps=4)[0]
                                    - scope_plan, axis=-1)
    print(f'I->S on an independent rod: scope_physical executed vs planned, largest '
          f'{1e3 * distance.max():.6f} mm, allowed {1e3 * (10 * bounds + planned).min():.6f}'
          f'-{1e3 * (10 * bounds + planned).max():.6f} mm by step; the refined SCOPE plan, '
          f'first 4 steps, {1e3 * scope_distance.mean():.2f} mm (mean)')
    assert np.all(distance <= 10 * bounds + planned), (distance, bounds, planned)
    assert scope_distance.mean() > 1e-3


def test_a_move_that_departs_from_its_linear_response_is_refused_as_a_branch_jump():
    # The search moves every step's poses and finds its equilibrium again from the linear
    # prediction; told the rod does not move (a zero sensitivity), the equilibrium it finds
    # departs from that prediction by more than half the move: the move is refused (the cable
    # might have left its branch), rather than taken.
    from scope_ros.physical.poses import initial_poses, PoseSearch
    start, target = tasks.task('QSW->HSW', 10)
    rod = ClampedRod(10, shapes.length(start), 3, stretch_stiffness=PLANNED)
    reference = np.array([start + k * 0.002 for k in range(4)])
    poses = initial_poses(rod, reference)
    equilibria = rod.equilibria(np.array([rod.refine(x) for x in reference]), poses)
    search = PoseSearch(rod, reference, reference[-1], 5.0, 0.0)
    state = search.with_sensitivities(search.state(poses, equilibria))
    step = np.tile([0.0, 0.0, 0.01, 0.0, 0.0, -0.01], (3, 1))
    assert search.moved(state, step) is not None                  # predicted: taken
    state.sensitivities = np.zeros_like(state.sensitivities)
    assert search.moved(state, step) is None                      # unpredicted: refused


@pytest.mark.parametrize('num_points, guide, task', [
    (60, 'angle', 1), (60, 'linear', 1), (100, 'linear', 1),
    # The linear guide's own poses lead the rod's Newton astray here: searched from the
    # angle guide's poses, for the same shapes.
    (60, 'linear', 'I->S')])
def test_fine_targets_get_physical_and_scope_plans(num_points, guide, task):
    start, target = (tasks.task(task, num_points) if isinstance(task, str)
                     else tasks.random_task(task, num_points))
    result = PhysicalPlanner().plan(start, target, 50, guide=guide)
    assert result.success, result.reason
    assert result.trajectory.shape == (50, num_points, 2)
    # Its grippers hold the start's ends, and it says how close it ends to the target.
    np.testing.assert_allclose(result.trajectory[0, [0, -1]], start[[0, -1]], atol=1e-9)
    assert np.isfinite(result.final_error)
    # Its shapes are the rod's: each keeps the cable's length to its stretch.
    rest = shapes.length(start)
    assert np.abs(shapes.length(result.trajectory) - rest).max() <= 1e-3 * rest
    # The convex problem plans at this size too, exact at both ends.
    scope = plan(start, target, 50, guide=guide)
    assert scope.success, scope.reason
    np.testing.assert_array_equal(scope.trajectory[-1], target)


@pytest.mark.parametrize('seed', (2, 4))
def test_fine_random_arches_are_planned(seed):
    # At N = 60, T = 50 these random smooth arches (angle guide) were refused: "no equilibrium
    # after 60 Newton steps". Their first search's plan passes a fold; the search again from
    # the other guide's poses then found no equilibrium from those poses' reference shapes, and
    # that ended the plan, where the search from the followed prefix (the cable's own way up to
    # the fold) plans it. The plan is still checked as every plan is: followed without a fold.
    start, target = tasks.random_task(seed, 60)
    result = PhysicalPlanner().plan(start, target, 50, 'angle')
    assert result.success, result.reason
    assert result.trajectory.shape == (50, 60, 2)
