"""The energy-based baseline, the angle guide, the exact shortcuts, the benchmark's smoke run."""

import collections
import csv

from bounds import (assert_same_optimum, certified_radius, CLARABEL_GAP, clarabel_radius,
                    gap_radius, POSITION_FLOOR)
from helpers import random_shape
import numpy as np
import pytest
from reference import reference_scope
from scipy.optimize import approx_fprime
from scope_ros import baseline, core, rod
from scope_ros.baseline import energy_method
from scope_ros.core import guides, shapes, Status
from scope_ros.core.instance import Frame, make_instance
from scope_ros.core.solvers import Start
from scope_ros.sim import tasks
from scope_ros.tools import benchmark
from scope_ros.tools.cvxpy_models import CompiledPlanner

pytestmark = pytest.mark.numeric


def test_the_rod_energy_gradient_matches_finite_differences():
    start, _ = tasks.task('I->S', 12)
    model = rod.RodModel.published(tasks.CABLE_LENGTH / 11)
    shape = start + np.random.default_rng(0).normal(0.0, 2e-3, start.shape)
    numeric = approx_fprime(shape.ravel(), lambda x: model.energy(x.reshape(-1, 2))[0], 1e-8)
    analytic = model.energy(shape)[1].ravel()
    assert np.linalg.norm(numeric - analytic) <= 1e-4 * np.linalg.norm(analytic)


def test_the_baseline_profiles_keep_segments_at_rest_length_and_end_at_the_target():
    start, target = tasks.task('QSW->HSW', 10)
    l_s = tasks.CABLE_LENGTH / 9
    profiles = energy_method.profiles(start, target, l_s)
    np.testing.assert_allclose(shapes.segment_lengths(profiles[:-1]), l_s, rtol=1e-12)
    np.testing.assert_array_equal(profiles[-1], target)
    k = int(np.argmax(np.abs(start[:, 1] - target[:, 1])))
    assert len(profiles) - 1 == abs(int(np.floor((target[k, 1] - start[k, 1]) / (0.2 * l_s))))
    weights = energy_method.control_weights(10)
    assert weights[0] == weights[-1] == 1.5e6 and weights[4] == 1.5e6 + 20
    # Each segment turns the short way round, also where its angle crosses +-pi (both shapes
    # turned half a turn): never further from its start angle than its target is. Each node is
    # a sum of up to N rounded segments: angles are off by at most about N eps.
    a, b = (np.arctan2(*shapes.segments(-shape)[:, ::-1].T) for shape in (start, target))
    for profile in energy_method.profiles(-start, -target, l_s):
        turned = np.arctan2(*shapes.segments(profile)[:, ::-1].T)
        assert np.all(np.abs(guides.wrap_angle(turned - a))
                      <= np.abs(guides.wrap_angle(b - a)) + 10 * len(start) * np.finfo(float).eps)


def test_the_baseline_reaches_the_target_within_its_stopping_tolerance():
    start, target = tasks.task('QSW->HSW', 10)
    result = baseline.solve(start, target)
    mean, worst = result.final_error
    print(f'energy QSW->HSW N=10: {result.iterations} iterations, {result.solve_time:.2f} s, '
          f'final error mean {1e3 * mean:.2f} mm, max {1e3 * worst:.2f} mm')
    assert result.converged and mean < energy_method.STOP_MEAN_ERROR
    # Not a trivial pass: the start is far from the target.
    assert shapes.shape_error(start, target).mean > 20 * energy_method.STOP_MEAN_ERROR
    planned = baseline.plan(start, target, 7)
    assert planned.status is Status.CONVERGED and planned.trajectory.shape == (7, 10, 2)
    np.testing.assert_array_equal(planned.trajectory[-1], result.states[-1])
    # With a quarter of the step bound a profile takes several iterations, and still converges.
    slow = baseline.solve(start, target, step_bound=energy_method.STEP_BOUND / 4)
    assert slow.converged
    assert slow.iterations > len(energy_method.profiles(start, target, shapes.length(start) / 9))


@pytest.mark.parametrize('name', tuple(tasks.TASKS))
def test_the_angle_guide_keeps_every_segment_at_its_length(name):
    start, target = tasks.task(name)
    guide = guides.angle(start, target, 15)
    s = np.linspace(0.0, 1.0, 15)[:, None]
    expected = ((1 - s) * shapes.segment_lengths(start)[None]
                + s * shapes.segment_lengths(target)[None])
    np.testing.assert_allclose(shapes.segment_lengths(guide), expected, rtol=1e-9)
    np.testing.assert_array_equal(guide[0], start)
    np.testing.assert_array_equal(guide[-1], target)
    # Rounding of a chain of N segments: N eps L.
    rounding = len(start) * np.finfo(float).eps * shapes.length(start)
    # Its centroid moves on the straight line between the two shapes' centroids.
    np.testing.assert_allclose(guide.mean(axis=1), (1 - s) * start.mean(axis=0)
                               + s * target.mean(axis=0), rtol=0, atol=rounding)
    # Segments turn the short way round, also where their angles cross +-pi: both shapes turned
    # half a turn give the guide turned half a turn.
    np.testing.assert_allclose(guides.angle(-start, -target, 15), -guide, rtol=0, atol=rounding)
    # It is not the linear interpolation, which compresses the cable.
    assert shapes.length_error(guides.linear(start, target, 15), shapes.length(start)).max() \
        > 100 * shapes.length_error(guide, shapes.length(start)).max()


def test_every_shortcut_agrees_with_the_plain_clarabel_solve_on_random_instances():
    rng = np.random.default_rng(1)
    used = collections.Counter()
    active = 0
    for trial in range(36):
        n, t = int(rng.integers(4, 12)), int(rng.integers(3, 12))
        start, target = random_shape(rng, n, 0.05), random_shape(rng, n, 0.05)
        guide = (guides.angle if trial % 3 == 0 else guides.linear)(start, target, t)
        if trial % 3 == 2:
            guide = guide * rng.uniform(1.0, 1.4)          # stretched: cones bind
        w_guide = float(rng.choice([0.1, 1.0, 10.0]))
        planner = core.Planner()
        ours = planner.plan(start, target, t, guide=guide, w_guide=w_guide)
        full = CompiledPlanner().plan(start, target, t, guide=guide, w_guide=w_guide)
        plain = reference_scope(start, target, guide, 1.0, w_guide, ours.segment_length)
        assert ours.success and full.success and plain is not None, trial
        # The plain interior-point answer is within its stopping rule's radius of the
        # optimum, ours within its certificate's; two certified answers agree to theirs.
        tolerance = clarabel_radius(plain, guide, 1.0, w_guide) + certified_radius(ours)
        assert np.abs(ours.trajectory - plain).max() <= tolerance, trial
        assert_same_optimum(ours, full, guide, 1.0, w_guide)
        lengths = shapes.segment_lengths(ours.trajectory)
        assert lengths.max() <= ours.segment_length * (1 + 1e-6)
        active += bool(np.any(lengths[1:-1] > ours.segment_length * (1 - 1e-5)))
        used[ours.solve_path] += 1
    print(f'solve paths used: {dict(used)}; instances with active cones: {active}')
    assert {'closed_form', 'active_set'} <= set(used) and active >= 5


def test_a_forced_shortcut_that_cannot_certify_fails_instead_of_answering():
    start, target = tasks.task('I->S', 8)
    guide = 1.5 * guides.linear(start, target, 6)
    result = core.plan(start, target, 6, guide=guide, w_guide=10.0, path='closed_form')
    assert not result.success and result.status is Status.NOT_CERTIFIED
    assert result.reason.startswith('a segment of ') and 'exceeds l0' in result.reason


def test_the_benchmark_smoke_run_writes_its_table_csv_and_figures(tmp_path, capsys):
    assert benchmark.main(['-N', '8', '-T', '6', '--repeats', '1', '--tasks', 'QSW->HSW',
                           'U->QSW', '--output-dir', str(tmp_path)]) == 0
    # The 3D task's rows come last: SCOPE and the refinement, both guides, no baseline.
    with open(tmp_path / 'results.csv', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    scope_methods = ('SCOPE (linear guide)', 'SCOPE inextensible (linear guide)',
                     'SCOPE (angle guide)', 'SCOPE inextensible (angle guide)')
    assert [(r['task'], r['method']) for r in rows] == [
        (task, method) for task in ('QSW->HSW', 'U->QSW')
        for method in scope_methods + ('scope_physical (angle guide)', 'energy-based')] + [
        ('QSW->HSW tilted', method) for method in scope_methods]
    for r in rows:
        assert int(r['N']) == 8 and int(r['T']) == 6
        if r['method'].startswith('SCOPE inextensible'):
            assert float(r['max_length_error_m']) < 1e-3
        elif r['method'].startswith('SCOPE'):
            # Plain cvxpy stops at Clarabel's 1e-10 gap: at most its radius off (the benchmark's
            # answers here are the closed form, exact).
            radius = gap_radius(CLARABEL_GAP, int(r['T']))
            assert float(r['diff_vs_plain_m']) <= radius and float(r['final_error_max_m']) == 0
            # Faithful SCOPE compresses the cable: the table shows it.
            assert float(r['max_length_error_m']) > 1e-3
    assert 'paper: time (s)' in (tmp_path / 'results.md').read_text()
    with open(tmp_path / 'closed_loop.csv', encoding='utf-8') as stream:
        loops = list(csv.DictReader(stream))
    assert [(r['task'], r['method'], r['loop']) for r in loops] == [
        (task, method, loop) for task in ('QSW->HSW', 'U->QSW')
        for method in ('SCOPE (linear guide)', 'scope_physical (angle guide)')
        for loop in ('open', 'closed')]
    # One replan a step from the first step the cable has gone to (not from step 0), none with
    # one step to go: two of T = 6.
    assert all(int(r['replans']) == 2 for r in loops if r['loop'] == 'closed')
    # Executability is measured on MuJoCo's cable, planar tasks: SCOPE's shapes are not a
    # cable's, and scope_physical's are (within the millimetre, the end within 0.5 mm
    # of its prediction).
    for r in rows[:-4]:
        executed = float(r['executed_vs_planned_mean_m'])
        if r['method'] == 'SCOPE (linear guide)':
            assert executed > 1e-3
        elif r['method'].startswith('scope_physical'):
            assert executed < 1e-3
            assert float(r['executed_final_mean_m']) == pytest.approx(
                float(r['predicted_final_error_m']), abs=5e-4)
    assert (tmp_path / 'QSW_to_HSW.png').stat().st_size > 10_000
    assert '| QSW->HSW | SCOPE (linear guide) |' in capsys.readouterr().out


def test_the_persistent_conic_solver_re_solves_new_data_and_reports_its_limits():
    rng = np.random.default_rng(7)
    problem = core.ScopeProblem(9, 8, 2, 1.0, 5.0)
    compiled = CompiledPlanner()
    for trial in range(4):       # the first assembles the solver, the others update q and b
        start, target = random_shape(rng, 9, 0.05), random_shape(rng, 9, 0.05)
        guide = 1.3 * guides.linear(start, target, 8)
        # b holds l0 (over the cable's length): a new bound each time.
        l0 = 0.05 * (1.0 + 0.1 * trial)
        conic = problem.solve(start, target, guide, path='conic', segment_length=l0)
        full = compiled.plan(start, target, 8, guide, 1.0, 5.0, segment_length=l0)
        assert conic.success and conic.compiled == (trial == 0), conic.status
        assert_same_optimum(conic, full, guide, 1.0, 5.0)
        # Clarabel's own answer, before the polish: within its stopping rule of the optimum.
        given = make_instance(problem.dims, start, target, guide, segment_length=l0)
        frame = Frame.of(given)
        local = problem.path('conic').solve(frame.instance(given), Start())
        raw = frame.from_local(local.trajectory)
        tolerance = clarabel_radius(raw, guide, 1.0, 5.0) + certified_radius(conic)
        assert np.abs(raw - conic.trajectory).max() <= tolerance, trial
    limited = problem.solve(start, target, guide, path='conic', max_iter=1)
    assert not limited.success and limited.trajectory is None
    assert limited.status is Status.ITERATION_LIMIT
    assert limited.reason == 'a solver limit, max_iter, was hit'


def test_the_active_cone_benchmark_measures_certified_answers_beside_clarabel():
    from scope_ros.tools.bench import active_cones
    rows = active_cones.run(sizes=((8, 6),), progress=lambda _: None)
    assert [r['kind'] for r in rows] == ['stretched', 'longer middle']
    for r in rows:
        assert r['binding'] > 0 and r['cold_gap'] >= 0.0
        # Warm and conic answers are certified: they agree with the cold one within the
        # radii of their gaps (over L); Clarabel alone and plain cvxpy stop at their
        # tolerances.
        cold = gap_radius(r['cold_gap'], r['T'])
        for kind in ('warm', 'conic'):
            radius = (cold + gap_radius(r[f'{kind}_gap'], r['T'])) / r['cable_length']
            assert r[f'{kind}_error'] <= max(radius, POSITION_FLOOR), kind
        assert r['warm_path'] == 'active_set'
        assert r['plain_error'] < 1e-3 and np.isfinite(r['clarabel_error'])
    table = active_cones.markdown(rows)
    assert table.count('\n| ') == len(rows) and '| stretched | 8 x 6 |' in table


def test_the_compiled_cvxpy_model_is_dpp_and_a_second_solve_does_not_recompile():
    compiled = CompiledPlanner()
    problem, model = compiled.model(20, 20, 2)
    assert model.problem.is_dpp()
    first = compiled.plan(*tasks.task('QSW->HSW'), 20)
    assert first.success and first.compiled and first.solve_path == 'full'
    second = compiled.plan(*tasks.task('U->QSW'), 20)
    assert second.success and not second.compiled
    assert compiled.planner.compilations == 1
    np.testing.assert_array_equal(second.trajectory[-1], tasks.task('U->QSW')[1])
    # Other weights: one new problem and model, then reused again.
    compiled.plan(*tasks.task('QSW->HSW'), 20, w_guide=0.5)
    assert not compiled.plan(*tasks.task('QSW->L'), 20, w_guide=0.5).compiled
    assert compiled.planner.compilations == 2


def test_the_method_scaling_rows_count_plans_and_growth_per_task(tmp_path):
    from scope_ros.tools.bench import scaling
    rows = scaling.run_methods(str(tmp_path), progress=lambda text: None,
                               sizes=((8, 6), (12, 8)), cases=('QSW->HSW', 'random 1'),
                               largest_physical=48)        # scope_physical: 8 x 6 only
    assert len(rows) == 2 * 2 * 2 + 2 * 2
    for row in rows:
        coarse = next(r for r in rows if (r['method'], r['guide'], r['task'], r['N'])
                      == (row['method'], row['guide'], row['task'], 8))
        assert row['growth'] == pytest.approx(row['time_s'] / coarse['time_s'])
        assert row['allowed_growth'] == pytest.approx(2.0 * row['N'] * row['T'] / 48)
        assert row['planned'] == (row['status'] == 'converged')
        if row['method'] == 'scope_inextensible' and row['planned']:
            assert row['segment_error_m'] <= 1e-5
    table = scaling.methods_markdown(rows)
    assert '| scope_inextensible | linear | 12 x 8 | 2/2 |' in table
    assert (tmp_path / 'scaling_methods.csv').exists()
