r"""
SCOPE's objective over the interior steps: ``0.5 x' H x + q' x + const``.

.. math::

    w_1 S + w_2 M = w_1 |D x + c|^2 + w_2 |G x - g|^2

with x the stacked interior steps (``x[((t - 1) N + i) d + k] = p[t, i, k]``), D the differences
between consecutive steps over the interior unknowns, c their boundary terms (start and target),
G the selection of the interior nodes and g the guide there (docs/method.md, section 5). H is
fixed per size and weights; q and the constant depend on the start, the target and the guide.
"""

import numpy as np
import scipy.sparse as sp

from scope_ros.core import operators


def strong_convexity(num_steps, w_smooth):
    """
    Return mu, the smallest eigenvalue of H.

    An end node has no guide term: its Hessian is 2 w1 times the path Laplacian of the T - 2
    interior steps, whose smallest eigenvalue is 2 - 2 cos(pi / (T - 1)); the guided nodes'
    are larger by 2 w2 (docs/method.md, section 4).
    """
    return 2.0 * w_smooth * (2.0 - 2.0 * np.cos(np.pi / (num_steps - 1)))


class QuadraticForm:
    """
    The objective for one size (N, T, d) and pair of weights.

    Its arguments are (N, T, d) as ``dims``, and the weights w1 and w2.

    Attributes
    ----------
    P : scipy.sparse.csc_matrix
        2 (w1 D'D + w2 G'G), its upper triangle (as Clarabel takes it).
    H : scipy.sparse.csc_matrix
        The whole symmetric Hessian.
    mu : float
        H's smallest eigenvalue (:func:`strong_convexity`).

    """

    def __init__(self, dims, w_smooth, w_guide):
        N, T, d = self.dims = dims
        nd = N * d
        along_time = operators.along_time(N, T, d, sparse_format='csc')
        self._inner = along_time[:, nd:(T - 1) * nd]                  # D
        self._boundary = sp.hstack([along_time[:, :nd], along_time[:, (T - 1) * nd:]],
                                   format='csc')
        self._guided = operators.interior_nodes(N, T - 2, d, sparse_format='csc')   # G
        # The transposes built once: scipy builds a new matrix for each .T (a tenth of a
        # millisecond, twice a plan).
        self._inner_t = self._inner.T.tocsr()
        self._guided_t = self._guided.T.tocsr()
        self.weights = (w_smooth, w_guide)
        self.P = sp.triu(2.0 * (w_smooth * (self._inner.T @ self._inner)
                                + w_guide * (self._guided.T @ self._guided)), format='csc')
        self.H = (self.P + sp.triu(self.P, 1).T).tocsc()
        self.mu = strong_convexity(T, w_smooth)

    def linear_term(self, start, target, guide):
        """Return q for start, target (N, d) and guide (T, N, d)."""
        N, T, d = self.dims
        w_smooth, w_guide = self.weights
        c = self._boundary @ np.concatenate([start.ravel(), target.ravel()])
        g = guide[1:T - 1, 1:N - 1].ravel()
        return 2.0 * (w_smooth * (self._inner_t @ c) - w_guide * (self._guided_t @ g))

    def constant(self, start, target, guide):
        """Return the objective's constant w1 |c|^2 + w2 |g|^2."""
        N, T, d = self.dims
        w_smooth, w_guide = self.weights
        # c: the boundary differences with the interior at zero (step 0 and T-2 of S).
        c = np.concatenate([start.ravel(), target.ravel()])
        g = guide[1:T - 1, 1:N - 1]
        return w_smooth * float(c @ c) + w_guide * float(np.sum(g * g))

    def value(self, x, q, constant):
        """Return 0.5 x'Hx + q'x + const."""
        return 0.5 * float(x @ (self.H @ x)) + float(q @ x) + constant
