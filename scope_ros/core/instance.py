"""
One validated SCOPE instance: the data every solve path takes, checked once.

Parameters of the problem (N, T, d, weights) belong to the compiled problem; the data of one plan
(start, target, guide, l0, L) to a :class:`ScopeInstance`.
"""

import dataclasses

import numpy as np

from scope_ros.core import shapes


MIN_SEGMENT = 1e-9
"""Shortest rest segment L / (N - 1) planned for (m): below it rounding is the shape."""


@dataclasses.dataclass(frozen=True)
class ScopeInstance:
    """
    The data of one SCOPE plan.

    Attributes
    ----------
    start, target : numpy.ndarray, shape (N, d)
        The hard first and last shapes.
    guide : numpy.ndarray, shape (T, N, d)
        The guide trajectory g; only its interior steps and nodes enter the objective.
    segment_length : float
        l0, the bound on every segment (m).
    cable_length : float
        L, the length the length errors are measured against (m).

    """

    start: np.ndarray
    target: np.ndarray
    guide: np.ndarray
    segment_length: float
    cable_length: float

    @property
    def shape(self):
        """Return (N, T, d)."""
        T, N, d = self.guide.shape
        return N, T, d

    def trajectory(self, interior):
        """Return start, the interior steps x and target as one array, shape (T, N, d)."""
        N, T, d = self.shape
        return np.concatenate([self.start[None], np.reshape(interior, (T - 2, N, d)),
                               self.target[None]])


@dataclasses.dataclass(frozen=True)
class Frame:
    """
    Coordinates centred on the start shape and scaled by the cable's length.

    Every solve path but the closed form works in this frame: the solvers' tolerances are
    absolute, and position and scale must not change the answer.
    """

    centre: np.ndarray
    scale: float

    @classmethod
    def of(cls, instance):
        """Return the frame of an instance (its start's centroid, its cable length)."""
        return cls(instance.start.mean(axis=0), instance.cable_length)

    def to_local(self, points):
        """Map points (..., d) into the frame."""
        return (np.asarray(points, dtype=float) - self.centre) / self.scale

    def from_local(self, points):
        """Map points (..., d) back out of the frame."""
        return points * self.scale + self.centre

    def instance(self, instance):
        """Return the instance in the frame (its l0 scaled, its cable of length 1)."""
        return dataclasses.replace(
            instance, start=self.to_local(instance.start), target=self.to_local(instance.target),
            guide=self.to_local(instance.guide),
            segment_length=instance.segment_length / self.scale, cable_length=1.0)


def segment_length_bound(start, target, cable_length=None):
    """
    Return l0: the cable's segment length L / (N - 1), widened to fit both hard shapes.

    With start and target fixed, their cones hold only if no segment of either shape is longer
    than l0; shapes resampled from curves differ from L / (N - 1) by a fraction of a millimetre,
    so l0 covers them rather than making the problem infeasible by a rounding error
    (docs/method.md, section 2).

    Parameters
    ----------
    start : array_like, shape (N, d)
        The start shape.
    target : array_like, shape (N, d)
        The target shape.
    cable_length : float, optional
        L; the start shape's length by default.

    Returns
    -------
    float

    """
    start = np.asarray(start, dtype=float)
    if cable_length is None:
        cable_length = shapes.length(start)
    nominal = cable_length / (start.shape[0] - 1)
    longest = max(shapes.segment_lengths(start).max(), shapes.segment_lengths(target).max())
    return float(max(nominal, longest))


def _checked(name, value, shape, dims):
    value = np.asarray(value, dtype=float)
    if value.shape != shape:
        N, T, d = dims
        raise ValueError(f'{name} of shape {value.shape} does not match {shape} '
                         f'(N={N}, T={T}, d={d})')
    if not np.all(np.isfinite(value)):
        raise ValueError(f'{name} has non-finite values')
    return value


def make_instance(dims, start, target, guide=None, segment_length=None, cable_length=None):
    """
    Check one plan's data against the problem's size and return it as a :class:`ScopeInstance`.

    Parameters
    ----------
    dims : tuple of int
        (N, T, d) of the problem.
    start, target : array_like, shape (N, d)
        The hard first and last shapes.
    guide : array_like, shape (T, N, d), optional
        The guide; the linear interpolation of start and target by default.
    segment_length : float, optional
        l0; :func:`segment_length_bound` of the two shapes by default.
    cable_length : float, optional
        L; the start shape's length by default.

    Raises
    ------
    ValueError
        With the shapes, when an array does not fit, holds non-finite values, or when start or
        target has a segment longer than l0 (no plan can hold it).

    """
    N, T, d = dims
    start = _checked('start', start, (N, d), dims)
    target = _checked('target', target, (N, d), dims)
    if guide is None:
        guide = shapes.linear_interpolation(start, target, T)
    guide = _checked('guide', guide, (T, N, d), dims)
    if cable_length is None:
        cable_length = float(shapes.length(start))
    if not cable_length / (N - 1) >= MIN_SEGMENT:
        raise ValueError(f'the cable is {cable_length:.3e} m long: its {N - 1} segments would '
                         f'be shorter than {MIN_SEGMENT:.0e} m, too short to plan (a degenerate '
                         'cable)')
    if segment_length is None:
        segment_length = segment_length_bound(start, target, cable_length)
    for name, shape in (('start', start), ('target', target)):
        longest = shapes.segment_lengths(shape).max()
        if longest > segment_length * (1.0 + 1e-9):
            raise ValueError(
                f'{name} has a segment of {longest:.6f} m, longer than the segment length '
                f'bound {segment_length:.6f} m: no plan can hold it')
    return ScopeInstance(start, target, guide, float(segment_length), float(cable_length))
