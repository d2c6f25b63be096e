"""
The closed form: SCOPE's minimiser without cones, exact when it satisfies every cone.

Without the cones the objective separates per node and coordinate, and each node's interior
positions solve one tridiagonal system in t (docs/method.md, section 3). The system's matrix is
the same for every guided node, and for the two unguided end nodes, so its inverse is formed
once per size and weights and a plan costs one small matrix product per node kind.
"""

import numpy as np

from scope_ros.core.certificate import cone_check
from scope_ros.core.operators import path_laplacian
from scope_ros.core.solvers.base import PathOutcome, SolvePath


def node_solvers(num_steps, w_smooth, w_guide):
    """
    Return the exact minimisers, node by node, of the objective without cones.

    Each maps ``[start, guide[1:T-1], target]`` of one node to its interior positions: the
    solution of ``(w1 L + w2 I) x = w2 g + w1 (boundary terms)``, L the path Laplacian with
    Dirichlet ends (w2 = 0 for the unguided end nodes).

    Returns
    -------
    tuple of numpy.ndarray
        ``(guided, unguided)``, each of shape (T - 2, T).

    """
    n = num_steps - 2
    laplacian = path_laplacian(n)

    def solver(w_g):
        inverse = np.linalg.inv(w_smooth * laplacian + w_g * np.eye(n))
        rhs = np.zeros((n, n + 2))
        rhs[0, 0] = w_smooth                      # p[0] enters the first interior row
        rhs[-1, -1] = w_smooth                    # p[T-1] enters the last interior row
        rhs[:, 1:-1] = w_g * np.eye(n)
        return inverse @ rhs

    return solver(w_guide), solver(0.0)


class ClosedForm(SolvePath):
    """
    The ``closed_form`` path of a problem (its size and weights).

    Its argument is the :class:`~scope_ros.core.problem.ScopeProblem` (its ``dims`` and
    weights).

    """

    name = 'closed_form'

    def __init__(self, problem):
        self.dims = problem.dims
        self._guided, self._unguided = node_solvers(self.dims[1], problem.w_smooth,
                                                    problem.w_guide)

    def minimiser(self, instance):
        """Return the optimum without cones, (T, N, d): one matrix product per node kind."""
        N, T, d = self.dims
        data = np.concatenate([instance.start[None], instance.guide[1:T - 1],
                               instance.target[None]])
        trajectory = np.empty((T, N, d))
        trajectory[0], trajectory[-1] = instance.start, instance.target
        flat = data.reshape(T, N * d)
        inner = slice(d, (N - 1) * d)
        interior = np.empty((T - 2, N * d))
        interior[:, inner] = self._guided @ flat[:, inner]
        for node in (0, N - 1):
            columns = slice(node * d, (node + 1) * d)
            interior[:, columns] = self._unguided @ flat[:, columns]
        trajectory[1:T - 1] = interior.reshape(T - 2, N, d)
        return trajectory

    def solve(self, instance, start):
        """
        Return the minimiser, certified optimal when it satisfies every cone.

        ``start.cone_free``, if given, is the instance's minimiser already computed.
        """
        trajectory = self.minimiser(instance) if start.cone_free is None else start.cone_free
        status, reason = cone_check(trajectory, instance.segment_length)
        # With every cone inactive, KKT holds with zero multipliers: the minimiser is exact.
        return PathOutcome(trajectory, status, reason, gap=0.0)
