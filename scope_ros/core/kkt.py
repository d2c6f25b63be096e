"""
SCOPE's optimality system: a dual certificate for any answer, and Newton on the active cones.

Every answer the planner reports optimal carries ``gap``, an upper bound on objective - optimum
from a dual feasible point (docs/method.md, section 13):

    gap = 1/2 delta' H_lam delta + 1/2 sum_j lam_j (l0^2 - |e_j(x)|^2),   delta = x - x(lam)

for the answer x and multipliers lam >= 0, x(lam) the minimiser of the Lagrangian. The active
cones' multipliers come from :class:`ActiveSetNewton`: Newton's method on the KKT system of the
cones that bind, with cones added while violated and dropped while their multiplier is
negative, from the cone-free minimiser (cold) or from a previous plan's active set and
multipliers (warm). At its fixed point the gap is at rounding level.

Coordinates: the stacked interior steps x of :class:`scope_ros.core.conic.QuadraticForm`, in a
frame centred on the cable and scaled by its length (see :mod:`scope_ros.core.problem`), so
that the tolerances below are relative to the cable.
"""

import dataclasses
import time

import numpy as np
import scipy.sparse as sp

from scope_ros.core import banded, operators, paths
from scope_ros.core.certify import CONE_TOLERANCE
from scope_ros.core.conic import QuadraticForm
from scope_ros.core.paths import PathOutcome
from scope_ros.core.result import Status

FEASIBILITY = CONE_TOLERANCE
"""Largest relative excess |e_j| / l0 - 1 an answer may have (rounding of a binding cone)."""

RELATIVE_GAP = 1e-9
"""A success's gap is at most this times its objective."""

NEAR_ACTIVE = 1e-4
"""A cone within this relative distance of l0 (and a multiplier not negligible) starts a
polish as active: an interior-point answer at 1e-10 may be 1e-5 L from the optimum."""

RESIDUAL = 1e-14
"""Newton stops when the KKT residual, relative to the terms it sums, is this small."""

STALL = 1e-10
"""... or when it is below this and no longer halves: rounding, not distance, is left."""

MAX_NEWTON = 30
"""Newton steps per active set."""

MAX_CHANGES = 60
"""Active-set changes before giving up (the conic path takes over)."""

EARLY_STEPS = 2
"""Newton steps on an active set before it is checked for cones to add or drop."""

REGULARISATION = 1e-9
"""delta in Newton's regularised KKT system, relative to l0^2 over the Hessian's scale."""

CHORD_RATE = 0.01
"""A Newton factor is reused while every CHORD_WINDOW steps cut the residual at least this
much (a tenth a step, on average), and no step raises it DIVERGENCE-fold above the least it
gave."""

CHORD_WINDOW = 3
"""See CHORD_RATE: steps on one factor may stall (a warm start's first step on the previous
plan's factor, a step on the taut cable's nearly dependent cones), then drop a thousandfold."""

DIVERGENCE = 10.0
"""See CHORD_RATE."""

RESTRICTED_KEPT = 4
"""Restrictions to some nodes kept (see :meth:`KKTSystem.restricted`)."""

COLD_FRACTION = 0.1
"""A cold active-set start is tried where the cones the cone-free minimiser violates touch at
most this share of the nodes, or (up to N x T = COLD_SIZE) are at most this share of the
cones; otherwise the conic path answers and Newton polishes it."""

COLD_SIZE = 900
"""See COLD_FRACTION."""


@dataclasses.dataclass
class Certificate:
    """
    A certified bound on an answer's distance from SCOPE's optimum.

    Attributes
    ----------
    objective : float
        w1 S + w2 M of the answer (in the frame it was computed in).
    gap : float
        Upper bound on objective - optimum, from the dual point ``multipliers``.
    excess : float
        Largest |e_j| / l0 - 1 over the cones (<= FEASIBILITY for a feasible answer).
    multipliers : numpy.ndarray
        The cones' multipliers lam >= 0, (T-2)(N-1).

    """

    objective: float
    gap: float
    excess: float
    multipliers: np.ndarray

    def holds(self, relative_gap):
        """Tell whether the answer is feasible and its gap at most ``relative_gap`` x objective."""
        return (self.excess <= FEASIBILITY and np.isfinite(self.gap)
                and self.gap <= relative_gap * max(self.objective, np.finfo(float).tiny))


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
        # The last active-set Newton factor, (part, active set, factor) or None: one kept,
        # for the next warm start (see ActiveSetNewton).
        self.kept = None
        # For a restriction of a KKTSystem: (its nodes, x_index, cone_index) there.
        self.within = None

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


class KKTSystem(Part):
    """
    SCOPE's objective and cones for one size and weights, as sparse matrices over x.

    Its arguments are (N, T, d) as ``dims``, and the weights w1 and w2.

    The objective couples a node only with itself at the next and previous steps, so the nodes
    that no binding cone touches are decoupled from the rest and sit at the cone-free
    minimiser: Newton and the certificate work on the touched nodes alone
    (:meth:`restricted`).
    """

    def __init__(self, dims, w_smooth, w_guide, form=None):
        N, T, d = self.dims = dims
        self.form = form or QuadraticForm(dims, w_smooth, w_guide)
        upper = self.form.P
        n = T - 2
        super().__init__((upper + sp.triu(upper, 1).T).tocsc(),
                         operators.along_cable(N, n, d, sparse_format='csr'), d,
                         N, n, np.tile(np.arange(N - 1), n), np.repeat(np.arange(n), N - 1))
        self._w = (w_smooth, w_guide)
        self._restricted = {}
        self.within = (np.ones(N, dtype=bool), np.arange(self.H.shape[0]), np.arange(self.cones))
        # The Hessian's smallest eigenvalue: an end node's (no guide term), 2 w1 times the
        # path Laplacian's smallest, 2 - 2 cos(pi / (n + 1)) (docs/method.md, section 4).
        self.mu = 2.0 * w_smooth * (2.0 - 2.0 * np.cos(np.pi / (T - 1)))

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
        """Return the objective's constant w1 |c|^2 + w2 |g|^2."""
        N, T, d = self.dims
        w_smooth, w_guide = self._w
        # c: the boundary differences with the interior at zero (step 0 and T-2 of S).
        c = np.concatenate([instance.start.ravel(), instance.target.ravel()])
        g = instance.guide[1:T - 1, 1:N - 1]
        return w_smooth * float(c @ c) + w_guide * float(np.sum(g * g))

    def objective(self, x, q, constant):
        """Return 0.5 x'Hx + q'x + const."""
        return 0.5 * float(x @ (self.H @ x)) + float(q @ x) + constant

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
        Return the problem on some nodes alone: ``(Part, x_index, cone_index)``.

        ``x_index`` are the unknowns of those nodes (every interior step) in x, ``cone_index``
        the cones both of whose nodes are among them. The last few are kept: a warm start and
        its certificate, or replans with one active set, ask for the same nodes again, and
        the band layout is worth keeping with them.
        """
        N, T, d = self.dims
        nodes = np.asarray(nodes, dtype=bool)
        key = nodes.tobytes()
        if key in self._restricted:
            return self._restricted[key]
        if nodes.all():
            return (self,) + self.within[1:]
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
        self._restricted[key] = (part, x_index, cone_index)
        part.within = (nodes.copy(), x_index, cone_index)
        return part, x_index, cone_index

    def certificate(self, x, q, constant, multipliers, segment_length, cone_free):
        """
        Return the :class:`Certificate` of answer x with multipliers lam (clipped at 0).

        The bound is for the cones at l0' = max(l0, longest segment): no larger than
        SCOPE's own (a relaxation's optimum is lower), and x is feasible for it. The
        Lagrangian's minimiser x(lam) is the cone-free minimiser ``cone_free`` on the nodes
        that no cone with lam > 0 touches (the Lagrangian separates there), and one sparse
        solve on the others.
        """
        lam = np.maximum(np.asarray(multipliers, dtype=float), 0.0)
        lengths = np.linalg.norm(self.segments(x), axis=1)
        bound = max(segment_length, float(lengths.max()))
        objective = self.objective(x, q, constant)
        excess = float(lengths.max()) / segment_length - 1.0
        slack_term = 0.5 * float(lam @ ((bound - lengths) * (bound + lengths)))
        # delta' H_lam delta = r' H_lam^-1 r with r = H_lam x + q, and H_lam >= mu I: at a
        # Newton fixed point r is at rounding level and this bound needs no solve.
        r = self.gradient(x, q, lam)
        gap = slack_term + 0.5 * float(r @ r) / self.mu
        certificate = Certificate(objective, gap, excess, lam)
        if certificate.holds(RELATIVE_GAP):
            return certificate
        delta = x - cone_free
        nodes = self.touched(lam > 0.0)
        gap = slack_term
        if nodes.any():
            part, x_index, cone_index = self.restricted(nodes)
            factor = part.factor(lam[cone_index])
            if factor is None:
                return Certificate(objective, float('inf'), np.inf, lam)
            delta[x_index] = x[x_index] - factor.solve(-q[x_index])
            touched = delta[x_index]
            # delta' H_lam delta = delta' H delta + sum_j lam_j |C_j delta|^2.
            segments = part.segments(touched)
            gap += 0.5 * float(touched @ (part.H @ touched))
            gap += 0.5 * float(lam[cone_index] @ np.sum(segments * segments, axis=1))
            delta[x_index] = 0.0
        gap += 0.5 * float(delta @ (self.H @ delta))
        return Certificate(objective, gap, excess, lam)


def touched_newton(system, cone_free, x, q, segment_length, active, multipliers,
                   deadline=None, max_changes=MAX_CHANGES):
    """
    Return ``(x, multipliers, reason)``: :class:`ActiveSetNewton` on the touched nodes alone.

    The nodes no active cone touches are set to the cone-free minimiser ``cone_free``; Newton
    runs on the others, and where a cone outside them is then violated, its nodes join and
    Newton runs again.
    """
    N, T, _ = system.dims
    # x is step-major: each step's N nodes of d coordinates.
    x = np.where(np.tile(np.repeat(system.touched(active), system.d), T - 2), x, cone_free)
    lam = np.where(active, np.maximum(np.nan_to_num(multipliers), 0.0), 0.0)
    active = np.asarray(active, dtype=bool).copy()
    for _ in range(N):
        nodes = system.touched(active)
        if nodes.any():
            part, x_index, cone_index = _kept_part(system, nodes, active)
            if part is None:
                part, x_index, cone_index = system.restricted(nodes)
            x_part, lam_part, reason = ActiveSetNewton(part, system).solve(
                x[x_index], q[x_index], segment_length, active[cone_index],
                lam[cone_index], deadline, max_changes)
            x[x_index] = x_part
            lam[:] = 0.0
            lam[cone_index] = lam_part
            if reason is not None:
                return x, lam, reason
        lengths = np.linalg.norm(system.segments(x), axis=1)
        violated = lengths > segment_length * (1.0 + FEASIBILITY)
        if not violated.any():
            return x, lam, None
        active = (lam > 0.0) | violated
    return x, lam, 'the touched nodes did not settle'


def _kept_part(system, nodes, active):
    """
    Return the kept factor's ``(part, x_index, cone_index)`` if Newton can start on it.

    That is where its nodes include ``nodes`` and the active set on them is its own: a plan's
    last factor is on the nodes its first active set touched, which a warm start from its
    answer (some cones since dropped) may touch fewer of. Otherwise ``(None, None, None)``.
    """
    kept = system.kept
    if kept is None:
        return None, None, None
    part, key, _ = kept
    if part.within is None:
        return None, None, None
    part_nodes, x_index, cone_index = part.within
    if not part_nodes[nodes].all() or active[cone_index].tobytes() != key:
        return None, None, None
    return part, x_index, cone_index


def chord_expired(since, residual):
    """
    Tell whether a kept Newton factor must be renewed before the step from ``residual``.

    ``since`` holds the residuals of the steps taken on the factor. It is kept (the chord
    method: one solve a step instead of a factorisation) while every CHORD_WINDOW steps cut
    the residual CHORD_RATE-fold and no step raised it DIVERGENCE-fold above the least it
    gave; and always near rounding level (STALL), where a new factor has nothing to gain.
    """
    if residual <= STALL:
        return False
    if residual > DIVERGENCE * min(since, default=np.inf):
        return True
    return len(since) >= CHORD_WINDOW and residual > CHORD_RATE * since[-CHORD_WINDOW]


class ActiveSetNewton:
    """
    Newton's method on the KKT system of the binding cones, with an active-set outer loop.

    For an active set A the cones are equalities h_j(x) = (|C_j x|^2 - l0^2) / 2 = 0, and
    Newton solves

        [ H_lam  J' ] [dx  ]     [ H_lam x + q ]
        [ J      0  ] [dlam] = - [ h_A(x)      ],     J_j = e_j(x)' C_j

    to a residual of :data:`RESIDUAL`. Then cones that are violated join A and cones with a
    negative multiplier leave it, until neither happens: the KKT conditions of SCOPE hold.

    Its arguments are a :class:`Part` (the whole problem, or the nodes that cones touch) and
    the :class:`KKTSystem` that holds the last Newton factor from one solve to the next
    (``keeper``; the part itself by default).
    """

    def __init__(self, system, keeper=None):
        self.system = system
        self._keeper = system if keeper is None else keeper
        # The least residual so far in this solve, and those since the factor was made (or
        # taken over from the previous plan), for the active set ``_best_key``.
        self._best, self._since, self._best_key = np.inf, [], None

    def solve(self, x, q, segment_length, active=None, multipliers=None, deadline=None,
              max_changes=MAX_CHANGES):
        """
        Return ``(x, multipliers, reason)``; reason is None when the KKT conditions hold.

        Parameters
        ----------
        x : numpy.ndarray
            Where to start (the cone-free minimiser, or a previous plan).
        q : numpy.ndarray
            The instance's linear term.
        segment_length : float
            l0.
        active : numpy.ndarray of bool, optional
            The cones to start with as active; the ones x violates by default.
        multipliers : numpy.ndarray, optional
            Their multipliers to start from (zero by default).
        deadline : float, optional
            ``time.perf_counter()`` value after which it gives up.
        max_changes : int
            Active-set changes before it gives up.

        """
        system = self.system
        lam = (np.zeros(system.cones) if multipliers is None
               else np.maximum(np.asarray(multipliers, dtype=float), 0.0))
        if active is None:
            active = np.linalg.norm(system.segments(x), axis=1) > segment_length
        active = np.asarray(active, dtype=bool).copy()
        lam[~active] = 0.0
        x = np.array(x, dtype=float)
        seen = {active.tobytes()}
        one_at_a_time = False
        settled = False
        for _ in range(max_changes):
            if deadline is not None and time.perf_counter() > deadline:
                return x, lam, 'time_limit'
            # A few Newton steps per active set until it stops changing (its changes are seen
            # early, before Newton converges on a set that is still wrong), then to the end.
            x, lam, converged = self._newton(x, lam, active, q, segment_length,
                                             MAX_NEWTON if settled else EARLY_STEPS)
            if settled and not converged:
                return x, lam, 'Newton did not converge on the active cones'
            lengths = np.linalg.norm(system.segments(x), axis=1)
            violated = ~active & (lengths > segment_length * (1.0 + FEASIBILITY))
            negative = active & (lam < 0.0)
            if not violated.any() and not negative.any():
                if converged:
                    return x, lam, None
                settled = True
                continue
            settled = False
            active |= violated
            if negative.any():
                # Every negative one at once (a cold start, or one from the coarse plan, may
                # hold hundreds too many, and some come back a change later), until an active
                # set comes round again: one at a time from then on, the most negative first.
                one_at_a_time |= (active & ~negative).tobytes() in seen
                if one_at_a_time:
                    negative = np.zeros_like(negative)
                    negative[np.flatnonzero(active & (lam < 0.0))[
                        np.argmin(lam[active & (lam < 0.0)])]] = True
                active &= ~negative
                lam[negative] = 0.0
            seen.add(active.tobytes())
        return x, lam, 'the active set did not settle'

    def _newton(self, x, lam, active, q, segment_length, steps=MAX_NEWTON):
        system = self.system
        index = np.flatnonzero(active)
        l0_squared = segment_length ** 2
        h_scale = system.h_scale
        # The last factor on these nodes is good for this call if the active set is the same:
        # from the call before (its residual goes on), or from the previous plan, whose
        # optimum and multipliers are a warm start's first iterate (a chord step whose
        # matrix is Newton's, up to the few steps that plan took after factorising).
        key = active.tobytes()
        kept = self._keeper.kept
        kept = kept[2] if kept is not None and kept[0] is system and kept[1] == key else None
        if kept is None or self._best_key != key:
            self._best, self._since = np.inf, []
        best, since = self._best, self._since
        self._best_key = key
        for _ in range(steps):
            e = system.segments(x)
            e_active = e[index]
            r_x = system.gradient(x, q, lam)
            r_c = 0.5 * (np.sum(e_active * e_active, axis=1) - l0_squared)
            # Residuals relative to the terms they sum: rounding grows with the multipliers.
            lam_scale = h_scale + 2.0 * np.abs(lam).max(initial=0.0)
            scale = 1.0 + np.abs(q).max() + lam_scale * np.abs(x).max()
            residual = max(np.abs(r_x).max(initial=0.0) / scale,
                           np.abs(r_c).max(initial=0.0) / l0_squared)
            # Newton converges quadratically: a step that does not halve the residual near
            # rounding level has nothing left to gain.
            if residual <= RESIDUAL or (residual <= STALL and residual > 0.5 * best):
                return x, lam, True
            if kept is None or chord_expired(since, residual):
                kept = self._factor(e, index, lam, l0_squared / lam_scale)
                self._keeper.kept = None if kept is None else (system, key, kept)
                if kept is None:
                    return x, lam, False
                since.clear()
            since.append(residual)
            best = self._best = min(best, residual)
            dx, dlam = self._step(kept, index, r_x, r_c)
            if dx is None:
                self._keeper.kept = None
                return x, lam, False
            x = x + dx
            lam[index] = lam[index] + dlam
        return x, lam, False

    def _factor(self, e, index, lam, delta_scale):
        """
        Return (factor, e_active, delta) of Newton's regularised KKT matrix, or None.

        The KKT matrix [H_lam J'; J 0] is indefinite; with J'J / delta added to H_lam it is
        SPD and banded (docs/method.md, section 14). Negative multipliers (cones about to
        leave) enter it as zero, so that it stays positive definite.
        """
        delta = REGULARISATION * delta_scale
        beta = np.zeros(self.system.cones)
        beta[index] = 1.0 / delta
        factor = self.system.factor(np.maximum(lam, 0.0), beta, e)
        return None if factor is None else (factor, e[index].copy(), delta)

    def _step(self, kept, index, r_x, r_c):
        """
        Return Newton's step (dx, dlam) on the active cones from a factor, or (None, None).

        The regularised system's step is exact to about delta / sigma ~ 1e-9 relative, sigma
        the smallest eigenvalue of J H_lam^-1 J': that costs Newton a step at most, less than
        a method-of-multipliers correction would (a solve, each step). J is the factor's (a
        chord step when the factor is older than x).
        """
        system = self.system
        factor, e_active, delta = kept
        weights = np.zeros((system.cones, system.d))
        weights[index] = (r_c / delta)[:, None] * e_active            # J' r_c / delta
        dx = factor.solve(-r_x - system.transpose(weights.ravel()))
        dlam = (np.sum(e_active * system.segments(dx)[index], axis=1) + r_c) / delta
        if not (np.all(np.isfinite(dx)) and np.all(np.isfinite(dlam))):
            return None, None
        return dx, dlam


class ActiveSet:
    """
    The ``active_set`` path: :class:`ActiveSetNewton` from a previous plan or the closed form.

    Warm (``warm`` holds a previous plan's trajectory and multipliers in this instance's frame),
    Newton starts from the previous active set and multipliers; if that does not settle, or
    cold, from the cone-free minimiser and the cones it violates.

    Its argument is the problem's :class:`KKTSystem`.
    """

    name = 'active_set'

    def __init__(self, system):
        self.system = system

    def solve(self, instance, options, previous, warm=None, max_changes=MAX_CHANGES,
              cold=None):
        """
        Return the KKT point as a :class:`PathOutcome` (the dispatcher certifies it).

        ``previous`` is the cone-free minimiser (T, N, d) of the instance; ``max_changes``
        bounds the active-set changes from ``warm``; ``cold`` is :meth:`cold`'s answer for
        the instance, if the caller has it already.
        """
        T = self.system.dims[1]
        deadline = paths.deadline(options)
        q = self.system.linear_term(instance)
        l0 = instance.segment_length
        cone_free = previous[1:T - 1].ravel()
        violated, quick = self.cold(previous, l0) if cold is None else cold
        starts = []
        if warm is not None:
            trajectory, multipliers = warm
            starts.append((trajectory[1:T - 1].ravel(), multipliers > 0.0, multipliers,
                           max_changes))
        if quick:
            starts.append((cone_free, violated, np.zeros(len(violated)), MAX_CHANGES))
            reason = 'no start'
        else:
            reason = (f'no warm start, and the cone-free minimiser violates '
                      f'{100 * violated.mean():.0f} % of the cones, on '
                      f'{100 * self.system.touched(violated).mean():.0f} % of the nodes: left '
                      'to the interior-point path')
        for x, active, multipliers, changes in starts:
            x, lam, reason = touched_newton(self.system, cone_free, x, q, l0, active,
                                            multipliers, deadline, changes)
            if reason is None:
                return PathOutcome(instance.trajectory(x), Status.OPTIMAL, 'optimal',
                                   multipliers=lam)
            if reason == 'time_limit':
                return paths.time_up()
        return PathOutcome(None, Status.NOT_CERTIFIED, reason)

    def cold(self, cone_free, segment_length):
        """
        Return (the cones the cone-free minimiser violates, whether a cold start is quick).

        Cold, the active set grows from those cones: quick where they are few or on few nodes
        (the ends, say), slow where most bind. ``cone_free`` is the minimiser (T, N, d).
        """
        N, T, _ = self.system.dims
        violated = np.linalg.norm(self.system.segments(cone_free[1:T - 1].ravel()),
                                  axis=1) > segment_length
        share = self.system.touched(violated).mean()
        return violated, bool(share <= COLD_FRACTION or (
            N * T <= COLD_SIZE and violated.mean() <= COLD_FRACTION))


def certified(system, instance, outcome, cone_free, polish=True, deadline=None):
    """
    Return ``outcome`` polished by Newton and certified, or refused.

    The answer is optimal only if a dual point bounds its gap by :data:`RELATIVE_GAP` times
    its objective; a solver's "optimal" alone is not enough. An interior-point answer is off
    by its tolerance: Newton on the cones that bind or nearly bind takes it to the KKT point
    (``polish``), which is kept if it certifies; otherwise the answer as it came is certified.
    The polish stops at ``deadline`` (a ``time.perf_counter()`` value), if one is given.
    """
    N, T, d = system.dims
    q = system.linear_term(instance)
    constant = system.constant(instance)
    l0 = instance.segment_length
    x = outcome.trajectory[1:T - 1].ravel()
    lam = (np.zeros(system.cones) if outcome.multipliers is None
           else np.maximum(np.asarray(outcome.multipliers, dtype=float), 0.0))
    cone_free = cone_free[1:T - 1].ravel()
    certificate = None
    if polish:
        lengths = np.linalg.norm(system.segments(x), axis=1)
        # Complementarity at an interior point: of a cone's slack l0 - |e_j| and its dual
        # lam_j l0, one is near zero; the cone binds where the dual is the larger.
        active = (lengths > l0) | ((lengths >= l0 * (1.0 - NEAR_ACTIVE))
                                   & (lam * l0 > l0 - lengths))
        polished, polished_lam, reason = touched_newton(system, cone_free, x, q, l0, active,
                                                        lam, deadline)
        if reason is None:
            candidate = system.certificate(polished, q, constant, polished_lam, l0, cone_free)
            if candidate.holds(RELATIVE_GAP):
                x, certificate = polished, candidate
    if certificate is None:
        # Not polished, or the polish did not certify: the answer as it came.
        certificate = system.certificate(x, q, constant, lam, l0, cone_free)
    if not certificate.holds(RELATIVE_GAP):
        return PathOutcome(None, Status.NOT_CERTIFIED, (
            f'{outcome.reason}, but not certified: duality gap {certificate.gap:.3e} against '
            f'objective {certificate.objective:.3e}, segments up to '
            f'{certificate.excess:.1e} x l0 beyond'), outcome.compiled)
    return PathOutcome(instance.trajectory(x), Status.OPTIMAL, 'optimal', outcome.compiled,
                       gap=certificate.gap, multipliers=certificate.multipliers)
