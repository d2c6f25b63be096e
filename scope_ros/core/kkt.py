"""
SCOPE's KKT system: the objective's Hessian and the cones' segment operator over x.

Coordinates: the stacked interior steps x of :class:`scope_ros.core.objective.QuadraticForm`,
in a frame centred on the cable and scaled by its length (:class:`scope_ros.core.instance.Frame`),
so that tolerances are relative to the cable. The objective couples a node only with itself at
the next and previous steps, so the nodes that no binding cone touches are decoupled from the
rest: Newton (:mod:`scope_ros.core.newton`) and the certificate
(:mod:`scope_ros.core.certificate`) work on the touched nodes alone (:meth:`KKTSystem.restricted`).
"""

import dataclasses
import typing

import numpy as np

from scope_ros.core import banded, operators

RESTRICTED_KEPT = 4
"""Restrictions to some nodes kept (see :meth:`KKTSystem.restricted`)."""


class Part:
    """
    SCOPE's Hessian and cone operator over some of its unknowns (all of them, or some nodes').

    The arguments after ``H``, ``C`` and ``d``: ``nodes`` (m), ``steps`` (n), ``first`` and
    ``step`` (each cone's first node among the m and its step) lay the Newton matrices out as
    bands (:class:`scope_ros.core.banded.BandedCone`).

    Attributes
    ----------
    H : scipy.sparse.csc_matrix
        The objective's Hessian over these unknowns (step by step: each step's nodes).
    C : scipy.sparse.csr_matrix
        The segment operator of these cones, d rows each.
    d : int
        The dimension.
    cones : int
        How many cones.
    restriction : Restriction or None
        Where this part sits in the whole problem (set by :meth:`KKTSystem.restricted`).

    """

    def __init__(self, H, C, d, nodes, steps, first, step):
        self.H, self.C, self.d = H, C, d
        # Transposes and norms built once: scipy builds a new matrix for each .T and abs().
        self.CT = C.T.tocsr()
        self.h_scale = abs(H).max()
        self.cones = C.shape[0] // d
        self._layout = (nodes, steps, first, step)
        self._kd = banded.half_bandwidth(d, nodes, steps, len(first) > 0)[0]
        self._band = None
        self.restriction = None

    @property
    def factor_flops(self):
        """Return the floating-point operations of one band Cholesky, size x kd^2."""
        return self.H.shape[0] * self._kd ** 2

    @property
    def band_bytes(self):
        """Return the size (bytes) of the band of the Newton matrices."""
        return 8 * (self._kd + 1) * self.H.shape[0]

    def segments(self, x):
        """Return every cone's segment e_j, (cones, d)."""
        return (self.C @ x).reshape(self.cones, self.d)

    def transpose(self, weights):
        """Return C' w for one d-vector w_j per cone (flat, cones x d)."""
        return self.CT @ weights

    def gradient(self, x, q, multipliers):
        """Return the Lagrangian's gradient H x + q + sum_j lam_j C_j'C_j x."""
        weighted = multipliers[:, None] * self.segments(x)
        return self.H @ x + q + self.transpose(weighted.ravel())

    def factor(self, alpha, beta=None, e=None):
        """
        Return a factor of H + sum_j C_j' (alpha_j I + beta_j e_j e_j') C_j, or None.

        Banded Cholesky where the band fits in :data:`banded.MAX_BAND_BYTES`, sparse LU
        beyond; None where the matrix is not positive definite.
        """
        if self.band_bytes <= banded.MAX_BAND_BYTES:
            if self._band is None:
                self._band = banded.BandedCone(self.H, self.d, *self._layout)
            return self._band.factor(alpha, beta, e)
        return banded.sparse_factor(self.H, self.C, self.d, alpha, beta, e)


@dataclasses.dataclass(frozen=True)
class Restriction:
    """
    The problem on some nodes alone, and where it sits in the whole.

    Attributes
    ----------
    part : Part
        The Hessian and cones over those nodes.
    nodes : numpy.ndarray of bool, shape (N,)
        The nodes.
    x_index : numpy.ndarray of int
        Their unknowns (every interior step) in x.
    cone_index : numpy.ndarray of int
        The cones both of whose nodes are among them.

    """

    part: Part
    nodes: np.ndarray
    x_index: np.ndarray
    cone_index: np.ndarray


@dataclasses.dataclass(frozen=True)
class NewtonFactor:
    """A factor of Newton's regularised KKT matrix, with what its steps need besides."""

    factor: object
    """The band Cholesky (or sparse LU) factor."""
    e_active: np.ndarray
    """The active cones' segments where it was made: J of its chord steps."""
    delta: float
    """The regularisation it was made with."""


@dataclasses.dataclass(frozen=True)
class KeptFactor:
    """The last Newton factor of a plan, kept for the next one (a warm start steps on it)."""

    part: Part
    """The part it factorises (the whole problem, or a restriction)."""
    active_key: bytes
    """The active set on that part it was made for (its bytes)."""
    newton: NewtonFactor


class KKTSystem(Part):
    """
    SCOPE's objective and cones for one size and weights, as sparse matrices over x.

    Parameters
    ----------
    form : scope_ros.core.objective.QuadraticForm
        The objective (its dims and weights are the system's).

    Attributes
    ----------
    dims : tuple of int
        (N, T, d).
    form : QuadraticForm
        The objective.
    mu : float
        The Hessian's smallest eigenvalue.
    kept : KeptFactor or None
        The last active-set Newton factor, for the next warm start.

    """

    def __init__(self, form):
        N, T, d = self.dims = form.dims
        self.form = form
        n = T - 2
        super().__init__(form.H, operators.along_cable(N, n, d, sparse_format='csr'), d,
                         N, n, np.tile(np.arange(N - 1), n), np.repeat(np.arange(n), N - 1))
        self._restricted = {}
        self.restriction = Restriction(self, np.ones(N, dtype=bool), np.arange(self.H.shape[0]),
                                       np.arange(self.cones))
        self.mu = form.mu
        self.kept: typing.Optional[KeptFactor] = None

    def segments(self, x):
        """Return every cone's segment e_j, (cones, d): each step's differences of nodes."""
        # The whole problem's C is a difference along each step's nodes: numpy's diff, at a
        # fraction of a sparse product's call overhead on the small sizes (called ~10 times
        # a Newton step).
        N, T, d = self.dims
        return np.diff(x.reshape(T - 2, N, d), axis=1).reshape(self.cones, d)

    def transpose(self, weights):
        """Return C' w for one d-vector w_j per cone (flat, cones x d)."""
        N, T, d = self.dims
        return operators.along_cable_transpose(weights.reshape(T - 2, N - 1, d)).ravel()

    def linear_term(self, instance):
        """Return q of the instance (its start, target and guide)."""
        return self.form.linear_term(instance.start, instance.target, instance.guide)

    def constant(self, instance):
        """Return the objective's constant for the instance."""
        return self.form.constant(instance.start, instance.target, instance.guide)

    def objective(self, x, q, constant):
        """Return 0.5 x'Hx + q'x + const."""
        return self.form.value(x, q, constant)

    def touched(self, active):
        """Return the nodes (N,) of bool that a cone in ``active`` touches at some step."""
        N, T, _ = self.dims
        segments = np.asarray(active).reshape(T - 2, N - 1).any(axis=0)
        nodes = np.zeros(N, dtype=bool)
        nodes[:-1] |= segments
        nodes[1:] |= segments
        return nodes

    def restricted(self, nodes):
        """
        Return the problem on some nodes alone, a :class:`Restriction`.

        The last few are kept: a warm start and its certificate, or replans with one active
        set, ask for the same nodes again, and the band layout is worth keeping with them.
        """
        N, T, d = self.dims
        nodes = np.asarray(nodes, dtype=bool)
        key = nodes.tobytes()
        if key in self._restricted:
            return self._restricted[key]
        if nodes.all():
            return self.restriction
        chosen = np.flatnonzero(nodes)
        x_index = ((np.arange(T - 2)[:, None, None] * N + chosen[None, :, None]) * d
                   + np.arange(d)).ravel()
        inside = np.flatnonzero(np.asarray(nodes)[:-1] & np.asarray(nodes)[1:])
        cone_index = (np.arange(T - 2)[:, None] * (N - 1) + inside[None, :]).ravel()
        rows = (cone_index[:, None] * d + np.arange(d)).ravel()
        part = Part(self.H[x_index][:, x_index].tocsc(), self.C[rows][:, x_index].tocsr(), d,
                    len(chosen), T - 2, np.tile(np.searchsorted(chosen, inside), T - 2),
                    np.repeat(np.arange(T - 2), len(inside)))
        if len(self._restricted) >= RESTRICTED_KEPT:
            self._restricted.pop(next(iter(self._restricted)))
        restriction = Restriction(part, nodes.copy(), x_index, cone_index)
        part.restriction = restriction
        self._restricted[key] = restriction
        return restriction
