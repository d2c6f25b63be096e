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
``C H^-1 C^T``, block-tridiagonal along the cable, factorised once per iteration, or (where
its band would not fit) solved by preconditioned conjugate gradients. A non-monotone line
search on the segments' length errors keeps the iteration from running away
(docs/method.md, section 7).
"""

import dataclasses
import enum
import time
import typing

import numpy as np
import qdldl
from scipy.linalg import lapack, solve_banded
import scipy.sparse as sp

from scope_ros.core.objective import QuadraticForm
from scope_ros.core.operators import along_cable_transpose, path_laplacian

SEGMENT_TOLERANCE = 1e-5
"""Stop when every segment is within this (m) of l_s: a length error of at most N - 1 times it."""

MAX_ITERATIONS = 60
"""Iterations at the most; a refinement that has not converged then is a failure."""

NONMONOTONE = 10
"""A step must bring the squared length errors below the largest of this many last iterates'
(the non-monotone line search)."""

REGULARISATION = 1e-9
"""The multipliers' diagonal in the factorised tension step: -this, which makes its KKT system
quasi-definite (an LDL' exists in any order); refinement on the exact system removes it."""

REFINEMENTS = 2
"""Refinement steps of the tension step's solution on its exact KKT system."""

TENSION_RESIDUAL = 1e-8
"""Largest residual of the tension step's solution, relative to its right-hand side's."""

SLOW = 0.25
"""A step that leaves more than this fraction of the squared length error is slow: from then on
the steps take the segments' tension into their Hessian."""

MAX_HALVINGS = 30
"""Halvings of a step before the refinement stops, not converged (no step improves)."""

BAND_LIMIT = 25_000_000
"""Largest band (entries) of the Schur complement factorised as a band (else conjugate
gradients: 200 MB, where the band would take 2 GB, at N = T = 500)."""

CG_TOLERANCE = 1e-12
"""Conjugate gradients stop at this residual relative to the right-hand side's."""

CG_MAX_ITERATIONS = 5000
"""Conjugate-gradient iterations before a step is a failure (about 200 at N = T = 500)."""


class StepBackend(enum.Enum):
    """How a refinement step's linearised QP is solved (its tension step is always qdldl's)."""

    BAND = 'band'
    """The Schur complement's band, factorised by LAPACK's banded Cholesky."""
    CONJUGATE_GRADIENT = 'conjugate_gradient'
    """Preconditioned conjugate gradients on the Schur complement (no band kept)."""

    @classmethod
    def for_size(cls, num_points, num_steps):
        """Return the band where it fits in BAND_LIMIT entries, else conjugate gradients."""
        n = num_steps - 2
        return cls.BAND if n * (num_points - 1) * 2 * n <= BAND_LIMIT else cls.CONJUGATE_GRADIENT


class BandIndex(typing.NamedTuple):
    """Where the Schur complement's blocks go in LAPACK's upper band storage."""

    rows_diagonal: np.ndarray
    columns_diagonal: np.ndarray
    pick: tuple
    rows_off: np.ndarray
    columns_off: np.ndarray


@dataclasses.dataclass
class Refinement:
    """
    Where the refinement stopped.

    Attributes
    ----------
    trajectory : numpy.ndarray, shape (T, N, d)
        The last iterate, start and target as given.
    iterations : int
        Iterations taken.
    converged : bool
        Whether every segment is within the tolerance of its rest length.

    """

    trajectory: np.ndarray
    iterations: int
    converged: bool


class InextensibleProblem:
    """
    The refinement for one size (N, T, d) and weights, built once and reused between plans.

    Its arguments are :class:`scope_ros.core.objective.QuadraticForm`'s: (N, T, d) and the
    weights, and the :class:`StepBackend` (by default the band where it fits).

    """

    def __init__(self, dims, w_smooth, w_guide, backend=None):
        N, T, d = self.shape = dims
        self.form = QuadraticForm(dims, w_smooth, w_guide)
        self._pattern = self._ldl = None        # the tension step's, built on its first use
        n = T - 2
        self.backend = backend or StepBackend.for_size(N, T)
        self._dense = self.backend is StepBackend.BAND
        # H_i = 2 (w1 Lap + w2_i I): the guided nodes' and the two end nodes', tridiagonal.
        self._tridiagonal = [_tridiagonal(n, w_smooth, weight) for weight in (w_guide, 0.0)]
        if self._dense:
            laplacian = path_laplacian(n)
            guided = np.linalg.inv(2.0 * (w_smooth * laplacian + w_guide * np.eye(n)))
            unguided = np.linalg.inv(2.0 * w_smooth * laplacian)
            self._inverse = np.stack([unguided] + [guided] * (N - 2) + [unguided])  # (N, n, n)
            self._band_index = _schur_band_index(N - 1, n)
        else:
            # The conjugate-gradient step's preconditioner: the diagonal of each H_i^-1.
            self._inverse_diagonal = [np.diag(np.linalg.inv(_dense(band)))
                                      for band in self._tridiagonal]

    def _solve_h(self, v):
        """Return H^-1 v for v of shape (T-2, N, d): one small product per node."""
        return np.einsum('its,sik->tik', self._inverse, v)

    def _step(self, q, unit, rest, deadline=None):
        """
        Solve the linearised QP for directions ``unit`` (T-2, N-1, d); return (x, multipliers).

        x is (T-2, N, d), the multipliers of the length constraints (T-2, N-1). None where the
        deadline passed during the solve (conjugate gradients only).
        """
        N, T, d = self.shape
        minus_f = -q.reshape(T - 2, N, d)
        if not self._dense:
            return self._step_cg(minus_f, unit, rest, deadline)
        y = self._solve_h(minus_f)
        residual = _along(unit, y) - rest                                      # (T-2, N-1)
        inv = self._inverse
        # S[(j,t),(j',t')]: diagonal blocks (H_j^-1 + H_{j+1}^-1) o (u_j u_j'), neighbours
        # -H_{j+1}^-1 o (u_j u_{j+1}'); nothing further along the cable.
        diagonal = (inv[:-1] + inv[1:]) * np.einsum('tjk,sjk->jts', unit, unit)
        off = -inv[1:-1] * np.einsum('tjk,sjk->jts', unit[:, :-1], unit[:, 1:])
        n, segments = T - 2, N - 1
        # Block tridiagonal in segment-major order: a band of 2n - 1 super-diagonals.
        index = self._band_index
        rows_d, cols_d, pick = index.rows_diagonal, index.columns_diagonal, index.pick
        rows_o, cols_o = index.rows_off, index.columns_off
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
        return self._solve_h(minus_f - _along_transpose(unit, lam)), lam

    def _tridiagonal_solve(self, v):
        """Return H^-1 v for v of shape (T-2, N, d) by the tridiagonal H_i (no dense inverse)."""
        n, N, d = v.shape
        guided, unguided = self._tridiagonal
        out = np.empty_like(v)
        out[:, 1:-1] = solve_banded((1, 1), guided, v[:, 1:-1].reshape(n, -1)).reshape(
            n, N - 2, d)
        ends = [0, N - 1]
        out[:, ends] = solve_banded((1, 1), unguided, v[:, ends].reshape(n, -1)).reshape(n, 2, d)
        return out

    def _step_cg(self, minus_f, unit, rest, deadline=None):
        """
        Return the linearised QP's step by preconditioned conjugate gradients on S lambda = b.

        Memory O(N T d) where the Schur band would not fit: S = C H^-1 C' is applied, never
        formed (H^-1 by tridiagonal solves), and preconditioned by its entries at equal steps,
        one tridiagonal system along the cable per step (docs/method.md, section 7).
        """
        n, N, d = minus_f.shape
        y = self._tridiagonal_solve(minus_f)
        b = _along(unit, y) - rest
        guided, unguided = self._inverse_diagonal
        h = np.empty((n, N))
        h[:, 1:-1] = guided[:, None]
        h[:, [0, N - 1]] = unguided[:, None]
        band = np.zeros((3, n, N - 1))
        band[1] = h[:, :-1] + h[:, 1:]
        off = -h[:, 1:-1] * np.einsum('tjk,tjk->tj', unit[:, :-1], unit[:, 1:])
        band[0, :, 1:], band[2, :, :-1] = off, off
        band = band.reshape(3, -1)

        def precondition(r):
            return solve_banded((1, 1), band, r.ravel()).reshape(n, N - 1)

        lam = np.zeros((n, N - 1))
        r = b.copy()
        z = precondition(r)
        p = z.copy()
        rz = float(np.sum(r * z))
        target = CG_TOLERANCE * float(np.sqrt(np.sum(b * b)))
        for _ in range(CG_MAX_ITERATIONS):
            if float(np.sqrt(np.sum(r * r))) <= target:
                return self._tridiagonal_solve(minus_f - _along_transpose(unit, lam)), lam
            if deadline is not None and time.perf_counter() > deadline:
                return None
            s_p = _along(unit, self._tridiagonal_solve(_along_transpose(unit, p)))
            alpha = rz / float(np.sum(p * s_p))
            lam += alpha * p
            r -= alpha * s_p
            z = precondition(r)
            rz, previous = float(np.sum(r * z)), rz
            p = z + (rz / previous) * p
        raise np.linalg.LinAlgError(
            f'conjugate gradients did not solve the linearised length constraints in '
            f'{CG_MAX_ITERATIONS} iterations')

    def refine(self, trajectory, guide, rest_length, tolerance=SEGMENT_TOLERANCE,
               max_iterations=MAX_ITERATIONS, deadline=None):
        """
        Drive every segment of a SCOPE trajectory to ``rest_length``.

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
        Refinement

        """
        start, target = trajectory[0], trajectory[-1]
        q = self.form.linear_term(start, target, guide)
        x = trajectory[1:-1].copy()
        converged = tense = False
        iterations = 0
        worst, merit = _length_error(x, rest_length)
        merits = [merit]
        multipliers = None
        for iterations in range(max_iterations + 1):
            if worst <= tolerance:
                converged = True
                break
            if (iterations == max_iterations or not np.isfinite(merit)
                    or (deadline is not None and time.perf_counter() > deadline)):
                break
            seg = np.diff(x, axis=1)
            lengths = np.linalg.norm(seg, axis=-1)
            unit = seg / np.maximum(lengths, 1e-12)[..., None]
            # Once the plain steps slow down (a step that leaves more than a quarter of the
            # squared length error), the segments' tension enters the step's Hessian: the
            # rate no longer falls as the segments get shorter (docs/method.md, section 7).
            # Only where the band path runs: the KKT system's factor, like the band, grows
            # with N T^2 (at N = T = 500 the sparse LU of this system took 4.4 GB).
            tense = tense or (self._dense and len(merits) > 1
                              and merits[-1] > SLOW * merits[-2])
            solved = None
            if tense and multipliers is not None:
                try:
                    solved = self._tense_step(q, x, unit, lengths, rest_length, multipliers)
                except np.linalg.LinAlgError:
                    solved = None           # this iteration takes the plain step instead
            if solved is None:
                solved = self._step(q, unit, rest_length, deadline)
            if solved is None:
                break
            mapped, multipliers = solved
            direction = mapped - x
            # The line search, non-monotone: the step is halved until the lengths are better
            # than the worst of the last few iterates' (the plain iteration converges, but not
            # monotonically: a monotone search would stall it).
            reference = max(merits[-NONMONOTONE:])
            for _ in range(MAX_HALVINGS + 1):
                trial = _length_error(x + direction, rest_length)
                if trial[1] < reference:
                    break
                direction = 0.5 * direction
            else:
                break                     # no step along it improves: not converged
            x = x + direction
            worst, merit = trial
            merits.append(merit)
        out = np.concatenate([start[None], x, target[None]])
        return Refinement(out, iterations, converged)

    def _tense_step(self, q, x, unit, lengths, rest, multipliers):
        r"""
        Solve the linearised QP with the tension of the segments in its Hessian; (x, multipliers).

        The Lagrangian's Hessian is ``H + sum_j lambda_j D_j' (I - u_j u_j') D_j / |e_j|``;
        the terms of segments in tension (lambda_j > 0) are kept, which keeps the QP convex
        (the compressed segments' would make it a saddle). The term couples neighbouring
        nodes along the cable, so the step is the KKT system of ``x`` and the multipliers,
        sparse and factorised by qdldl (LDL'), instead of the Schur complement of the plain step.
        A system it does not solve (LinAlgError) leaves that iteration to the plain step.
        """
        N, T, d = self.shape
        n = T - 2
        size = n * N * d
        pattern = self._kkt_pattern()
        tension = np.maximum(multipliers, 0.0) / np.maximum(lengths, 1e-12)      # (n, N-1)
        block = (tension[..., None, None]
                 * (np.eye(d) - unit[..., :, None] * unit[..., None, :])).ravel()
        # The blocks at (j, j), (j+1, j+1), (j, j+1), (j+1, j) of each segment, then J and J'.
        u = unit.ravel()
        values = np.concatenate([pattern.h_data, block, block, -block, -block, u, -u, u, -u])
        # The step's right-hand side would be -(q - K x) with K the tension blocks; K x is zero,
        # since each block projects out its own segment's direction (I - u u') e = 0.
        rhs = np.concatenate([-q, np.full(n * (N - 1), rest)])
        # LDL' of the quasi-definite system (the multipliers' zero block made slightly
        # negative), by qdldl with its fill-reducing ordering kept between steps; two steps of
        # refinement on the exact system take the regularisation's error out.
        regularised = pattern.matrix(values, -REGULARISATION)

        def exact_residual(solution):
            residual = rhs - regularised @ solution
            residual[size:] -= REGULARISATION * solution[size:]
            return residual

        if self._ldl is None:
            self._ldl = qdldl.Solver(regularised)
        else:
            self._ldl.update(regularised)
        solution = self._ldl.solve(rhs)
        for _ in range(REFINEMENTS):
            solution = solution + self._ldl.solve(exact_residual(solution))
        # qdldl does not report a failed factorisation: the residual on the exact system does.
        residual = np.linalg.norm(exact_residual(solution))
        if not residual <= TENSION_RESIDUAL * max(np.linalg.norm(rhs), 1.0):
            raise np.linalg.LinAlgError(f'the tension step did not solve its system '
                                        f'(residual {residual:.1e})')
        return solution[:size].reshape(n, N, d), solution[size:].reshape(n, N - 1)

    def _kkt_pattern(self):
        """Return the sparsity of the tension step's KKT system (built once per size)."""
        if self._pattern is None:
            self._pattern = _KKTPattern.of(self.shape, self.form.H)
        return self._pattern


@dataclasses.dataclass(frozen=True)
class _KKTPattern:
    """
    The tension step's KKT matrix as CSC, its pattern built once.

    Where each of its entries (H, the tension blocks, J, J', the multipliers' diagonal) is
    summed, so that each step only fills in values.
    """

    slot: np.ndarray
    """For each entry, its place in the CSC data (entries on one place are summed)."""
    indices: np.ndarray
    indptr: np.ndarray
    h_data: np.ndarray
    size: int
    variables: int

    @classmethod
    def of(cls, dims, hessian):
        """Build the pattern for (N, T, d) and SCOPE's Hessian H over the interior steps."""
        N, T, d = dims
        n = T - 2
        variables = n * N * d
        size = variables + n * (N - 1)
        h = hessian.tocoo()
        t, j, a, b = np.meshgrid(np.arange(n), np.arange(N - 1), np.arange(d), np.arange(d),
                                 indexing='ij')

        def index(node, k):
            return ((t * N + node) * d + k).ravel()

        tj, jj, kk = np.meshgrid(np.arange(n), np.arange(N - 1), np.arange(d), indexing='ij')
        constraint = variables + (tj * (N - 1) + jj).ravel()
        second = ((tj * N + jj + 1) * d + kk).ravel()
        first = ((tj * N + jj) * d + kk).ravel()
        diagonal = np.arange(variables, size)
        rows = np.concatenate([h.row, index(j, a), index(j + 1, a), index(j, a),
                               index(j + 1, a), constraint, constraint, second, first,
                               diagonal])
        cols = np.concatenate([h.col, index(j, b), index(j + 1, b), index(j + 1, b),
                               index(j, b), second, first, constraint, constraint, diagonal])
        places, slot = np.unique(cols.astype(np.int64) * size + rows, return_inverse=True)
        indptr = np.searchsorted(places // size, np.arange(size + 1)).astype(np.int64)
        return cls(slot.ravel(), (places % size).astype(np.int64), indptr, h.data, size,
                   variables)

    def matrix(self, values, diagonal):
        """Return the matrix of the entries' values and the multipliers' diagonal entry."""
        data = np.bincount(self.slot, np.concatenate(
            [values, np.full(self.size - self.variables, diagonal)]), len(self.indices))
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.size, self.size))


def _along(unit, x):
    """Return C x: each segment of x (T-2, N, d) along its direction u, (T-2, N-1)."""
    return np.einsum('tjk,tjk->tj', unit, np.diff(x, axis=1))


def _along_transpose(unit, lam):
    """Return C' lambda, (T-2, N, d): -u lambda at each segment's first node, +u at its second."""
    return along_cable_transpose(unit * lam[..., None])


def _tridiagonal(n, w_smooth, w_guide):
    """Return 2 (w1 Lap + w2 I) of size n in solve_banded's (1, 1) storage."""
    band = np.zeros((3, n))
    band[0, 1:] = band[2, :-1] = -2.0 * w_smooth
    band[1] = 2.0 * (2.0 * w_smooth + w_guide)
    return band


def _dense(band):
    """Return the dense matrix of a (1, 1) band."""
    return np.diag(band[1]) + np.diag(band[0, 1:], 1) + np.diag(band[2, :-1], -1)


def _length_error(x, rest_length):
    """Return (largest |e| - l_s, sum of (|e| - l_s)^2) over the interior segments of x."""
    error = np.linalg.norm(np.diff(x, axis=1), axis=-1) - rest_length
    return float(np.abs(error).max()), float(np.sum(error * error))


def _schur_band_index(segments, n):
    """
    Return the :class:`BandIndex`: where the Schur complement's blocks go in the band.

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
    return BandIndex(rows_d, cols_d, (upper_t, upper_s), rows_o, cols_o)
