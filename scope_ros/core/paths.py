"""What a solve path returns to the dispatcher (:class:`scope_ros.core.problem.ScopeProblem`)."""

import dataclasses
import time

import numpy as np

from scope_ros.core.result import Status


@dataclasses.dataclass
class PathOutcome:
    """
    One solve path's answer.

    Attributes
    ----------
    trajectory : numpy.ndarray, shape (T, N, d), or None
        The candidate plan (None when the path has none).
    status : Status
        OPTIMAL only when the path certified the answer.
    reason : str
        The status in words.
    compiled : bool
        Whether this call built the path's solver.
    gap : float
        The certified bound on objective - optimum, or NaN where the path has none.
    multipliers : numpy.ndarray or None
        The cones' multipliers of the answer, where the path has them.

    """

    trajectory: object
    status: Status
    reason: str
    compiled: bool = False
    gap: float = float('nan')
    multipliers: object = None


def time_up():
    """Return the outcome of a path (or plan) whose time limit ran out."""
    return PathOutcome(None, Status.TIME_LIMIT, 'a solver limit, time_limit, was hit')


def deadline(options):
    """Return the ``time.perf_counter()`` value of ``options['time_limit']``, or None."""
    limit = options.get('time_limit', float('inf'))
    return time.perf_counter() + limit if np.isfinite(limit) else None
