"""
Tolerances from what the algorithms guarantee, not from what one machine printed.

Every bound here is derived (docs/testing.md, "Tolerances"): a certificate's duality gap and
the objective's strong convexity for certified answers, a solver's stopping rule for the
answers it stops on, the condition number for a direct solve, the smallest stiffness for an
equilibrium found to a force tolerance.
"""

import numpy as np
from reference import objective

EPS = np.finfo(float).eps

RELATIVE_GAP = 1e-9
"""The package's promise for every certified answer: objective - optimum <= this x objective."""

POSITION_FLOOR = 1e-8
"""Certified answers are never compared tighter than this x L (rounding of the frame's
arithmetic at offsets up to 1e4 L, and cones up to 1e-9 l0 beyond their bound)."""

CLARABEL_GAP = 1e-10
"""The Clarabel tolerances the references use (tol_gap_abs = tol_gap_rel = tol_feas)."""


def strong_convexity(num_steps, w_smooth=1.0):
    """
    Return mu, the smallest eigenvalue of SCOPE's Hessian over the interior steps.

    An end node carries no guide term: its Hessian is 2 w1 times the path Laplacian of T - 2
    points, whose smallest eigenvalue is 2 - 2 cos(pi / (T - 1)); a guided node's is larger.
    """
    return 2.0 * w_smooth * (2.0 - 2.0 * np.cos(np.pi / (num_steps - 1)))


def gap_radius(gap, num_steps, w_smooth=1.0):
    """
    Return how far (m, Euclidean over all coordinates) an answer with this gap is from the optimum.

    A mu-strongly convex objective over a convex set rises at least mu / 2 |x - x*|^2 above its
    optimum: f(x) - f* <= gap gives |x - x*| <= sqrt(2 gap / mu).
    """
    return float(np.sqrt(2.0 * max(gap, 0.0) / strong_convexity(num_steps, w_smooth)))


def certified_radius(result, w_smooth=1.0):
    """Return :func:`gap_radius` of a certified PlanResult (its own reported gap)."""
    assert result.success and np.isfinite(result.gap), result.reason
    return gap_radius(result.gap, len(result.trajectory), w_smooth)


def assert_same_optimum(first, second, guide, w_smooth=1.0, w_guide=0.1):
    """
    Assert that two certified plans are the same optimum, within what their certificates give.

    By objective: each is within its gap (<= 1e-9 of itself) above the optimum. By position:
    each is within its :func:`certified_radius` of the optimum, and never closer than
    POSITION_FLOOR x L is asked.
    """
    values = [objective(r.trajectory, guide, w_smooth, w_guide) for r in (first, second)]
    assert abs(values[0] - values[1]) <= RELATIVE_GAP * max(values), values
    for r, value in zip((first, second), values):
        assert 0.0 <= r.gap <= RELATIVE_GAP * value, (r.gap, value)
    tolerance = max(certified_radius(first, w_smooth) + certified_radius(second, w_smooth),
                    POSITION_FLOOR * first.cable_length)
    distance = float(np.abs(first.trajectory - second.trajectory).max())
    assert distance <= tolerance, (distance, tolerance)
    return distance, tolerance


def clarabel_radius(trajectory, guide, w_smooth=1.0, w_guide=0.1):
    """
    Return how far an answer Clarabel stopped on (at CLARABEL_GAP) may be from the optimum.

    Clarabel stops when its duality gap is below tol_gap_abs or tol_gap_rel x |objective|:
    the larger of the two bounds its answer's rise, hence (strong convexity) its distance.
    """
    value = objective(trajectory, guide, w_smooth, w_guide)
    return gap_radius(CLARABEL_GAP * max(1.0, value), len(trajectory), w_smooth)


def solve_error(matrix):
    """
    Return the relative error a backward-stable direct solve with ``matrix`` may have.

    First order: cond(K) x (3 n + 1) x eps (Cholesky and LU with partial pivoting alike).
    """
    return float(np.linalg.cond(matrix) * (3 * len(matrix) + 1) * EPS)


def closed_form_error(num_steps, w_smooth, w_guide, scale):
    """
    Return the rounding (m) of SCOPE's closed form: a node's data times the inverse of A.

    A = w1 Lap + w2 I (the end nodes: w2 = 0) is inverted once and applied as a product of
    T terms: the inverse's relative error (:func:`solve_error`) plus the product's T eps, times
    the data's scale (m).
    """
    n = num_steps - 2
    laplacian = 2.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    worst = max(solve_error(w_smooth * laplacian + w * np.eye(n)) for w in (w_guide, 0.0))
    return (worst + num_steps * EPS) * scale
