"""
Certification: nothing is reported optimal without a dual point that bounds its gap.

Every answer the planner reports optimal carries ``gap``, an upper bound on objective - optimum
(docs/method.md, section 13):

    gap = 1/2 delta' H_lam delta + 1/2 sum_j lam_j (l0^2 - |e_j(x)|^2),   delta = x - x(lam)

for the answer x and multipliers lam >= 0, x(lam) the minimiser of the Lagrangian. A solver's
"optimal" is not enough: an answer is certified only if its gap is at most :data:`RELATIVE_GAP`
times its objective and it exceeds no cone by more than :data:`FEASIBILITY` l0. The closed
form's answer holds every cone with zero multipliers: its gap is 0 (:func:`cone_check`).
"""

import dataclasses

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.newton import FEASIBILITY, newton_on_touched_nodes
from scope_ros.core.result import Status
from scope_ros.core.solvers.base import PathOutcome

CONE_TOLERANCE = FEASIBILITY
"""Relative slack on l0 an answer's segments may have (rounding of cones that bind)."""

RELATIVE_GAP = 1e-9
"""A success's gap is at most this times its objective."""

NEAR_ACTIVE = 1e-4
"""A cone within this relative distance of l0 (and a multiplier not negligible) starts a
polish as active: an interior-point answer at 1e-10 may be 1e-5 L from the optimum."""


def cone_check(trajectory, segment_length):
    """
    Return ``(Status.OPTIMAL, reason)`` if every interior step's segments hold their cone.

    Otherwise ``(Status.NOT_CERTIFIED, reason)`` naming the longest segment. A relaxation's
    minimiser (no cones, or only some) that holds every cone is the optimum of SCOPE.

    Parameters
    ----------
    trajectory : numpy.ndarray, shape (T, N, d)
        A candidate plan.
    segment_length : float
        l0.

    """
    longest = float(shapes.segment_lengths(trajectory[1:-1]).max())
    if longest <= segment_length * (1.0 + CONE_TOLERANCE):
        return Status.OPTIMAL, 'optimal'
    return Status.NOT_CERTIFIED, (f'a segment of {longest:.6f} m exceeds '
                                  f'l0 = {segment_length:.6f} m')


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

    def holds(self, relative_gap=RELATIVE_GAP):
        """Tell whether the answer is feasible and its gap at most ``relative_gap`` x objective."""
        return (self.excess <= FEASIBILITY and np.isfinite(self.gap)
                and self.gap <= relative_gap * max(self.objective, np.finfo(float).tiny))


def certificate(system, x, q, constant, multipliers, segment_length, cone_free):
    """
    Return the :class:`Certificate` of answer x with multipliers lam (clipped at 0).

    The bound is for the cones at l0' = max(l0, longest segment): no larger than SCOPE's own
    (a relaxation's optimum is lower), and x is feasible for it. The Lagrangian's minimiser
    x(lam) is the cone-free minimiser ``cone_free`` (flat, like x) on the nodes that no cone
    with lam > 0 touches (the Lagrangian separates there), and one sparse solve on the others.
    ``system`` is the problem's :class:`~scope_ros.core.kkt.KKTSystem`.
    """
    lam = np.maximum(np.asarray(multipliers, dtype=float), 0.0)
    lengths = np.linalg.norm(system.segments(x), axis=1)
    bound = max(segment_length, float(lengths.max()))
    objective = system.objective(x, q, constant)
    excess = float(lengths.max()) / segment_length - 1.0
    slack_term = 0.5 * float(lam @ ((bound - lengths) * (bound + lengths)))
    # delta' H_lam delta = r' H_lam^-1 r with r = H_lam x + q, and H_lam >= mu I: at a
    # Newton fixed point r is at rounding level and this bound needs no solve.
    r = system.gradient(x, q, lam)
    gap = slack_term + 0.5 * float(r @ r) / system.mu
    quick = Certificate(objective, gap, excess, lam)
    if quick.holds():
        return quick
    delta = x - cone_free
    nodes = system.touched(lam > 0.0)
    gap = slack_term
    if nodes.any():
        restriction = system.restricted(nodes)
        part, x_index, cone_index = (restriction.part, restriction.x_index,
                                     restriction.cone_index)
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
    gap += 0.5 * float(delta @ (system.H @ delta))
    return Certificate(objective, gap, excess, lam)


def certify(system, instance, outcome, cone_free, polish=True, deadline=None):
    """
    Return a path's ``outcome`` polished by Newton and certified, or refused.

    The answer is optimal only if a dual point bounds its gap by :data:`RELATIVE_GAP` times
    its objective. An interior-point answer is off by its tolerance: Newton on the cones that
    bind or nearly bind takes it to the KKT point (``polish``), which is kept if it certifies;
    otherwise the answer as it came is certified. The polish stops at ``deadline`` (a
    ``time.perf_counter()`` value), if one is given. ``cone_free`` is the instance's cone-free
    minimiser (T, N, d).

    Returns
    -------
    PathOutcome
        OPTIMAL with the gap and the certificate's multipliers, or NOT_CERTIFIED with the
        gap and excess in its reason.

    """
    N, T, d = system.dims
    q = system.linear_term(instance)
    constant = system.constant(instance)
    l0 = instance.segment_length
    x = outcome.trajectory[1:T - 1].ravel()
    lam = (np.zeros(system.cones) if outcome.multipliers is None
           else np.maximum(np.asarray(outcome.multipliers, dtype=float), 0.0))
    cone_free = cone_free[1:T - 1].ravel()
    found = None
    if polish:
        lengths = np.linalg.norm(system.segments(x), axis=1)
        # Complementarity at an interior point: of a cone's slack l0 - |e_j| and its dual
        # lam_j l0, one is near zero; the cone binds where the dual is the larger.
        active = (lengths > l0) | ((lengths >= l0 * (1.0 - NEAR_ACTIVE))
                                   & (lam * l0 > l0 - lengths))
        polished = newton_on_touched_nodes(system, cone_free, x, q, l0, active, lam, deadline)
        if polished.converged:
            candidate = certificate(system, polished.x, q, constant, polished.multipliers, l0,
                                    cone_free)
            if candidate.holds():
                x, found = polished.x, candidate
    if found is None:
        # Not polished, or the polish did not certify: the answer as it came.
        found = certificate(system, x, q, constant, lam, l0, cone_free)
    if not found.holds():
        return PathOutcome(None, Status.NOT_CERTIFIED, (
            f'{outcome.reason}, but not certified: duality gap {found.gap:.3e} against '
            f'objective {found.objective:.3e}, segments up to '
            f'{found.excess:.1e} x l0 beyond'), outcome.compiled)
    return PathOutcome(instance.trajectory(x), Status.OPTIMAL, 'optimal', outcome.compiled,
                       gap=found.gap, multipliers=found.multipliers)
