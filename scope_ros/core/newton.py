"""
Newton's method on the KKT system of SCOPE's binding cones, with an active-set outer loop.

For an active set A the cones are equalities h_j(x) = (|C_j x|^2 - l0^2) / 2 = 0, and Newton
solves

    [ H_lam  J' ] [dx  ]     [ H_lam x + q ]
    [ J      0  ] [dlam] = - [ h_A(x)      ],     J_j = e_j(x)' C_j

to a residual of :data:`RESIDUAL`, on the banded SPD matrix H_lam + J'J / delta (one LAPACK band
Cholesky a step; docs/method.md, section 14). Then cones that are violated join A and cones
with a negative multiplier leave it, until neither happens: the KKT conditions hold. A factor
is kept while chord steps on it converge (:func:`chord_expired`), also from one plan to the
next: at a warm start (the previous optimum and multipliers) it is Newton's matrix.
"""

import dataclasses
import enum
import time

import numpy as np

from scope_ros.core.kkt import KeptFactor, NewtonFactor

FEASIBILITY = 1e-9
"""Largest relative excess |e_j| / l0 - 1 an answer may have (rounding of a binding cone)."""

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


class NewtonStop(enum.Enum):
    """How a Newton run on the active cones ended."""

    CONVERGED = 'the KKT conditions hold'
    TIME_LIMIT = 'a solver limit, time_limit, was hit'
    NOT_CONVERGED = 'Newton did not converge on the active cones'
    NOT_SETTLED = 'the active set did not settle'
    NODES_NOT_SETTLED = 'the touched nodes did not settle'


@dataclasses.dataclass
class NewtonResult:
    """Where Newton ended: the unknowns x, the cones' multipliers, and how it stopped."""

    x: np.ndarray
    multipliers: np.ndarray
    stop: NewtonStop

    @property
    def converged(self):
        """Tell whether the KKT conditions hold at x."""
        return self.stop is NewtonStop.CONVERGED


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


def newton_on_touched_nodes(system, cone_free, x, q, segment_length, active, multipliers,
                            deadline=None, max_changes=MAX_CHANGES):
    """
    Return a :class:`NewtonResult`: :class:`ActiveSetNewton` on the touched nodes alone.

    The nodes no active cone touches are set to the cone-free minimiser ``cone_free`` (flat,
    like x); Newton runs on the others, and where a cone outside them is then violated, its
    nodes join and Newton runs again. ``system`` is the whole problem's
    :class:`~scope_ros.core.kkt.KKTSystem`.
    """
    N, T, _ = system.dims
    # x is step-major: each step's N nodes of d coordinates.
    x = np.where(np.tile(np.repeat(system.touched(active), system.d), T - 2), x, cone_free)
    lam = np.where(active, np.maximum(np.nan_to_num(multipliers), 0.0), 0.0)
    active = np.asarray(active, dtype=bool).copy()
    for _ in range(N):
        nodes = system.touched(active)
        if nodes.any():
            restriction = _kept_restriction(system, nodes, active) or system.restricted(nodes)
            x_index, cone_index = restriction.x_index, restriction.cone_index
            result = ActiveSetNewton(restriction.part, system).solve(
                x[x_index], q[x_index], segment_length, active[cone_index],
                lam[cone_index], deadline, max_changes)
            x[x_index] = result.x
            lam[:] = 0.0
            lam[cone_index] = result.multipliers
            if not result.converged:
                return NewtonResult(x, lam, result.stop)
        lengths = np.linalg.norm(system.segments(x), axis=1)
        violated = lengths > segment_length * (1.0 + FEASIBILITY)
        if not violated.any():
            return NewtonResult(x, lam, NewtonStop.CONVERGED)
        active = (lam > 0.0) | violated
    return NewtonResult(x, lam, NewtonStop.NODES_NOT_SETTLED)


def _kept_restriction(system, nodes, active):
    """
    Return the kept factor's :class:`~scope_ros.core.kkt.Restriction` if Newton can start on it.

    That is where its nodes include ``nodes`` and the active set on them is its own: a plan's
    last factor is on the nodes its first active set touched, which a warm start from its
    answer (some cones since dropped) may touch fewer of. Otherwise None.
    """
    kept = system.kept
    if kept is None or kept.part.restriction is None:
        return None
    restriction = kept.part.restriction
    if (not restriction.nodes[nodes].all()
            or active[restriction.cone_index].tobytes() != kept.active_key):
        return None
    return restriction


class ActiveSetNewton:
    """
    Newton's method on the KKT system of the binding cones of one part, with active-set changes.

    Its arguments are a :class:`~scope_ros.core.kkt.Part` (the whole problem, or the nodes
    that cones touch) and the :class:`~scope_ros.core.kkt.KKTSystem` that holds the last
    Newton factor from one solve to the next (``keeper``; the part itself by default).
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
        Return a :class:`NewtonResult`; converged when the KKT conditions hold.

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
                return NewtonResult(x, lam, NewtonStop.TIME_LIMIT)
            # A few Newton steps per active set until it stops changing (its changes are seen
            # early, before Newton converges on a set that is still wrong), then to the end.
            x, lam, converged = self._newton(x, lam, active, q, segment_length,
                                             MAX_NEWTON if settled else EARLY_STEPS)
            if settled and not converged:
                return NewtonResult(x, lam, NewtonStop.NOT_CONVERGED)
            lengths = np.linalg.norm(system.segments(x), axis=1)
            violated = ~active & (lengths > segment_length * (1.0 + FEASIBILITY))
            negative = active & (lam < 0.0)
            if not violated.any() and not negative.any():
                if converged:
                    return NewtonResult(x, lam, NewtonStop.CONVERGED)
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
        return NewtonResult(x, lam, NewtonStop.NOT_SETTLED)

    def _newton(self, x, lam, active, q, segment_length, steps=MAX_NEWTON):
        """Take Newton steps on one active set; return (x, lam, whether it converged)."""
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
        factor = (kept.newton if kept is not None and kept.part is system
                  and kept.active_key == key else None)
        if factor is None or self._best_key != key:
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
            if factor is None or chord_expired(since, residual):
                factor = self._factor(e, index, lam, l0_squared / lam_scale)
                self._keeper.kept = (None if factor is None
                                     else KeptFactor(system, key, factor))
                if factor is None:
                    return x, lam, False
                since.clear()
            since.append(residual)
            best = self._best = min(best, residual)
            step = self._step(factor, index, r_x, r_c)
            if step is None:
                self._keeper.kept = None
                return x, lam, False
            dx, dlam = step
            x = x + dx
            lam[index] = lam[index] + dlam
        return x, lam, False

    def _factor(self, e, index, lam, delta_scale):
        """
        Return the :class:`~scope_ros.core.kkt.NewtonFactor` of the regularised KKT matrix.

        The KKT matrix [H_lam J'; J 0] is indefinite; with J'J / delta added to H_lam it is
        SPD and banded (docs/method.md, section 14). Negative multipliers (cones about to
        leave) enter it as zero, so that it stays positive definite. None where it is not.
        """
        delta = REGULARISATION * delta_scale
        beta = np.zeros(self.system.cones)
        beta[index] = 1.0 / delta
        factor = self.system.factor(np.maximum(lam, 0.0), beta, e)
        return None if factor is None else NewtonFactor(factor, e[index].copy(), delta)

    def _step(self, newton, index, r_x, r_c):
        """
        Return Newton's step (dx, dlam) on the active cones from a factor, or None.

        The regularised system's step is exact to about delta / sigma ~ 1e-9 relative, sigma
        the smallest eigenvalue of J H_lam^-1 J': that costs Newton a step at most, less than
        a method-of-multipliers correction would (a solve, each step). J is the factor's (a
        chord step when the factor is older than x).
        """
        system = self.system
        weights = np.zeros((system.cones, system.d))
        weights[index] = (r_c / newton.delta)[:, None] * newton.e_active      # J' r_c / delta
        dx = newton.factor.solve(-r_x - system.transpose(weights.ravel()))
        dlam = (np.sum(newton.e_active * system.segments(dx)[index], axis=1) + r_c) / newton.delta
        if not (np.all(np.isfinite(dx)) and np.all(np.isfinite(dlam))):
            return None
        return dx, dlam
