"""Checking a candidate trajectory against SCOPE's cones (docs/method.md, section 4)."""

from scope_ros.core import shapes
from scope_ros.core.result import Status

CONE_TOLERANCE = 1e-9
"""Relative slack on l0 an answer's segments may have (rounding of cones that bind)."""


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
