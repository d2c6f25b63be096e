"""
What a plan returns: the trajectory, a :class:`Status`, the reason in words, and its measures.

Every planning method of the package (SCOPE, its inextensible refinement, the energy-based
baseline) returns a :class:`PlanResult`. Success is decided by the status enum, never by the
words of the reason, which are for people.
"""

import dataclasses
import enum

import numpy as np

from scope_ros.core import shapes


class Status(enum.Enum):
    """How a plan ended."""

    OPTIMAL = 'optimal'
    """The optimum, certified (a shortcut's KKT check, or the solver's optimality)."""

    CONVERGED = 'converged'
    """An iterative method met its stopping rule (refinement, baseline)."""

    NOT_CERTIFIED = 'not_certified'
    """A shortcut's answer violates a constraint, so it is not the optimum."""

    NOT_CONVERGED = 'not_converged'
    """An iterative method stopped at its iteration cap before its stopping rule held."""

    INFEASIBLE = 'infeasible'
    """No trajectory satisfies the constraints."""

    INACCURATE = 'inaccurate'
    """The solver stopped before it could certify an optimum."""

    TIME_LIMIT = 'time_limit'
    """The time limit was hit."""

    ITERATION_LIMIT = 'iteration_limit'
    """The solver's iteration limit was hit."""

    SOLVER_ERROR = 'solver_error'
    """The solver failed (numerical trouble, or an exception)."""

    @property
    def success(self):
        """Tell whether a plan with this status may be published."""
        return self in (Status.OPTIMAL, Status.CONVERGED)

    @property
    def limit(self):
        """Tell whether a solver limit ended the plan (then no fallback is tried)."""
        return self in (Status.TIME_LIMIT, Status.ITERATION_LIMIT)


class PlanningError(RuntimeError):
    """A plan did not succeed (raised by :meth:`PlanResult.raise_for_status`)."""


@dataclasses.dataclass
class PlanResult:
    """
    The outcome of one plan.

    Attributes
    ----------
    trajectory : numpy.ndarray, shape (T, N, d), or None
        The planned shapes, start first and target last; None when the plan failed.
    status : Status
        How the plan ended; ``status.success`` says whether it may be used.
    reason : str
        The status in words, with the figures that explain a failure.
    solve_time : float
        Wall time (s) of the planning call.
    cable_length : float
        L (m), the length the length errors are measured against.
    segment_length : float
        l0 (m), the bound on every segment.
    solve_path : str
        Which solve path (or method) gave the answer.
    compiled : bool
        True when this call built a solver's problem (its first use for this size and weights).
    gap : float
        An upper bound on objective - optimum, in the objective's units, where the path
        certifies one (0 for the exact closed form); NaN where it does not (yet).
    iterations : int
        Iterations of an iterative method (0 for a direct one).
    final_error : float
        Mean node distance (m) from the last planned shape to the target: 0 where the target
        is a hard constraint (SCOPE), the predicted distance where it is not (scope_physical,
        the baseline); NaN when the plan failed.
    multipliers : numpy.ndarray or None
        SCOPE's cone multipliers, ((T-2)(N-1),), of a certified plan (zero for inactive cones;
        they do not change with the frame or the scale); a later plan starts from them
        (``warm_start``).
    min_stability : float
        For a plan of equilibria (scope_physical): the least stability margin over its steps,
        the smallest eigenvalue (N/m) of the rod's Hessian with the clamps held; NaN for
        other methods.
    max_tension : float
        For a plan of equilibria: the largest axial force (N) in the cable; NaN otherwise.
    warning : str
        What a user should know of a successful plan before running it ('' when nothing):
        a published plan with it is reported at WARN.

    """

    trajectory: object
    status: Status
    reason: str
    solve_time: float
    cable_length: float
    segment_length: float
    solve_path: str = ''
    compiled: bool = False
    gap: float = float('nan')
    iterations: int = 0
    final_error: float = float('nan')
    multipliers: object = None
    min_stability: float = float('nan')
    max_tension: float = float('nan')
    warning: str = ''

    @property
    def success(self):
        """Tell whether the plan succeeded and holds a trajectory."""
        return self.status.success and self.trajectory is not None

    @property
    def length_errors(self):
        """Return the length error of every planned shape, an array of shape (T,)."""
        return shapes.length_error(self.trajectory, self.cable_length)

    @property
    def segment_error(self):
        """
        Return the largest distance (m) of a planned shape's segment from L / (N - 1).

        Over the shapes between start and target (those are as given); 0 with no such shape.
        """
        inner = self.trajectory[1:-1]
        if inner.size == 0:
            return 0.0
        rest = self.cable_length / (self.trajectory.shape[1] - 1)
        return float(np.abs(shapes.segment_lengths(inner) - rest).max())

    @property
    def max_length_error(self):
        """Return the paper's 'max error': the largest length error over all T shapes (m)."""
        return float(self.length_errors.max())

    @property
    def smoothness(self):
        """Return the smoothness S of the planned trajectory."""
        return shapes.smoothness(self.trajectory)

    def raise_for_status(self):
        """Raise :class:`PlanningError` with the reason unless the plan succeeded."""
        if not self.success:
            raise PlanningError(f'plan failed ({self.status.value}): {self.reason}')
        return self


def failure(status, reason, cable_length=float('nan'), segment_length=float('nan'),
            solve_time=0.0, solve_path=''):
    """Return a failed :class:`PlanResult` (no trajectory) with its status and reason."""
    return PlanResult(trajectory=None, status=status, reason=reason, solve_time=solve_time,
                      cable_length=cable_length, segment_length=segment_length,
                      solve_path=solve_path)
