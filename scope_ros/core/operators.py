"""
The difference operators and path Laplacians the planners are built from, in one place.

Trajectories are stacked step-major: row ``t * N + i`` of a (T * N, d) array is node i at step
t. A forward difference along one axis of that stack is a Kronecker product of a 1-D difference
with an identity (docs/method.md, sections 3 and 5).
"""

import numpy as np
import scipy.sparse as sp


def difference(size, sparse_format='csr'):
    """
    Return the forward difference, shape (size - 1, size): row k is ``x[k + 1] - x[k]``.

    Parameters
    ----------
    size : int
        Length of the differenced axis (at least 2).
    sparse_format : str
        scipy.sparse format of the result.

    """
    return sp.diags([-1.0, 1.0], [0, 1], shape=(size - 1, size), format=sparse_format)


def path_laplacian(size):
    """
    Return the Dirichlet path Laplacian (size, size): 2 on the diagonal, -1 beside it.

    It is ``D' D`` for the forward difference D over ``size`` interior points with both ends
    held: the time coupling of one node's interior positions (docs/method.md, section 3).

    """
    return 2.0 * np.eye(size) - np.eye(size, k=1) - np.eye(size, k=-1)


def along_time(num_points, num_steps, block=1, sparse_format='csr'):
    """
    Return the difference between consecutive steps, ``p[t+1] - p[t]``: ((T-1) N b, T N b).

    Parameters
    ----------
    num_points : int
        N.
    num_steps : int
        T.
    block : int
        Coordinates per node kept together (1: rows are nodes; d: rows are coordinates).
    sparse_format : str
        scipy.sparse format of the result.

    """
    return sp.kron(difference(num_steps), sp.identity(num_points * block), format=sparse_format)


def along_cable(num_points, num_steps, block=1, sparse_format='csr'):
    """
    Return the segment operator of every step, ``p[t, i+1] - p[t, i]``: (T (N-1) b, T N b).

    Its arguments are :func:`along_time`'s.

    """
    segment = sp.kron(difference(num_points), sp.identity(block))
    return sp.kron(sp.identity(num_steps), segment, format=sparse_format)


def interior_nodes(num_points, num_steps, block=1, sparse_format='csr'):
    """
    Return the selection of the interior nodes 1..N-2 of every step: (T (N-2) b, T N b).

    Its arguments are :func:`along_time`'s.

    """
    pick = sp.kron(sp.identity(num_points, format='csr')[1:num_points - 1], sp.identity(block))
    return sp.kron(sp.identity(num_steps), pick, format=sparse_format)


def along_cable_transpose(segments):
    """
    Return ``along_cable``'s transpose applied to per-segment values, without forming it.

    ``segments`` (steps, N - 1, ...) hold one value (or vector) per segment; the result
    (steps, N, ...) has minus each at the segment's first node and plus it at its second.

    """
    out = np.zeros(segments.shape[:1] + (segments.shape[1] + 1,) + segments.shape[2:])
    out[:, :-1] -= segments
    out[:, 1:] += segments
    return out
