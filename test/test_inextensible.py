"""The inextensible refinement: every segment at its length, start and target hard."""

import collections
import types

import numpy as np
import pytest
from scope_ros import core
from scope_ros.core import guides, inextensible, shapes, Status
from scope_ros.sim import tasks

pytestmark = pytest.mark.numeric


@pytest.mark.parametrize('name', tuple(tasks.TASKS))
def test_the_refinement_makes_every_segment_its_length(name):
    start, target = tasks.task(name)
    result = core.plan_inextensible(start, target, 20, guide='angle')
    faithful = core.plan(start, target, 20, guide='angle')
    assert result.success and result.status is Status.CONVERGED, result.reason
    rest = shapes.length(start) / 19
    lengths = shapes.segment_lengths(result.trajectory[1:-1])
    assert np.abs(lengths - rest).max() <= inextensible.SEGMENT_TOLERANCE
    assert result.max_length_error <= 1e-3 < faithful.max_length_error
    np.testing.assert_array_equal(result.trajectory[0], start)
    np.testing.assert_array_equal(result.trajectory[-1], target)
    # Still a smooth plan: the smoothness it pays for exact length is small.
    assert result.smoothness <= 1.05 * faithful.smoothness
    print(f'{name}: SCOPE {100 * faithful.max_length_error:.2f} cm -> '
          f'{1e3 * result.max_length_error:.3f} mm, {result.solve_path}')


def test_the_banded_schur_step_equals_the_conjugate_gradient_step(monkeypatch):
    # Which step solves is counted: the band's LAPACK Cholesky, or conjugate gradients.
    ran = collections.Counter()
    band_cholesky, cg_step = inextensible.lapack.dpbtrf, inextensible.InextensibleProblem._step_cg
    monkeypatch.setattr(inextensible, 'lapack', types.SimpleNamespace(
        dpbtrf=lambda *a, **k: ran.update(['band']) or band_cholesky(*a, **k),
        dpbtrs=inextensible.lapack.dpbtrs))
    monkeypatch.setattr(inextensible.InextensibleProblem, '_step_cg',
                        lambda *a, **k: ran.update(['cg']) or cg_step(*a, **k))
    start, target = tasks.task('U->QSW', 12)
    dense = core.Planner().plan_inextensible(start, target, 9)
    assert ran['band'] > 0 and ran['cg'] == 0
    ran.clear()
    sparse = core.Planner().plan_inextensible(
        start, target, 9, step_backend=inextensible.StepBackend.CONJUGATE_GRADIENT)
    assert ran['cg'] > 0 and ran['band'] == 0
    assert dense.success and sparse.success
    # Each stops within SEGMENT_TOLERANCE of the lengths: judged at ten times that.
    np.testing.assert_allclose(dense.trajectory, sparse.trajectory, rtol=0,
                               atol=10 * inextensible.SEGMENT_TOLERANCE)


def test_a_refinement_that_cannot_converge_is_a_failure(monkeypatch):
    start, target = tasks.task('I->S')
    problem = inextensible.InextensibleProblem((20, 20, 2), 1.0, 0.1)
    first = core.plan(start, target, 20)
    # Steps counted: two iterations are two linearised QPs solved, not three.
    steps, step = [], problem._step
    monkeypatch.setattr(problem, '_step', lambda *a, **k: steps.append(1) or step(*a, **k))
    refined = problem.refine(first.trajectory, guides.linear(start, target, 20),
                             shapes.length(start) / 19, max_iterations=2)
    assert not refined.converged and refined.iterations == 2 and len(steps) == 2


def test_conjugate_gradients_stop_at_the_deadline_within_a_step(monkeypatch):
    # A clock that ticks once per reading: the deadline passes inside the first step's
    # conjugate gradients, which must stop there rather than finish the step.
    start, target = tasks.task('U->QSW', 12)
    first = core.plan(start, target, 9)
    problem = inextensible.InextensibleProblem((12, 9, 2), 1.0, 0.1,
                                               inextensible.StepBackend.CONJUGATE_GRADIENT)
    ticks = iter(range(1000))
    monkeypatch.setattr(inextensible, 'time', types.SimpleNamespace(
        perf_counter=lambda: float(next(ticks))))
    refined = problem.refine(first.trajectory, guides.linear(start, target, 9),
                             shapes.length(start) / 11, deadline=1.5)
    assert not refined.converged and refined.iterations == 0


# Targets whose refinement the plain steps (SCOPE's Hessian alone) do not finish in
# MAX_ITERATIONS at these sizes (N, T = 50, guide, random_task seed or a benchmark task).
FINE = [(60, 'angle', 4), (100, 'angle', 3), (100, 'angle', 'I->S'), (60, 'linear', 1),
        (100, 'linear', 3), (100, 'linear', 'QSW->L')]


@pytest.mark.parametrize('num_points, guide, task', FINE)
def test_fine_plans_converge_in_as_few_iterations_as_coarse_ones(num_points, guide, task):
    start, target = (tasks.task(task, num_points) if isinstance(task, str)
                     else tasks.random_task(task, num_points))
    result = core.plan_inextensible(start, target, 50, guide=guide)
    assert result.status is Status.CONVERGED, result.reason
    rest = shapes.length(start) / (num_points - 1)
    lengths = shapes.segment_lengths(result.trajectory[1:-1])
    assert np.abs(lengths - rest).max() <= inextensible.SEGMENT_TOLERANCE
    np.testing.assert_array_equal(result.trajectory[0], start)
    np.testing.assert_array_equal(result.trajectory[-1], target)
    # The benchmark's coarse plans (N = T = 20) take up to 43 iterations.
    assert result.iterations <= 43


def test_the_tension_step_solves_its_kkt_system_as_an_independent_solver_does():
    start, target = tasks.random_task(3, 30)
    first = core.plan(start, target, 12, guide='angle')
    problem = inextensible.InextensibleProblem((30, 12, 2), 1.0, 0.1)
    x = first.trajectory[1:-1]
    seg = np.diff(x, axis=1)
    lengths = np.linalg.norm(seg, axis=-1)
    unit = seg / lengths[..., None]
    rest = shapes.length(start) / 29
    q = problem.form.linear_term(start, target, guides.angle(start, target, 12))
    multipliers = np.random.default_rng(0).normal(size=lengths.shape)
    stepped, lam = problem._tense_step(q, x, unit, lengths, rest, multipliers)
    # The same system written out densely here, and solved by LAPACK's LU.
    n, N, d = x.shape
    hessian = problem.form.H.toarray()
    jacobian = np.zeros((n * (N - 1), n * N * d))
    curvature = np.zeros_like(hessian)
    for t in range(n):
        for j in range(N - 1):
            row = t * (N - 1) + j
            a, b = (t * N + j) * d, (t * N + j + 1) * d
            jacobian[row, a:a + d], jacobian[row, b:b + d] = -unit[t, j], unit[t, j]
            block = max(multipliers[t, j], 0.0) / lengths[t, j] * (
                np.eye(d) - np.outer(unit[t, j], unit[t, j]))
            for p, r, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
                curvature[p:p + d, r:r + d] += sign * block
    kkt = np.block([[hessian + curvature, jacobian.T],
                    [jacobian, np.zeros((len(jacobian),) * 2)]])
    rhs = np.concatenate([-(q - curvature @ x.ravel()), np.full(len(jacobian), rest)])
    expected = np.linalg.solve(kkt, rhs)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(stepped.ravel(), expected[:n * N * d], rtol=0,
                               atol=1e-9 * scale)
    np.testing.assert_allclose(lam.ravel(), expected[n * N * d:], rtol=0, atol=1e-9 * scale)


def test_a_tension_step_that_fails_leaves_its_iteration_to_the_plain_step(monkeypatch):
    start, target = tasks.random_task(4, 60)
    guide = guides.angle(start, target, 50)
    first = core.plan(start, target, 50, guide=guide)
    problem = inextensible.InextensibleProblem((60, 50, 2), 1.0, 0.1)
    tried, plain, step = [], [], problem._step

    def failing(*args, **kwargs):
        tried.append(1)
        raise np.linalg.LinAlgError('a factorisation that failed')

    monkeypatch.setattr(problem, '_tense_step', failing)
    monkeypatch.setattr(problem, '_step', lambda *a, **k: plain.append(1) or step(*a, **k))
    refined = problem.refine(first.trajectory, guide, shapes.length(start) / 59,
                             max_iterations=12)
    assert refined.iterations == 12 and len(plain) == 12 and len(tried) > 0
