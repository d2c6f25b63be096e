"""
SCOPE where its cones bind (``benchmark --active-cones``): our solver beside Clarabel and cvxpy.

Two kinds of instance on I -> S, as the solver issue measured them: the angle guide stretched
by 10 % about each shape's centroid (nearly every interior cone binds), and a guide 10 % longer
than the cable over the middle third of its nodes (some bind). At N = T = 20, 100 x 100 and
200 x 100, each plan is timed cold (no previous plan) and warm (the previous plan, for a target
2 mm away, passed as ``warm_start``), beside:

- ``conic``: Clarabel on the same problem (the matrices assembled once), then the package's
  Newton polish and certificate;
- Clarabel alone: the same solve without polish or certificate (what ``conic`` was before);
- plain cvxpy: the problem written per step and built anew, solved by Clarabel at the
  package's tolerances (the benchmark's ``plain_scope``; N = T = 20 and 100 x 100 only: at
  200 x 100 it takes minutes).

Accuracy is the largest node distance from the certified optimum, over the cable's length.
"""

import numpy as np
from scope_ros.core import guides, Planner
from scope_ros.core.instance import Frame, make_instance
from scope_ros.core.solvers import Start
from scope_ros.sim import tasks
from scope_ros.tools.bench.timing import timed_median
from scope_ros.tools.cvxpy_models import plain_scope

SIZES = ((20, 20), (100, 100), (200, 100))
"""(N, T) measured."""

REPEATS = {20: 10, 100: 2, 200: 1}
"""Timed repeats by N (the median is reported)."""


def instance(kind, num_points, num_steps, shift=0.0):
    """Return (start, target, guide) of one kind: 'stretched' or 'longer middle'."""
    start, target = tasks.task('I->S', num_points)
    target = target + np.array([shift, 0.0])
    guide = guides.angle(start, target, num_steps)
    centre = guide.mean(axis=1, keepdims=True)
    if kind == 'stretched':
        return start, target, centre + 1.1 * (guide - centre)
    third = slice(num_points // 3, 2 * num_points // 3)
    middle = guide[:, third].mean(axis=1, keepdims=True)
    guide[:, third] = middle + 1.1 * (guide[:, third] - middle)
    return start, target, guide


def row(kind, num_points, num_steps, w_guide=10.0, plain=True):
    """Measure one kind and size; return a dict of the figures."""
    repeats = REPEATS.get(num_points, 1)
    planner = Planner()
    start, target, guide = instance(kind, num_points, num_steps)
    start2, target2, guide2 = instance(kind, num_points, num_steps, 0.002)
    problem = planner.problem(num_points, num_steps, 2, 1.0, w_guide)
    cold_s, cold = timed_median(lambda: planner.plan(
        start2, target2, num_steps, guide=guide2, w_guide=w_guide), repeats, problem.forget)
    previous = None

    def plan_previous():
        # What a replan sees: the previous plan, just made (and what it left kept).
        nonlocal previous
        problem.forget()
        previous = planner.plan(start, target, num_steps, guide=guide, w_guide=w_guide)
    warm_s, warm = timed_median(lambda: planner.plan(
        start2, target2, num_steps, guide=guide2, w_guide=w_guide, warm_start=previous),
        repeats, plan_previous)
    conic_s, conic = timed_median(lambda: planner.plan(
        start2, target2, num_steps, guide=guide2, w_guide=w_guide, path='conic'), repeats)
    given = make_instance(problem.dims, start2, target2, guide2)
    frame = Frame.of(given)
    local = frame.instance(given)
    raw_s, raw = timed_median(lambda: problem.path('conic').solve(local, Start()), repeats)
    optimum = cold.trajectory
    length = cold.cable_length

    def error(trajectory):
        if trajectory is None:
            return float('nan')
        return float(np.abs(trajectory - optimum).max() / length)
    out = {'kind': kind, 'N': num_points, 'T': num_steps,
           'binding': int(np.sum(cold.multipliers > 0.0)),
           'cones': (num_steps - 2) * (num_points - 1),
           'cold_s': cold_s, 'cold_path': cold.solve_path, 'cold_gap': cold.gap,
           'warm_s': warm_s, 'warm_path': warm.solve_path,
           'warm_error': error(warm.trajectory), 'warm_gap': warm.gap,
           'conic_s': conic_s, 'conic_error': error(conic.trajectory), 'conic_gap': conic.gap,
           'cable_length': length,
           'clarabel_s': raw_s,
           'clarabel_error': error(None if raw.trajectory is None
                                   else frame.from_local(raw.trajectory)),
           'plain_s': float('nan'), 'plain_error': float('nan')}
    if plain:
        plain_s, plain_plan = timed_median(lambda: plain_scope(
            start2, target2, guide2, num_steps, 1.0, w_guide, cold.segment_length), 1)
        out.update(plain_s=plain_s, plain_error=error(plain_plan))
    return out


def run(sizes=SIZES, progress=print):
    """Measure every kind and size; return the rows."""
    rows = []
    for kind in ('stretched', 'longer middle'):
        for num_points, num_steps in sizes:
            progress(f'active cones: {kind}, N={num_points} T={num_steps}')
            rows.append(row(kind, num_points, num_steps, plain=num_points <= 100))
    return rows


def _ms(seconds):
    return 'not run' if not np.isfinite(seconds) else f'{1e3 * seconds:.1f}'


def _err(value):
    return 'not run' if not np.isfinite(value) else f'{value:.1e}'


def markdown(rows):
    """Return the rows as a Markdown table."""
    lines = ['| guide | N x T | cones binding | ours cold (ms, path) | ours warm (ms, path, '
             'error / L) | conic = Clarabel + polish + certificate (ms, error / L) | Clarabel '
             'alone (ms, error / L) | plain cvxpy (ms, error / L) | certified gap (objective '
             'units) |', '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(
            f"| {r['kind']} | {r['N']} x {r['T']} | {r['binding']} of {r['cones']} "
            f"| {_ms(r['cold_s'])} ({r['cold_path']}) "
            f"| {_ms(r['warm_s'])} ({r['warm_path']}, {_err(r['warm_error'])}) "
            f"| {_ms(r['conic_s'])} ({_err(r['conic_error'])}) "
            f"| {_ms(r['clarabel_s'])} ({_err(r['clarabel_error'])}) "
            f"| {_ms(r['plain_s'])} ({_err(r['plain_error'])}) | {r['cold_gap']:.1e} |")
    return '\n'.join(lines) + '\n'
