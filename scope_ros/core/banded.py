"""
SCOPE's Newton matrices as banded SPD systems: one LAPACK band Cholesky per Newton step.

Every Newton method here (the active-set Newton of :mod:`scope_ros.core.kkt`, the
interior-point method of :mod:`scope_ros.core.interior`, the certificate's x(lam)) solves with

    K = H + sum_j C_j' (alpha_j I + beta_j e_j e_j') C_j

where H is the objective's Hessian, C_j takes x to segment j (node i+1 minus node i at step t)
and e_j is a d-vector. H couples a node only with itself at the steps before and after, and a
cone couples two neighbouring nodes at one step. Ordered node by node (node a, step t,
coordinate k at (a n + t) d + k, n interior steps), K is banded with half-bandwidth n d + d - 1
whatever the weights; ordered step by step, N d. The smaller is taken: the symbolic analysis
is the ordering alone, fixed per (N, T, d), and the factorisation is LAPACK's dpbtrf
(docs/method.md, section 14). At N = 200, T = 100 that is about 80 ms, a third of a sparse
LDL' of the same matrix on this machine.
"""

import numpy as np
from scipy.linalg import lapack
import scipy.sparse as sp
import scipy.sparse.linalg as spla

MAX_BAND_BYTES = 512 * 2 ** 20
"""The largest band (bytes) factorised; beyond it the callers fall back to sparse solvers."""


class BandedCone:
    """
    The band layout of K over some nodes of a SCOPE problem.

    Parameters
    ----------
    H : scipy.sparse matrix
        The objective's Hessian over these unknowns, ordered step by step: unknown
        (t m + a) d + k is node a (of the m here), step t, coordinate k.
    d : int
        The dimension.
    nodes : int
        m, the nodes here.
    steps : int
        n, the interior steps.
    first : numpy.ndarray of int
        For each cone (in the caller's cone order), its first node a (the cone joins a and
        a + 1, both among the m).
    step : numpy.ndarray of int
        For each cone, its step t.

    """

    def __init__(self, H, d, nodes, steps, first, step):
        self._d = d
        size = self.size = nodes * steps * d
        self.kd, node_major = half_bandwidth(d, nodes, steps, len(first) > 0)
        a, t, k = np.meshgrid(np.arange(nodes), np.arange(steps), np.arange(d), indexing='ij')
        if not node_major:
            a, t, k = (np.moveaxis(v, 1, 0) for v in (a, t, k))
        # order[band index] = step-major index (the identity when the band is step by step).
        self.order = ((t * nodes + a) * d + k).ravel()
        self.inverse = np.empty_like(self.order)
        self.inverse[self.order] = np.arange(size)
        lower = H.tocsr()[self.order][:, self.order].tocoo()
        keep = lower.row >= lower.col
        self._h_index = (lower.row[keep] - lower.col[keep]) * size + lower.col[keep]
        self._h_value = lower.data[keep]
        # Each cone's upper-left block (node a), lower-right (node a + 1) and off-diagonal
        # block, as flat positions in the band (row - col, col); positions are distinct within
        # each group, so a group is added with one fancy-indexed +=.
        first, step = np.asarray(first), np.asarray(step)
        if node_major:
            u, apart = (first * steps + step) * d, steps * d
        else:
            u, apart = (step * nodes + first) * d, d
        v = u + apart
        pq = [(p, q) for p in range(d) for q in range(d)]
        low = [(p, q) for p, q in pq if p >= q]
        self._low = low
        self._pq = pq
        self._diag_u = np.stack([(p - q) * size + u + q for p, q in low], axis=1)
        self._diag_v = np.stack([(p - q) * size + v + q for p, q in low], axis=1)
        self._off = np.stack([(apart + p - q) * size + u + q for p, q in pq], axis=1)

    def factor(self, alpha, beta=None, e=None):
        """
        Return the Cholesky factor of K for the cones' alpha (and beta, e), or None.

        None means K is not numerically positive definite (or not finite).
        """
        band = np.zeros((self.kd + 1, self.size))
        flat = band.reshape(-1)
        flat[self._h_index] = self._h_value
        blocks = cone_blocks(alpha, beta, e, self._d)
        for column, (p, q) in enumerate(self._low):
            flat[self._diag_u[:, column]] += blocks[:, p, q]
            flat[self._diag_v[:, column]] += blocks[:, p, q]
        for column, (p, q) in enumerate(self._pq):
            flat[self._off[:, column]] -= blocks[:, p, q]
        if not np.all(np.isfinite(band[0])):
            return None
        factor, info = lapack.dpbtrf(band, lower=1, overwrite_ab=1)
        if info != 0:
            return None
        return Factor(factor, self.order, self.inverse)


def half_bandwidth(d, nodes, steps, cones=True):
    """
    Return (half-bandwidth, node_major) of the Newton matrices over ``nodes`` x ``steps``.

    Numbered node by node, the steps of a node are d apart and a cone's nodes n d; step by
    step, a cone's nodes are d apart and the steps m d. The smaller band is taken.
    """
    by_node = max(d, steps * d + d - 1) if cones else d
    by_step = max(nodes * d if steps > 1 else 0, 2 * d - 1 if cones else d - 1)
    return (by_node, True) if by_node <= by_step else (by_step, False)


class Factor:
    """A band Cholesky factor of K, solving in the callers' step-by-step order."""

    def __init__(self, factor, order, inverse):
        self._factor, self._order, self._inverse = factor, order, inverse

    def solve(self, rhs):
        """Return K^-1 rhs (rhs in the step-by-step order)."""
        solution, info = lapack.dpbtrs(self._factor, rhs[self._order], lower=1)
        if info != 0:
            raise np.linalg.LinAlgError(f'dpbtrs failed: info {info}')
        return solution[self._inverse]


def cone_blocks(alpha, beta, e, d):
    """Return each cone's d x d block alpha_j I + beta_j e_j e_j' (beta None: alpha_j I)."""
    alpha = np.asarray(alpha, dtype=float)
    blocks = np.zeros((len(alpha), d, d))
    if beta is not None:
        blocks += beta[:, None, None] * e[:, :, None] * e[:, None, :]
    blocks[:, np.arange(d), np.arange(d)] += alpha[:, None]
    return blocks


def sparse_factor(H, C, d, alpha, beta=None, e=None):
    """Return :meth:`BandedCone.factor`'s matrix factorised by sparse LU (for large bands)."""
    blocks = cone_blocks(alpha, beta, e, d)
    if not np.all(np.isfinite(blocks)):
        return None
    cones = len(blocks)
    diagonal = sp.bsr_matrix((blocks, np.arange(cones), np.arange(cones + 1)),
                             shape=(cones * d, cones * d))
    matrix = (H + C.T @ diagonal @ C).tocsc()
    try:
        return spla.splu(matrix)
    except RuntimeError:
        return None
