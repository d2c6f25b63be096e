"""
SCOPE's certified answers where cones bind, at any position and scale.

Backed by what does not share the package's code: KKT residuals computed here from the
objective's gradient written out in numpy, and the problem as the paper writes it
(test/reference.py) solved by a second solver, ECOS.
"""

import dataclasses

from bounds import (assert_same_optimum, certified_radius, closed_form_error, EPS,
                    POSITION_FLOOR, RELATIVE_GAP, solve_error)
from helpers import random_shape
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from reference import objective, reference_scope
from scope_ros import core
from scope_ros.core import guides, shapes
from scope_ros.sim import tasks

pytestmark = pytest.mark.numeric

PATHS = ('auto', 'interior', 'conic')

FEASIBILITY = 1e-9
"""A certified answer's largest excess over a cone, relative to l0 (the package's rule)."""


def kkt_residuals(trajectory, guide, w_smooth, w_guide, segment_length, multipliers):
    """
    Return SCOPE's KKT residuals at a trajectory with cone multipliers lam (one per cone).

    Cone (t, i): h = (|e|^2 - l0^2) / 2 <= 0 with e = p[t, i+1] - p[t, i]. Returns the largest
    stationarity residual over the interior steps, the largest segment excess over l0, the
    largest |lam h| and the smallest multiplier.
    """
    T, N, d = trajectory.shape
    gradient = np.zeros_like(trajectory)
    steps = np.diff(trajectory, axis=0)
    gradient[:-1] -= 2.0 * w_smooth * steps
    gradient[1:] += 2.0 * w_smooth * steps
    gradient[1:-1, 1:-1] += 2.0 * w_guide * (trajectory[1:-1, 1:-1] - guide[1:-1, 1:-1])
    lam = np.asarray(multipliers).reshape(T - 2, N - 1)
    e = np.diff(trajectory[1:-1], axis=1)
    interior = gradient[1:-1]
    interior[:, 1:] += lam[..., None] * e
    interior[:, :-1] -= lam[..., None] * e
    lengths = np.linalg.norm(e, axis=2)
    h = 0.5 * (lengths ** 2 - segment_length ** 2)
    return (float(np.abs(interior).max()), float((lengths - segment_length).max()),
            float(np.abs(lam * h).max()), float(lam.min()))


def active_instance(rng, trial):
    """Return (start, target, guide, w_guide) whose optimum has binding interior cones."""
    n, t = int(rng.integers(5, 16)), int(rng.integers(4, 14))
    dimension = 3 if trial % 4 == 3 else 2
    start, target = random_shape(rng, n, 0.05), random_shape(rng, n, 0.05)
    if dimension == 3:
        start = np.column_stack([start, rng.normal(0.0, 0.01) + np.zeros(n)])
        target = np.column_stack([target, rng.normal(0.0, 0.01) + np.zeros(n)])
    guide = (guides.angle if trial % 2 else guides.linear)(start, target, t)
    # A guide longer than the cable (10-50 %) pulls the interior segments against their cones.
    guide = guide.mean(axis=1, keepdims=True) + rng.uniform(1.1, 1.5) * (
        guide - guide.mean(axis=1, keepdims=True))
    return start, target, guide, float(rng.choice([1.0, 10.0, 100.0]))


@pytest.mark.parametrize('path', PATHS)
def test_answers_with_binding_cones_meet_the_kkt_conditions_and_beat_ecos(path):
    rng = np.random.default_rng(9)
    binding = 0
    for trial in range(12):
        start, target, guide, w_guide = active_instance(rng, trial)
        result = core.plan(start, target, len(guide), guide=guide, w_guide=w_guide, path=path)
        assert result.success, (trial, result.reason)
        l0, L = result.segment_length, result.cable_length
        p = result.trajectory
        value = objective(p, guide, 1.0, w_guide)
        assert 0.0 <= result.gap <= RELATIVE_GAP * value
        stationarity, excess, complementarity, least = kkt_residuals(
            p, guide, 1.0, w_guide, l0, result.multipliers)
        # What the certificate implies (docs/testing.md): its gap bounds 1/2 r' H_lam^-1 r
        # for the Lagrangian's gradient r, hence |r|^2 <= 2 gap lambda_max(H_lam), and
        # lambda_max(H_lam) <= 8 w1 + 2 w2 + 4 max lam (Gershgorin); the gap also bounds
        # sum lam_j (l0^2 - |e_j|^2) / 2, and a feasible answer exceeds no cone by more than
        # FEASIBILITY l0.
        # A closed form's gap is 0 (exact arithmetic): its rounding, delta per coordinate,
        # leaves a gradient of at most lambda_max |delta|.
        lam_max = result.multipliers.max()
        largest = 8.0 + 2.0 * w_guide + 4.0 * lam_max
        rounding = largest * np.sqrt(p.size) * closed_form_error(
            len(p), 1.0, w_guide, np.abs(p).max())
        assert stationarity <= np.sqrt(2.0 * result.gap * largest) + rounding, trial
        assert excess <= FEASIBILITY * l0 and least >= 0.0, trial
        assert complementarity <= result.gap + FEASIBILITY * lam_max * l0 ** 2, trial
        binding += int(np.sum(result.multipliers > 0.0))
        # ECOS, on the problem as the paper writes it: no better than the certified answer.
        ecos = reference_scope(start, target, guide, 1.0, w_guide, l0, solver='ECOS')
        assert ecos is not None, trial
        assert value <= objective(ecos, guide, 1.0, w_guide) * (1.0 + 1e-7), trial
        np.testing.assert_allclose(p, ecos, rtol=0, atol=1e-4 * L)
    assert binding >= 24


def dense_newton_matrix(N, T, d, w_smooth, w_guide, alpha, beta, e):
    """Return H + sum_j C_j' (alpha_j I + beta_j e_j e_j') C_j, written out entry by entry."""
    n = T - 2
    size = n * N * d
    index = lambda t, i, k: (t * N + i) * d + k           # noqa: E731 (step by step)
    K = np.zeros((size, size))
    for i in range(N):
        guided = w_guide if 0 < i < N - 1 else 0.0
        for t in range(n):
            for k in range(d):
                a = index(t, i, k)
                K[a, a] += 2.0 * (2.0 * w_smooth + guided)
                if t + 1 < n:
                    K[a, index(t + 1, i, k)] = K[index(t + 1, i, k), a] = -2.0 * w_smooth
    for t in range(n):
        for i in range(N - 1):
            j = t * (N - 1) + i
            block = alpha[j] * np.eye(d) + beta[j] * np.outer(e[j], e[j])
            C = np.zeros((d, size))
            for k in range(d):
                C[k, index(t, i + 1, k)], C[k, index(t, i, k)] = 1.0, -1.0
            K += C.T @ block @ C
    return K


# Node by node (T - 2 < N), step by step (T - 2 > N), and the smallest problem.
@pytest.mark.parametrize('dims', ((6, 7, 2), (5, 6, 3), (4, 9, 2), (3, 8, 3), (3, 3, 2)))
def test_the_banded_newton_matrix_solves_as_the_matrix_written_out(dims):
    N, T, d = dims
    rng = np.random.default_rng(N)
    system = core.ScopeProblem(N, T, d, 1.5, 7.0).system
    cones = (T - 2) * (N - 1)
    alpha, beta = rng.uniform(0.0, 5.0, cones), rng.uniform(0.0, 1e3, cones)
    e = rng.normal(size=(cones, d))
    rhs = rng.normal(size=(T - 2) * N * d)

    def assert_solves(K, solved, rhs):
        # Both solves are backward stable: each within solve_error(K) of the exact answer.
        expected = np.linalg.solve(K, rhs)
        bound = 2.0 * solve_error(K) * np.linalg.norm(expected)
        assert np.abs(solved - expected).max() <= bound
    K = dense_newton_matrix(N, T, d, 1.5, 7.0, alpha, beta, e)
    assert_solves(K, system.factor(alpha, beta, e).solve(rhs), rhs)
    # The Lagrangian's Hessian alone (the certificate's): beta = 0.
    assert_solves(dense_newton_matrix(N, T, d, 1.5, 7.0, alpha, 0 * beta, e),
                  system.factor(alpha).solve(rhs), rhs)
    # On some nodes alone: the written-out matrix's rows and columns of those nodes.
    nodes = np.ones(N, dtype=bool)
    nodes[1] = False
    restriction = system.restricted(nodes)
    part, x_index, cone_index = restriction.part, restriction.x_index, restriction.cone_index
    inside = np.zeros(cones, dtype=bool)
    inside[cone_index] = True
    K = dense_newton_matrix(N, T, d, 1.5, 7.0, np.where(inside, alpha, 0.0),
                            np.where(inside, beta, 0.0), e)[np.ix_(x_index, x_index)]
    assert_solves(K, part.factor(alpha[cone_index], beta[cone_index], e[cone_index]).solve(
        rhs[x_index]), rhs[x_index])


def test_the_certificate_bounds_the_distance_of_a_perturbed_answer_from_the_optimum():
    # f(x) - f* >= 0 is known for x off the optimum; the gap must be at least that.
    from scope_ros.core.certificate import certificate
    from scope_ros.core.instance import make_instance
    start, target, guide = BASE
    T, N, d = guide.shape
    problem = core.ScopeProblem(N, T, d, 1.0, 10.0)
    best = problem.solve(start, target, guide, path='interior')
    assert best.success and np.any(best.multipliers > 0.0)
    instance = make_instance(problem.dims, start, target, guide)
    system = problem.system
    q, constant = system.linear_term(instance), system.constant(instance)
    optimum = best.trajectory[1:-1].ravel()
    cone_free = problem.path('closed_form').minimiser(instance)[1:-1].ravel()
    rng = np.random.default_rng(3)
    for size in (1e-8, 1e-6, 1e-4):
        # Shrunk towards each shape's centroid: still feasible, no longer optimal.
        noise = rng.uniform(-1.0, 1.0, size=(T - 2, N, d)) * size * best.segment_length
        shapes_ = best.trajectory[1:-1] + noise
        centre = shapes_.mean(axis=1, keepdims=True)
        x = (centre + (1.0 - 4.0 * size) * (shapes_ - centre)).ravel()
        found = certificate(system, x, q, constant, best.multipliers,
                            instance.segment_length, cone_free)
        rise = system.objective(x, q, constant) - system.objective(optimum, q, constant)
        assert found.excess <= 0.0 and rise > 0.0
        # The rise is a difference of two objectives: rounding at 1e-12 of them.
        assert found.gap >= rise - 1e-12 * found.objective, size


def base_instance():
    """Return I -> S with its angle guide stretched: its optimum has binding interior cones."""
    start, target = tasks.task('I->S', 10)
    guide = guides.angle(start, target, 8)
    guide = guide.mean(axis=1, keepdims=True) + 1.3 * (guide - guide.mean(axis=1, keepdims=True))
    return start, target, guide


BASE = base_instance()


@pytest.mark.parametrize('path', PATHS)
@settings(max_examples=20, deadline=None, derandomize=True)
@given(offset=st.tuples(*[st.floats(-1e4, 1e4)] * 2),
       length=st.floats(1e-3, 10.0))
def test_position_and_scale_do_not_change_the_answer(path, offset, length):
    start, target, guide = BASE
    scale = length / shapes.length(start)
    reference = core.plan(start, target, len(guide), guide=guide, w_guide=10.0)
    assert reference.success and np.any(reference.multipliers > 0.0)
    moved = core.plan(start * scale + offset, target * scale + offset, len(guide),
                      guide=guide * scale + offset, w_guide=10.0, path=path)
    assert moved.success, moved.reason
    expected = reference.trajectory * scale + np.asarray(offset)
    # Both certified: each within its gap's radius of the optimum (the reference's scaled).
    tolerance = max(certified_radius(reference) * scale + certified_radius(moved),
                    POSITION_FLOOR * moved.cable_length)
    assert np.abs(moved.trajectory - expected).max() <= tolerance
    # The objective is quadratic in positions: it and its gap scale as the length squared.
    assert moved.gap <= 1e-9 * objective(moved.trajectory, guide * scale + offset, 1.0, 10.0)


def test_a_warm_started_answer_equals_the_cold_one():
    start, target, guide = BASE
    first = core.plan(start, target, len(guide), guide=guide, w_guide=10.0)
    moved = target + np.array([0.002, 0.0])                 # the next target, 2 mm away
    guide2 = guide + np.linspace(0.0, 1.0, len(guide))[:, None, None] * [0.002, 0.0]
    cold = core.plan(start, moved, len(guide), guide=guide2, w_guide=10.0)
    warm = core.plan(start, moved, len(guide), guide=guide2, w_guide=10.0, warm_start=first)
    assert cold.success and warm.success and warm.solve_path == 'active_set'
    assert_same_optimum(warm, cold, guide2, 1.0, 10.0)


def warm_and_forgotten(monkeypatch, kind, N, T):
    """
    Return the warm plans 2 mm on with and without the previous plan's factor kept.

    Returns ``((kept, forgotten), factorisations of each)``; the factorisations are counted
    by wrapping the real band Cholesky.
    """
    from scope_ros.core import banded
    from scope_ros.tools.bench.active_cones import instance
    start, target, guide = instance(kind, N, T)
    start2, target2, guide2 = instance(kind, N, T, 0.002)
    planner = core.Planner()
    factorised = []
    real = banded.BandedCone.factor
    monkeypatch.setattr(banded.BandedCone, 'factor',
                        lambda self, *args: factorised.append(1) or real(self, *args))
    plans, counts = [], []
    for forget, informed in ((False, True), (True, True), (True, False)):
        first = planner.plan(start, target, T, guide=guide, w_guide=10.0)
        if forget:
            planner.problem(N, T, 2, 1.0, 10.0).forget()
        if not informed:
            # The same active set without the multipliers' values.
            first = dataclasses.replace(first, multipliers=np.where(
                first.multipliers > 0.0, np.finfo(float).tiny, 0.0))
        factorised.clear()
        plans.append(planner.plan(start2, target2, T, guide=guide2, w_guide=10.0,
                                  warm_start=first))
        counts.append(len(factorised))
    kept, forgotten, _ = plans
    assert kept.success and forgotten.success and kept.solve_path == 'active_set'
    assert_same_optimum(kept, forgotten, guide2, 1.0, 10.0)
    return plans, counts


@pytest.mark.parametrize('kind, N, T', [
    # A cable pulled taut: nearly every cone binds, and stays binding 2 mm on.
    ('stretched', 30, 20),
    # Some bind: the previous plan's last factor is on the nodes its polish started with,
    # more than its answer's binding cones touch.
    ('longer middle', 20, 20)])
def test_a_warm_start_steps_on_the_previous_plans_newton_factor(monkeypatch, kind, N, T):
    _, counts = warm_and_forgotten(monkeypatch, kind, N, T)
    # The previous plan's factor is Newton's matrix at the warm start, up to that plan's last
    # few chord steps: it spares at least the first factorisation.
    assert counts[0] < counts[1]
    # Its multipliers make the first matrix Newton's: without them it takes more.
    assert counts[1] < counts[2]


def test_chord_steps_on_a_kept_factor_go_on_through_a_stalled_step():
    # A chord step on a kept factor may stall (a threefold cut, on the taut cable's nearly
    # dependent cones) and the next drop the residual a thousandfold: the factor is judged
    # over three steps, so the stall alone does not renew it.
    from scope_ros.core.newton import chord_expired
    assert not chord_expired([1e-4], 3e-5)                  # stalled, kept
    assert not chord_expired([1e-4, 3e-5], 2e-8)            # and it pays off
    # Three steps that do not cut it a hundredfold, or a step that diverges, renew it.
    assert chord_expired([1e-4, 5e-5, 3e-5], 2e-6)
    assert not chord_expired([1e-4, 5e-5, 3e-5], 5e-7)
    assert chord_expired([1e-4, 1e-6], 2e-5)
    # Near rounding level nothing is renewed: a new factor has nothing left to gain.
    assert not chord_expired([1e-4, 9e-11], 9e-11)
    assert not chord_expired([1e-4, 1e-12], 9e-11)           # not a divergence there
    assert not chord_expired([6e-11, 5e-11, 4e-11], 3e-11)   # nor a stall


@pytest.mark.parametrize('offset', (0.0, 100.0, 1e4))
def test_the_minimal_reproduction_gives_the_optimum(offset):
    w1, w2, T, l0 = 0.01, 10.0, 4, 0.005
    start = np.array([[0, 0], [0.005, 0], [0.01, 0]], float)
    target = start + [0, 0.004]
    guide = np.linspace(0, 1, T)[:, None, None] * (target - start) + start
    guide[1:-1, 1] += [0, 0.003]
    o = np.array([offset, offset])
    result = core.plan(start + o, target + o, T, guide=guide + o, segment_length=l0,
                       w_smooth=w1, w_guide=w2)
    assert result.success
    value = objective(result.trajectory - o, guide, w1, w2)
    # ECOS on the problem as written, at the origin: its objective is within its absolute
    # and relative tolerances (1e-12, 1e-10) of the optimum, ours within our gap.
    ecos = reference_scope(start, target, guide, w1, w2, l0, solver='ECOS')
    assert value == pytest.approx(objective(ecos, guide, w1, w2),
                                  rel=0, abs=result.gap + 1e-12 + 1e-10 * value)


def test_the_inextensible_refinement_returns_a_status_where_it_used_to_raise():
    start, _ = tasks.task('I->S')
    reversed_target = start[::-1].copy()      # the linear guide collapses to a point at T / 2
    result = core.plan_inextensible(start, reversed_target, 21)
    assert result.status is not None and result.reason
    if result.success:
        rest = result.cable_length / (len(start) - 1)
        assert np.abs(shapes.segment_lengths(result.trajectory) - rest).max() <= 1e-4
    far = core.plan_inextensible(start + 1e9, tasks.task('I->S')[1] + 1e9, 20)
    assert far.reason


def test_the_inextensible_refinement_does_not_run_away_where_it_used_to_diverge():
    # A reversal with the angle guide at T = 21: the plain iteration went from 3.6e-4 m at
    # iteration 10 to 7.5e-2 m. With the line search every iterate's squared length errors
    # are below the worst of the ten before it, hence below SCOPE's plan's.
    from scope_ros.core import inextensible
    start, _ = tasks.task('I->S')
    target = start[::-1].copy()
    guide = guides.angle(start, target, 21)
    first = core.plan(start, target, 21, guide=guide)
    rest = shapes.length(start) / (len(start) - 1)
    problem = inextensible.InextensibleProblem((len(start), 21, 2), 1.0, 0.1)

    def squared_errors(trajectory):
        return float(np.sum((shapes.segment_lengths(trajectory[1:-1]) - rest) ** 2))
    initial = squared_errors(first.trajectory)
    for iterations in (10, 30, 60):
        refined = problem.refine(first.trajectory, guide, rest, max_iterations=iterations)
        assert squared_errors(refined.trajectory) < initial, iterations
    # The line search's own rule, iterate by iterate (the refinement is deterministic: the
    # k-th iterate is the answer with max_iterations=k): below the worst of the ten before.
    errors = [initial]
    for k in range(1, inextensible.MAX_ITERATIONS + 1):
        refined = problem.refine(first.trajectory, guide, rest, max_iterations=k)
        if refined.iterations < k:
            break
        errors.append(squared_errors(refined.trajectory))
        assert errors[-1] < max(errors[-1 - inextensible.NONMONOTONE:-1]), k


def test_the_inextensible_refinement_honours_its_time_limit():
    start, target = tasks.task('I->S')
    result = core.plan_inextensible(start, target, 20, time_limit=1e-9)
    assert not result.success and result.status is core.Status.TIME_LIMIT, result.reason


def test_a_degenerate_cable_is_refused_with_a_reason():
    start = np.column_stack([np.linspace(0.0, 1e-9, 5), np.zeros(5)])
    with pytest.raises(ValueError, match='degenerate'):
        core.plan(start, start + [0.0, 1e-10], 5)


def test_mixed_2d_and_3d_inputs_are_refused():
    start, target = tasks.task('I->S')
    with pytest.raises(core.ShapeError, match='3 coordinates per point but the target shape 2'):
        core.prepare(np.column_stack([start, np.zeros(len(start))]), target, 20, 0.01)
    with pytest.raises(core.ShapeError, match='2 coordinates per point but the target shape 3'):
        core.prepare(start, np.column_stack([target, np.full(len(target), 5.0)]), 20, 0.01)


def test_an_n_point_input_with_a_near_duplicate_point_is_resampled():
    start, target = tasks.task('I->S')
    squeezed = start.copy()
    squeezed[1] = squeezed[0] + 1e-12 * (squeezed[1] - squeezed[0])
    prepared = core.prepare(squeezed, target, 20, 0.05)
    lengths = shapes.segment_lengths(prepared.start)
    assert lengths.min() > 0.99 * lengths.max()           # evenly spaced: resampled
    np.testing.assert_array_equal(core.prepare(start, target, 20, 0.01).start, start)


def test_an_interior_point_run_whose_late_newton_matrix_breaks_down_is_polished():
    # Taut cable, heavy guide: at its 16th iteration lam / s spans more than the band
    # Cholesky can hold (it used to return 'not converged', and auto went on to Clarabel).
    from scope_ros.tools.bench.active_cones import instance
    N, T = 40, 15
    start, target, guide = instance('stretched', N, T)
    planner = core.Planner()
    interior = planner.plan(start, target, T, guide=guide, w_guide=300.0, path='interior')
    conic = planner.plan(start, target, T, guide=guide, w_guide=300.0, path='conic')
    assert interior.success, interior.reason
    assert_same_optimum(interior, conic, guide, 1.0, 300.0)


def test_a_cold_plan_starts_newton_from_the_plan_with_a_third_of_the_steps():
    # No warm start, many binding cones, T >= 30: the coarse plan's shapes and multipliers,
    # interpolated, start Newton (the interior-point method answered before). At this size
    # the multipliers must be on the fine plan's scale for Newton to settle in time.
    from scope_ros.tools.bench.active_cones import instance
    N, T = 100, 100
    start, target, guide = instance('longer middle', N, T)
    planner = core.Planner()
    cold = planner.plan(start, target, T, guide=guide, w_guide=10.0)
    interior = planner.plan(start, target, T, guide=guide, w_guide=10.0, path='interior')
    assert cold.success and cold.solve_path == 'active_set', cold.reason
    assert int(np.sum(cold.multipliers > 0.0)) > 100
    assert_same_optimum(cold, interior, guide, 1.0, 10.0)


def test_the_coarse_plan_is_resampled_linearly_in_time():
    from scope_ros.core.problem import _resample
    times = np.linspace(0.0, 1.0, 12)
    values = np.stack([1.0 + 2.0 * times, -3.0 * times], axis=1)[:, None, :] * [[1.0], [0.5]]
    fine = np.linspace(0.0, 1.0, 34)
    expected = np.stack([1.0 + 2.0 * fine, -3.0 * fine], axis=1)[:, None, :] * [[1.0], [0.5]]
    # Two products of numbers of order 1 per entry: a few roundings.
    np.testing.assert_allclose(_resample(values, 34), expected, rtol=0,
                               atol=4 * EPS * np.abs(values).max())
    # Values that are not one line: each fine time between its two coarse neighbours
    # (a line's values are the same whichever segment is extended to a time).
    kinked = np.random.default_rng(5).normal(size=(12, 2, 2))
    position = np.linspace(0.0, 11.0, 34)
    between = np.stack([np.interp(position, np.arange(12.0), column)
                        for column in kinked.reshape(12, -1).T], axis=1).reshape(34, 2, 2)
    np.testing.assert_allclose(_resample(kinked, 34), between, rtol=0,
                               atol=4 * EPS * np.abs(kinked).max())


def test_the_coarse_plan_and_the_paths_share_the_plans_time_limit(monkeypatch):
    from scope_ros.core import problem
    from scope_ros.tools.bench.active_cones import instance
    N, T = 100, 100
    start, target, guide = instance('longer middle', N, T)
    limits = []
    real = problem.ScopeProblem.solve

    def spy(self, *args, **options):
        limits.append((self.dims[1], options.get('time_limit')))
        return real(self, *args, **options)
    monkeypatch.setattr(problem.ScopeProblem, 'solve', spy)
    planner = core.Planner()
    assert planner.plan(start, target, T, guide=guide, w_guide=10.0, time_limit=60.0).success
    # 100 steps, then the coarse plans of 34 and 12, each given what is left.
    assert [steps for steps, _ in limits] == [100, 34, 12]
    assert 60.0 == limits[0][1] > limits[1][1] > limits[2][1]
    # Where the time runs out in the coarse plan (its limit cut to 1 ns here), the plan ends
    # there: no fine path starts with a limit of its own (they used to).

    def cut(self, *args, **options):
        if self.dims[1] == 34:
            options['time_limit'] = 1e-9
        return real(self, *args, **options)
    monkeypatch.setattr(problem.ScopeProblem, 'solve', cut)
    fine = []
    for path in ('active_set', 'interior', 'conic'):
        solver = planner.problem(N, T, 2, 1.0, 10.0).path(path)
        monkeypatch.setattr(solver, 'solve', lambda *a, _real=solver.solve, **k: fine.append(1)
                            or _real(*a, **k))
    planner.problem(N, T, 2, 1.0, 10.0).forget()
    late = planner.plan(start, target, T, guide=guide, w_guide=10.0, time_limit=60.0)
    assert late.status is core.Status.TIME_LIMIT and not fine


def test_only_the_problem_in_use_keeps_its_newton_factor():
    # A factor is up to MAX_BAND_BYTES, and the planner caches up to 64 problems.
    from scope_ros.tools.bench.active_cones import instance
    planner = core.Planner()
    for N, T in ((30, 20), (20, 20)):
        start, target, guide = instance('stretched', N, T)
        assert planner.plan(start, target, T, guide=guide, w_guide=10.0).success
    # (Asking for a problem makes it the one in use: the one in use is asked first.)
    assert planner.problem(20, 20, 2, 1.0, 10.0).system.kept is not None
    assert planner.problem(30, 20, 2, 1.0, 10.0).system.kept is None
