"""The core library without ROS: shapes, benchmark tasks, requests, the SCOPE problem."""

from bounds import closed_form_error
import numpy as np
import pytest
from reference import unconstrained_minimiser
from scope_ros import core
from scope_ros.core import PlanningError, request, shapes, Status
from scope_ros.core.shapes import ShapeError
from scope_ros.sim import tasks

pytestmark = pytest.mark.numeric


def test_resample_keeps_ends_and_spaces_nodes_at_equal_arc_length():
    # A right angle of two 1 m legs, densely sampled unevenly.
    leg = np.linspace(0.0, 1.0, 7) ** 2
    curve = np.vstack([np.column_stack([leg, 0 * leg]),
                       np.column_stack([1 + 0 * leg[1:], leg[1:]])])
    out = shapes.resample(curve, 5)
    np.testing.assert_allclose(out, [[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 1]], atol=1e-12)
    # The ends exactly as given (the grippers hold them): 0.7 + (0.1 - 0.7) is not 0.1.
    back = np.array([[1.0, 0.0], [0.7, 0.0], [0.1, 0.0]])
    np.testing.assert_array_equal(shapes.resample(back, 4)[[0, -1]], back[[0, -1]])


def test_resample_of_an_evenly_spaced_shape_is_the_shape():
    start, _ = tasks.task('I->S')
    np.testing.assert_allclose(shapes.resample(start, len(start)), start, atol=1e-9)


def test_length_error_and_smoothness_of_known_shapes():
    straight = np.column_stack([np.linspace(0, 1, 11), np.zeros(11)])
    assert shapes.length(straight) == pytest.approx(1.0)
    assert shapes.length_error(straight * 0.9, 1.0) == pytest.approx(0.1)
    assert shapes.length_error(straight * 1.1, 1.0) == pytest.approx(0.1)     # stretched too
    trajectory = np.stack([straight, straight + [0.0, 0.1], straight + [0.0, 0.3]])
    assert shapes.smoothness(trajectory) == pytest.approx(11 * (0.1 ** 2 + 0.2 ** 2))
    left, right = shapes.end_yaws(np.array([[0, 0], [0, 1], [1, 1], [1, 0]], float))
    assert left == pytest.approx(np.pi / 2) and right == pytest.approx(-np.pi / 2)


@pytest.mark.parametrize('points, reason', [
    (np.zeros((0, 3)), 'has 0 points'),
    (np.zeros((2, 3)), 'has 2 points'),
    ([[0, 0, 0], [np.nan, 0, 0], [1, 0, 0]], 'non-finite coordinate at point 1'),
    ([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]], 'zero-length segment between points 1'),
])
def test_as_shape_refuses_what_cannot_be_planned(points, reason):
    with pytest.raises(ShapeError, match=reason):
        shapes.as_shape(points, name='target shape')


@pytest.mark.parametrize('name', tasks.SHAPE_NAMES)
def test_benchmark_shapes_follow_the_baselines_resampling_rule(name):
    shape = tasks.benchmark_shape(name, 20)
    segment = tasks.CABLE_LENGTH / 19
    assert shape.shape == (20, 2)
    assert np.all(np.abs(shapes.segment_lengths(shape) - segment) <= tasks.RESAMPLE_TOLERANCE)


def test_task_placement_mirrors_the_start_and_shifts_the_target():
    start, target = tasks.task('QSW->L')
    np.testing.assert_allclose(start * [1, -1], tasks.benchmark_shape('QSW', 20))
    np.testing.assert_allclose(target - [0.1, 0.0], tasks.benchmark_shape('L', 20))
    with pytest.raises(ValueError, match='unknown task'):
        tasks.task('S->I')


def test_prepare_resamples_and_refuses_a_target_of_another_length():
    start, target = tasks.task('U->QSW')
    as3d = np.column_stack([start, np.full(len(start), 0.25)])
    dense = shapes.resample(np.column_stack([target, np.full(len(target), 0.25)]), 200)
    prepared = request.prepare(as3d, dense, 15, length_tolerance=0.01)
    assert prepared.start.shape == prepared.target.shape == (15, 2)
    assert prepared.plane_z == 0.25
    assert prepared.cable_length == pytest.approx(shapes.length(prepared.start))
    with pytest.raises(ShapeError, match=r'shorter by 0\.06\d\d m, beyond length_tolerance'):
        request.prepare(as3d, dense * [0.9, 0.9, 1.0], 15, length_tolerance=0.01)


@pytest.mark.parametrize('change, reason', [
    (lambda t: t + [0.0, 0.0, 0.01], r"target shape leaves the cable's plane z = 0\.2500 m: "
     r'point 0 is at z = 0\.2600 m, 0\.0100 m off'),
    (lambda t: t + np.outer(np.linspace(0, 1, len(t)), [0, 0, 0.1]), 'point 19 is at'),
])
def test_prepare_refuses_points_off_the_cables_plane(change, reason):
    start, target = (np.column_stack([s, np.full(len(s), 0.25)]) for s in tasks.task('I->S'))
    request.prepare(start, target + [0, 0, 5e-4], 20, 0.01, planar_tolerance=1e-3)
    with pytest.raises(ShapeError, match=reason):
        request.prepare(start, change(target), 20, 0.01, planar_tolerance=1e-3)


def test_prepare_refuses_a_target_in_another_frame():
    start, target = tasks.task('I->S')
    with pytest.raises(ShapeError, match="target shape is in frame 'camera' but the current "
                       "shape in 'world'"):
        request.prepare(start, target, 20, 0.01, start_frame='world', target_frame='camera')
    request.prepare(start, target, 20, 0.01, start_frame='world', target_frame='')


# --- SCOPE against independent checks (docs/method.md, sections 3 and 4) ------------------

@pytest.mark.parametrize('name', tuple(tasks.TASKS))
def test_with_the_linear_guide_the_optimum_is_the_linear_interpolation(name):
    start, target = tasks.task(name)
    result = core.plan(start, target, 20, w_smooth=1.0, w_guide=0.1)
    assert result.success and result.status is Status.OPTIMAL, result.reason
    # The closed form answered (a fallback path polished by Newton gets the same numbers).
    assert result.solve_path == 'closed_form' and result.gap == 0.0, result.solve_path
    s = np.linspace(0.0, 1.0, 20)[:, None, None]
    interpolation = (1.0 - s) * start + s * target
    # The closed form is exact: only rounding separates it from the interpolation.
    rounding = closed_form_error(20, 1.0, 0.1, max(np.abs(start).max(), np.abs(target).max()))
    np.testing.assert_allclose(result.trajectory, interpolation, rtol=0, atol=rounding)
    # The paper's 'max error' of faithful SCOPE is that interpolation's compression: 19
    # segments, each off by at most twice the nodes' rounding.
    lengths = np.linalg.norm(np.diff(interpolation, axis=1), axis=-1).sum(axis=1)
    compression = np.abs(lengths - np.linalg.norm(np.diff(start, axis=0), axis=-1).sum())
    assert result.max_length_error == pytest.approx(compression.max(), rel=0,
                                                    abs=2 * 19 * 2 * rounding)


def test_a_feasible_guide_gives_the_unconstrained_minimiser():
    start, target = tasks.task('QSW->HSW')
    rng = np.random.default_rng(3)
    guide = shapes.linear_interpolation(start, target, 12) + rng.normal(0, 5e-3, (12, 20, 2))
    # A generous l0 keeps every cone inactive: the optimum is then the unconstrained minimiser.
    l0 = 2.0 * tasks.CABLE_LENGTH / 19
    result = core.plan(start, target, 12, guide=guide, w_smooth=1.0, w_guide=2.0,
                       segment_length=l0)
    assert result.success and result.solve_path == 'closed_form' and result.gap == 0.0
    expected = unconstrained_minimiser(start, target, guide, 1.0, 2.0)
    assert shapes.segment_lengths(expected).max() < l0
    # Two direct solves of the same linear systems: they differ by rounding only.
    scale = max(np.abs(start).max(), np.abs(target).max(), np.abs(guide).max())
    np.testing.assert_allclose(result.trajectory, expected, rtol=0,
                               atol=2 * closed_form_error(12, 1.0, 2.0, scale))


def test_an_infeasible_guide_activates_the_cones_and_the_solution_respects_them():
    start, target = tasks.task('I->S')
    guide = shapes.linear_interpolation(start, target, 10)
    guide[1:-1] *= 1.6            # stretched far beyond the cable's length
    result = core.plan(start, target, 10, guide=guide, w_smooth=1.0, w_guide=10.0)
    assert result.success and result.solve_path in ('active_set', 'interior', 'conic')
    unconstrained = unconstrained_minimiser(start, target, guide, 1.0, 10.0)
    l0 = result.segment_length
    assert shapes.segment_lengths(unconstrained).max() > 1.2 * l0   # the cones must bind
    lengths = shapes.segment_lengths(result.trajectory)
    assert lengths.max() <= l0 * (1 + 1e-6)
    assert np.sum(lengths[1:-1] > l0 * (1 - 1e-4)) >= 10             # active segments
    assert np.abs(result.trajectory - unconstrained).max() > 0.05


def test_a_problem_is_built_once_per_size_and_weights():
    planner = core.Planner()
    first = planner.plan(*tasks.task('QSW->HSW'), 20, path='conic')
    assert first.success and first.compiled and first.solve_path == 'conic'
    second = planner.plan(*tasks.task('U->QSW'), 20, path='conic')
    assert second.success and not second.compiled
    assert planner.compilations == 1
    np.testing.assert_array_equal(second.trajectory[-1], tasks.task('U->QSW')[1])
    # Other weights: one new problem, then reused again.
    planner.plan(*tasks.task('QSW->HSW'), 20, w_guide=0.5, path='conic')
    assert not planner.plan(*tasks.task('QSW->L'), 20, w_guide=0.5, path='conic').compiled
    assert planner.compilations == 2


def test_anything_but_optimal_is_a_failure_with_its_reason():
    start, target = tasks.task('QSW->L')
    result = core.plan(start, target, 20, path='conic', max_iter=1)
    assert not result.success and result.trajectory is None
    assert result.status is Status.ITERATION_LIMIT and not result.status.success
    assert result.reason == 'a solver limit, max_iter, was hit'
    with pytest.raises(PlanningError, match=r'plan failed \(iteration_limit\): a solver limit'):
        result.raise_for_status()


def test_bad_problem_data_is_refused_with_shapes_in_the_message():
    start, target = tasks.task('QSW->HSW')
    problem = core.ScopeProblem(20, 10)
    with pytest.raises(ValueError, match=r'target of shape \(19, 2\) does not match \(20, 2\)'):
        problem.solve(start, target[:-1])
    with pytest.raises(ValueError, match='longer than the segment length bound'):
        problem.solve(start, target, segment_length=0.03)
