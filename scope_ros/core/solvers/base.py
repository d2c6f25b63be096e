"""
The interface every solve path implements, and the named state it takes and returns.

A path is built once per problem (its size and weights) from the
:class:`~scope_ros.core.problem.ScopeProblem` it belongs to, whose ``dims``, ``w_smooth``,
``w_guide``, ``form`` (the objective) and ``system`` (the KKT matrices) it may use; it then
solves one :class:`~scope_ros.core.instance.ScopeInstance` at a time, in the frame the
dispatcher gives it, from a :class:`Start`.
"""

import abc
import dataclasses
import time
import typing

import numpy as np

from scope_ros.core.result import Status


@dataclasses.dataclass(frozen=True)
class WarmStart:
    """
    A trajectory and multipliers to start Newton from (a previous plan, or the coarse plan).

    Attributes
    ----------
    trajectory : numpy.ndarray, shape (T, N, d)
        In the instance's frame.
    multipliers : numpy.ndarray, shape ((T-2)(N-1),)
        The cones' multipliers (zero for inactive cones).

    """

    trajectory: np.ndarray
    multipliers: np.ndarray


@dataclasses.dataclass(frozen=True)
class ColdStart:
    """
    The cones the cone-free minimiser violates, and whether a cold start from them is quick.

    Quick: they are few, or on few nodes (the ends, say), so the active set grows from them in
    a few changes.
    """

    violated: np.ndarray
    quick: bool


@dataclasses.dataclass(frozen=True)
class Start:
    """
    What a path starts from.

    Attributes
    ----------
    cone_free : numpy.ndarray, shape (T, N, d), or None
        The instance's cone-free minimiser, where the dispatcher has it already.
    options : dict
        Solver options (``time_limit``: what is left of the plan's; Clarabel's own).
    warm : WarmStart or None
        A trajectory and multipliers to start Newton from.
    max_changes : int or None
        Active-set changes Newton may take from ``warm``; None for its default.
    cold : ColdStart or None
        The cone-free minimiser's violated cones, where the dispatcher has them already.

    """

    cone_free: typing.Optional[np.ndarray] = None
    options: dict = dataclasses.field(default_factory=dict)
    warm: typing.Optional[WarmStart] = None
    max_changes: typing.Optional[int] = None
    cold: typing.Optional[ColdStart] = None

    @property
    def deadline(self):
        """Return the ``time.perf_counter()`` value of ``options['time_limit']``, or None."""
        return deadline_of(self.options)


def deadline_of(options):
    """Return the ``time.perf_counter()`` value of ``options['time_limit']``, or None."""
    limit = options.get('time_limit', float('inf'))
    return time.perf_counter() + limit if np.isfinite(limit) else None


@dataclasses.dataclass
class PathOutcome:
    """
    One solve path's answer.

    Attributes
    ----------
    trajectory : numpy.ndarray, shape (T, N, d), or None
        The candidate plan (None when the path has none).
    status : Status
        OPTIMAL only when the answer is certified; INACCURATE for a candidate the certificate
        is to judge.
    reason : str
        The status in words.
    compiled : bool
        Whether this call built the path's solver.
    gap : float
        The certified bound on objective - optimum, or NaN where the path has none.
    multipliers : numpy.ndarray or None
        The cones' multipliers of the answer, where the path has them.

    """

    trajectory: typing.Optional[np.ndarray]
    status: Status
    reason: str
    compiled: bool = False
    gap: float = float('nan')
    multipliers: typing.Optional[np.ndarray] = None

    @property
    def candidate(self):
        """Tell whether there is an answer for the certificate to judge."""
        return (self.status in (Status.OPTIMAL, Status.INACCURATE)
                and self.trajectory is not None)

    @classmethod
    def time_up(cls):
        """Return the outcome of a path (or plan) whose time limit ran out."""
        return cls(None, Status.TIME_LIMIT, 'a solver limit, time_limit, was hit')


class SolvePath(abc.ABC):
    """
    One way to SCOPE's optimum.

    Attributes
    ----------
    name : str
        The path's name (``solve_path`` of the plans it answers).
    needs_polish : bool
        Whether its answers are polished by Newton before they are certified (an
        interior-point answer is; Newton's own fixed point is not).

    """

    name = ''
    needs_polish = True

    @abc.abstractmethod
    def solve(self, instance, start):
        """
        Return the path's :class:`PathOutcome` for ``instance`` from ``start``.

        Parameters
        ----------
        instance : scope_ros.core.instance.ScopeInstance
            The plan's data, in the dispatcher's frame.
        start : Start
            What to start from, and the options.

        """
