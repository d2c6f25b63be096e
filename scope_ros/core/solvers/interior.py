"""
The ``interior`` path: a primal-dual interior-point method on SCOPE's banded Newton system.

SCOPE's cones |e_j| <= l0 are the smooth convex constraints h_j(x) = (|e_j|^2 - l0^2) / 2 <= 0.
With slacks s = -h(x) > 0 and multipliers lam > 0 the method follows the central path
lam_j s_j = mu down to mu ~ 0 (Mehrotra's predictor-corrector: one factorisation, two
solves an iteration). Its Newton system, with ds and dlam eliminated, is

    (H + sum_j C_j' (lam_j I + lam_j / s_j e_j e_j') C_j) dx = -r_d + J' S^-1 (r_c - Lam r_p)

the banded SPD matrix of :mod:`scope_ros.core.banded`: no conic reformulation, no extra rows
per cone, a band Cholesky whose layout is fixed per (N, T, d) (docs/method.md, section 14).
It stops at a moderate accuracy; the dispatcher's Newton polish on the cones that bind takes
the answer to the KKT point and certifies it, as for Clarabel's answers.
"""

import time

import numpy as np

from scope_ros.core import banded
from scope_ros.core.result import Status
from scope_ros.core.solvers.base import PathOutcome, SolvePath

TOLERANCE = 1e-8
"""Relative residuals and complementarity at which the method hands over to the polish."""

MAX_ITERATIONS = 80
"""Interior-point iterations before it gives up (the conic path takes over)."""

TO_BOUNDARY = 0.99
"""Fraction of the step to the boundary of s > 0, lam > 0 that is taken."""

SHRINK = 0.95
"""The start: the linear interpolation of start and target, each shape shrunk about its
centroid by this factor, so that every segment is at most SHRINK l0 (strictly feasible)."""


class Interior(SolvePath):
    """
    The interior-point path over a problem's :class:`scope_ros.core.kkt.KKTSystem`.

    Its argument is the :class:`~scope_ros.core.problem.ScopeProblem` (its KKT system: the
    banded factorisation and operators).
    """

    name = 'interior'

    def __init__(self, problem):
        self.system = problem.system

    def solve(self, instance, start):
        """
        Return the path's answer (trajectory and multipliers) as a :class:`PathOutcome`.

        Of ``start`` only the options are used: the method starts strictly feasible.
        """
        system = self.system
        N, T, d = system.dims
        if system.band_bytes > banded.MAX_BAND_BYTES:
            return PathOutcome(None, Status.NOT_CERTIFIED, (
                f'the banded Newton matrix would take {system.band_bytes / 2 ** 20:.0f} MiB '
                f'(more than {banded.MAX_BAND_BYTES / 2 ** 20:.0f}): left to Clarabel'))
        deadline = start.deadline
        q = system.linear_term(instance)
        l0 = instance.segment_length
        l0_squared = l0 * l0
        x = _start(instance, T)
        e = system.segments(x)
        s = 0.5 * (l0_squared - np.sum(e * e, axis=1))
        # Multipliers balanced against the slacks at a complementarity of the objective's
        # scale per cone.
        mu = max(system.h_scale * l0_squared, np.finfo(float).tiny)
        lam = mu / s
        scale = 1.0 + np.abs(q).max()
        for iteration in range(MAX_ITERATIONS):
            if deadline is not None and time.perf_counter() > deadline:
                return PathOutcome.time_up()
            r_d = system.gradient(x, q, lam)
            r_p = 0.5 * (np.sum(e * e, axis=1) - l0_squared) + s
            mu = float(lam @ s) / len(s)
            dual_scale = scale + (system.h_scale + 2.0 * lam.max()) * np.abs(x).max()
            if (np.abs(r_d).max() <= TOLERANCE * dual_scale
                    and np.abs(r_p).max() <= TOLERANCE * l0_squared
                    # lam is in the Hessian's units (it weighs C_j'C_j beside H).
                    and mu <= TOLERANCE * l0_squared * (system.h_scale + lam.max())):
                return PathOutcome(instance.trajectory(x), Status.OPTIMAL, 'optimal',
                                   multipliers=lam)
            factor = system.factor(lam, lam / s, e)
            if factor is None:
                reason = ('the interior-point Newton matrix is not numerically positive '
                          f'definite at iteration {iteration + 1}')
                if iteration == 0:
                    return PathOutcome(None, Status.NOT_CONVERGED, reason)
                # Late on, lam / s spans more than rounding can hold; the iterate is as near
                # the optimum as the method gets it: the dispatcher's polish and certificate
                # judge it (and refuse it if it is not).
                return PathOutcome(instance.trajectory(x), Status.INACCURATE, reason,
                                   multipliers=lam)

            def direction(r_c):
                # dx from the reduced system, then ds and dlam from the eliminated rows.
                weights = ((r_c - lam * r_p) / s)[:, None] * e
                dx = factor.solve(-r_d + system.transpose(weights.ravel()))
                j_dx = np.sum(e * system.segments(dx), axis=1)
                ds = -r_p - j_dx
                return dx, ds, (-r_c - lam * ds) / s

            dx, ds, dlam = direction(lam * s)
            alpha = _to_boundary(s, ds, lam, dlam, 1.0)
            mu_affine = float((s + alpha * ds) @ (lam + alpha * dlam)) / len(s)
            sigma = (mu_affine / mu) ** 3
            dx, ds, dlam = direction(lam * s + ds * dlam - sigma * mu)
            alpha = _to_boundary(s, ds, lam, dlam, TO_BOUNDARY)
            if not (np.all(np.isfinite(dx)) and np.all(np.isfinite(dlam))):
                break
            x = x + alpha * dx
            s = s + alpha * ds
            lam = lam + alpha * dlam
            e = system.segments(x)
        # Not a limit the caller set: auto goes on to Clarabel.
        return PathOutcome(None, Status.NOT_CONVERGED,
                           f'the interior-point method did not converge in {iteration + 1} '
                           'iterations')


def _to_boundary(s, ds, lam, dlam, fraction):
    """Return the largest step <= 1 that keeps s and lam positive, times ``fraction``."""
    ratios = np.concatenate([-s[ds < 0.0] / ds[ds < 0.0], -lam[dlam < 0.0] / dlam[dlam < 0.0]])
    return min(1.0, fraction * ratios.min(initial=np.inf))


def _start(instance, T):
    """Return a strictly feasible x: the interpolation of start and target, shrunk."""
    weights = np.linspace(0.0, 1.0, T)[1:T - 1, None, None]
    shapes = (1.0 - weights) * instance.start[None] + weights * instance.target[None]
    centre = shapes.mean(axis=1, keepdims=True)
    # |(1 - w) a + w b| <= l0 for segments a, b of start and target (both within l0).
    return (centre + SHRINK * (shapes - centre)).ravel()
