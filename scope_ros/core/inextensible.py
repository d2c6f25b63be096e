r"""
Inextensible plans: SCOPE, then a short sequence of convex problems that makes every segment l_s.

SCOPE only forbids stretching (``|e| <= l0``), so its plans compress the cable. From the SCOPE
solution, each iteration linearises the segment-length condition ``|e| = l_s`` around the
previous iterate (``|e| >= l_s`` is the concave side the convex-concave procedure linearises;
here the convex side is linearised too, to its tangent plane) and solves

.. math::

    \min_x \; w_1 S(x) + w_2 M(x) \quad \text{s.t.} \quad
    u_{t,i}^\top (p[t, i+1] - p[t, i]) = l_s, \qquad u = e_{prev} / |e_{prev}|

with start and target hard: an equality-constrained convex QP. At a fixed point ``u`` is
parallel to ``e`` and every segment is exactly l_s long (so the cone ``|e| <= l0`` holds too).
The QP's Hessian is SCOPE's, block-diagonal per node and coordinate along time, so its inverse
is formed once per size and weights; the KKT system reduces to the Schur complement
``C H^-1 C^T``, block-tridiagonal along the cable, factorised once per iteration
(docs/method.md, section 7).
"""

import time

import numpy as np
from scipy.linalg import lapack
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from scope_ros.core.conic import QuadraticForm
from scope_ros.core.operators import path_laplacian

SEGMENT_TOLERANCE = 1e-5
"""Stop when every segment is within this (m) of l_s: a length error of at most N - 1 times it."""

MAX_ITERATIONS = 60
"""Iterations at the most; a refinement that has not converged then is a failure."""

BAND_LIMIT = 25_000_000
"""Largest band (entries) of the Schur complement factorised as a band (else the sparse KKT)."""


class InextensibleProblem:
    """
    The refinement for one size (N, T, d) and weights, built once and reused between plans.

    Its arguments are :class:`scope_ros.core.conic.QuadraticForm`'s: (N, T, d) and the weights.

    """

    def __init__(self, dims, w_smooth, w_guide):
        N, T, d = self.shape = dims
        self.form = QuadraticForm(dims, w_smooth, w_guide)
        n = T - 2
        laplacian = path_laplacian(n)
        guided = np.linalg.inv(2.0 * (w_smooth * laplacian + w_guide * np.eye(n)))
        unguided = np.linalg.inv(2.0 * w_smooth * laplacian)
        self._inverse = np.stack([unguided] + [guided] * (N - 2) + [unguided])  # (N, n, n)
        m = n * (N - 1)
        self._dense = m * 2 * n <= BAND_LIMIT
        if self._dense:
            self._band_index = _schur_band_index(N - 1, n)
        else:
            self._hessian = (self.form.P + sp.triu(self.form.P, k=1).T).tocsc()

    def _solve_h(self, v):
        """Return H^-1 v for v of shape (T-2, N, d): one small product per node."""
        return np.einsum('its,sik->tik', self._inverse, v)

    def _step(self, q, unit, rest):
        """Solve the linearised QP for directions ``unit`` (T-2, N-1, d); return x (T-2, N, d)."""
        N, T, d = self.shape
        minus_f = -q.reshape(T - 2, N, d)
        if not self._dense:
            return self._step_sparse(minus_f, unit, rest)
        y = self._solve_h(minus_f)
        residual = np.einsum('tjk,tjk->tj', unit, np.diff(y, axis=1)) - rest   # (T-2, N-1)
        inv = self._inverse
        # S[(j,t),(j',t')]: diagonal blocks (H_j^-1 + H_{j+1}^-1) o (u_j u_j'), neighbours
        # -H_{j+1}^-1 o (u_j u_{j+1}'); nothing further along the cable.
        diagonal = (inv[:-1] + inv[1:]) * np.einsum('tjk,sjk->jts', unit, unit)
        off = -inv[1:-1] * np.einsum('tjk,sjk->jts', unit[:, :-1], unit[:, 1:])
        n, segments = T - 2, N - 1
        # Block tridiagonal in segment-major order: a band of 2n - 1 super-diagonals.
        rows_d, cols_d, pick, rows_o, cols_o = self._band_index
        band = np.zeros((2 * n, segments * n))
        band[rows_d, cols_d] = diagonal[:, pick[0], pick[1]].ravel()
        band[rows_o, cols_o] = off.ravel()
        factor, info = lapack.dpbtrf(band, lower=0)
        if info != 0:
            raise np.linalg.LinAlgError(
                f'the Schur complement is not positive definite (LAPACK info {info}): the '
                'linearised length constraints are degenerate')
        lam, _ = lapack.dpbtrs(factor, residual.T.ravel(), lower=0)
        lam = lam.reshape(segments, n).T
        weighted = unit * lam[..., None]                                        # (T-2, N-1, d)
        c_t_lam = np.zeros((T - 2, N, d))
        c_t_lam[:, :-1] -= weighted
        c_t_lam[:, 1:] += weighted
        return self._solve_h(minus_f - c_t_lam)

    def _step_sparse(self, minus_f, unit, rest):
        N, T, d = self.shape
        m, n = (T - 2) * (N - 1), (T - 2) * N * d
        t, j = np.divmod(np.arange(m), N - 1)
        first = (t * N + j) * d
        columns = np.concatenate([first[:, None] + np.arange(d),
                                  first[:, None] + d + np.arange(d)], axis=1)
        rows = np.repeat(np.arange(m), 2 * d)
        flat_unit = unit.reshape(m, d)
        values = np.concatenate([-flat_unit, flat_unit], axis=1).ravel()
        C = sp.csc_matrix((values, (rows, columns.ravel())), shape=(m, n))
        kkt = sp.bmat([[self._hessian, C.T], [C, None]], format='csc')
        rhs = np.concatenate([minus_f.ravel(), np.full(m, rest)])
        return spla.spsolve(kkt, rhs)[:n].reshape(T - 2, N, d)

    def refine(self, trajectory, guide, rest_length, tolerance=SEGMENT_TOLERANCE,
               max_iterations=MAX_ITERATIONS, deadline=None):
        """
        Drive every segment of a SCOPE trajectory to ``rest_length``; return (trajectory, iters).

        Parameters
        ----------
        trajectory : numpy.ndarray, shape (T, N, d)
            SCOPE's plan: the first iterate, and its hard start and target.
        guide : numpy.ndarray, shape (T, N, d)
            The guide of SCOPE's objective.
        rest_length : float
            l_s (m).
        tolerance : float
            Stop when every segment is within this of ``rest_length`` (m).
        max_iterations : int
            Iterations at the most.
        deadline : float, optional
            ``time.perf_counter()`` value after which it stops, not converged.

        Returns
        -------
        tuple
            ``(trajectory (T, N, d), iterations, converged)``.

        """
        start, target = trajectory[0], trajectory[-1]
        q = self.form.linear_term(start, target, guide)
        x = trajectory[1:-1].copy()
        converged = False
        iterations = 0
        best = np.inf
        for iterations in range(max_iterations + 1):
            seg = np.diff(x, axis=1)
            norm = np.linalg.norm(seg, axis=-1)
            worst = float(np.abs(norm - rest_length).max())
            if worst <= tolerance:
                converged = True
                break
            # Stop at the limits, and when the iterates run away (a step that made the worst
            # segment a thousand times worse than the best yet, or non-finite) rather than go on.
            if (iterations == max_iterations or not np.isfinite(worst) or worst > 1e3 * best
                    or (deadline is not None and time.perf_counter() > deadline)):
                break
            best = min(best, worst)
            unit = seg / np.maximum(norm, 1e-12)[..., None]
            x = self._step(q, unit, rest_length)
        out = np.concatenate([start[None], x, target[None]])
        return out, iterations, converged


def _schur_band_index(segments, n):
    """
    Return where the Schur complement's blocks go in LAPACK's upper band storage.

    Row and column (j, t) is j n + t; block (j, j) is stored on and above the diagonal, block
    (j, j + 1) entirely above it, 2n - 1 super-diagonals in all.
    """
    u = 2 * n - 1
    upper_t, upper_s = np.triu_indices(n)
    j = np.arange(segments)[:, None]
    rows_d = np.broadcast_to(u + upper_t - upper_s, (segments, len(upper_t))).ravel()
    cols_d = (j * n + upper_s).ravel()
    t, s = np.meshgrid(np.arange(n), np.arange(n), indexing='ij')
    k = np.arange(segments - 1)[:, None, None]
    rows_o = np.broadcast_to(u + t - n - s, (segments - 1, n, n)).ravel()
    cols_o = ((k + 1) * n + s).ravel()
    return rows_d, cols_d, (upper_t, upper_s), rows_o, cols_o
