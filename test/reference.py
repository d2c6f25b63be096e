"""
Independent references for SCOPE, written apart from the package's solvers.

``reference_scope`` states the problem directly in cvxpy, one variable per step, as the paper's
Algorithm 1 writes it; ``unconstrained_minimiser`` solves the cone-free problem node by node with
numpy's dense solver. Neither shares code with :mod:`scope_ros.core`.
"""

import warnings

import cvxpy as cp
import numpy as np


def reference_scope(start, target, guide, w_smooth, w_guide, segment_length, solver='CLARABEL'):
    """
    Solve SCOPE as written in the paper; return the trajectory (T, N, d), or None if not optimal.

    The cones of the fixed start and target are checks on data, not constraints: written as
    constraints they leave no strictly feasible point when a segment is exactly l0 long.
    """
    steps = len(guide)
    shape = np.asarray(start).shape
    p = [cp.Variable(shape) for _ in range(steps)]
    constraints = [p[0] == start, p[-1] == target]
    for t in range(1, steps - 1):
        for i in range(shape[0] - 1):
            constraints.append(cp.norm(p[t][i + 1] - p[t][i]) <= segment_length)
    smooth = sum(cp.sum_squares(p[t + 1] - p[t]) for t in range(steps - 1))
    guided = sum(cp.sum_squares(p[t][1:-1] - guide[t][1:-1]) for t in range(1, steps - 1))
    problem = cp.Problem(cp.Minimize(w_smooth * smooth + w_guide * guided), constraints)
    settings = {'CLARABEL': {'tol_gap_abs': 1e-10, 'tol_gap_rel': 1e-10, 'tol_feas': 1e-10},
                'ECOS': {'abstol': 1e-12, 'reltol': 1e-10, 'feastol': 1e-10, 'max_iters': 200}}
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        problem.solve(solver=solver, **settings.get(solver, {}))
    if problem.status != cp.OPTIMAL:
        return None
    return np.array([v.value for v in p])


def unconstrained_minimiser(start, target, guide, w_smooth, w_guide):
    """Solve SCOPE without its cones: per node, a tridiagonal system in t, solved densely."""
    steps, nodes, _ = guide.shape
    out = np.empty_like(guide)
    out[0], out[-1] = start, target
    interior = steps - 2
    laplacian = np.diag(np.full(interior, 2.0)) - np.diag(np.ones(interior - 1), 1) \
        - np.diag(np.ones(interior - 1), -1)
    for i in range(nodes):
        weight = w_guide if 0 < i < nodes - 1 else 0.0
        rhs = weight * guide[1:-1, i].copy()
        rhs[0] += w_smooth * start[i]
        rhs[-1] += w_smooth * target[i]
        out[1:-1, i] = np.linalg.solve(w_smooth * laplacian + weight * np.eye(interior), rhs)
    return out


def objective(trajectory, guide, w_smooth, w_guide):
    """Return SCOPE's objective w1 S + w2 M of a trajectory (T, N, d)."""
    smooth = np.sum(np.diff(trajectory, axis=0) ** 2)
    guided = np.sum((trajectory[1:-1, 1:-1] - guide[1:-1, 1:-1]) ** 2)
    return float(w_smooth * smooth + w_guide * guided)
