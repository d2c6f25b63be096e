"""
Cable shapes as arrays: lengths, tangents, resampling, interpolation, their distances.

A shape is an array of shape (N, d): N nodes of a polyline in d dimensions (d = 2 in the
paper, 3 in space). A trajectory is an array of shape (T, N, d): T shapes in time order.
Nothing here imports ROS.
"""

import enum
import typing

import numpy as np


class Fault(enum.Enum):
    """What is wrong with a shape or a request that cannot be planned from."""

    ARRAY = 'array'
    """Not an (N, 2) or (N, 3) array, or start and target of different dimensions."""
    TOO_FEW_POINTS = 'too_few_points'
    NOT_FINITE = 'not_finite'
    DUPLICATE_POINTS = 'duplicate_points'
    """A zero-length segment."""
    FRAME = 'frame'
    """Start and target in different frames, or a message's poses in another frame."""
    OFF_PLANE = 'off_plane'
    """A point beyond planar_tolerance of the cable's plane (planning in 2D)."""
    LENGTH = 'length'
    """A target longer or shorter than the cable beyond length_tolerance."""
    UNREADABLE = 'unreadable'
    """A message that cannot be read as a shape."""


class ShapeError(ValueError):
    """
    A shape that cannot be planned from; ``fault`` says what kind of problem it is.

    The message is for people; clients and tests match the :class:`Fault`.
    """

    def __init__(self, message, fault=Fault.ARRAY):
        super().__init__(message)
        self.fault = fault


class Distance(typing.NamedTuple):
    """How far apart two shapes are, node by node (m): the mean and the worst node's."""

    mean: float
    worst: float


def as_shape(points, name='shape', min_points=3):
    """
    Return ``points`` as a float (N, d) array after checking it can be planned from.

    Parameters
    ----------
    points : array_like, shape (N, d)
        Node positions.
    name : str
        What the points are (``'start'``, ``'target'`` ...), used in error messages.
    min_points : int
        Fewest nodes accepted.

    Returns
    -------
    numpy.ndarray, shape (N, d)

    Raises
    ------
    ShapeError
        If the array is not 2-D, has fewer than ``min_points`` nodes, holds NaN or infinite
        values, or has a zero-length segment.

    """
    shape = np.asarray(points, dtype=float)
    if shape.ndim != 2 or shape.shape[1] not in (2, 3):
        raise ShapeError(f'{name} must be an (N, 2) or (N, 3) array, got shape {shape.shape}')
    if shape.shape[0] < min_points:
        raise ShapeError(
            f'{name} has {shape.shape[0]} points; at least {min_points} are needed',
            Fault.TOO_FEW_POINTS)
    if not np.all(np.isfinite(shape)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(shape), axis=1))[0])
        raise ShapeError(f'{name} has a non-finite coordinate at point {bad}: {shape[bad]}',
                         Fault.NOT_FINITE)
    lengths = segment_lengths(shape)
    if np.any(lengths <= 0.0):
        bad = int(np.flatnonzero(lengths <= 0.0)[0])
        raise ShapeError(
            f'{name} has a zero-length segment between points {bad} and {bad + 1} '
            '(duplicate consecutive points)', Fault.DUPLICATE_POINTS)
    return shape


def segments(shape):
    """
    Segment vectors ``p[i+1] - p[i]`` of a shape (N, d) or trajectory (T, N, d).

    Returns
    -------
    numpy.ndarray, shape (..., N - 1, d)

    """
    shape = np.asarray(shape, dtype=float)
    return np.diff(shape, axis=-2)


def segment_lengths(shape):
    """
    Length of every segment of a shape (N, d) or of every shape of a trajectory (T, N, d).

    Returns
    -------
    numpy.ndarray, shape (..., N - 1)

    """
    return np.linalg.norm(segments(shape), axis=-1)


def length(shape):
    """
    Polyline length of a shape (N, d), or of each shape of a trajectory (T, N, d).

    Returns
    -------
    float or numpy.ndarray, shape (T,)

    """
    return segment_lengths(shape).sum(axis=-1)


def length_error(shape, cable_length):
    """
    Length error ``| L - sum_i |p[i+1] - p[i]| |`` of a shape or of each shape of a trajectory.

    Parameters
    ----------
    shape : array_like, shape (N, d) or (T, N, d)
        A shape or a trajectory.
    cable_length : float
        The cable's length L.

    Returns
    -------
    float or numpy.ndarray, shape (T,)

    """
    return np.abs(cable_length - length(shape))


def tangents(shape):
    """
    Return the unit tangent at each node: segment directions, averaged inside.

    The end nodes take their end segment's direction, interior nodes the normalised sum of their
    two segments' directions; a node with no direction gets a zero vector.

    Parameters
    ----------
    shape : array_like, shape (..., N, d)
        A shape, or a trajectory of shapes.

    Returns
    -------
    numpy.ndarray, shape (..., N, d)

    """
    def normalised(vectors):
        # A zero vector (duplicate points, a hairpin) has no direction: it stays zero.
        norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
        with np.errstate(invalid='ignore'):     # non-finite input stays non-finite
            return np.divide(vectors, norm, out=np.zeros_like(vectors), where=norm > 0.0)

    shape = np.asarray(shape, dtype=float)
    if shape.shape[-2] < 2:
        return np.zeros_like(shape)
    unit = normalised(segments(shape))
    return normalised(np.concatenate([unit[..., :1, :], unit[..., :-1, :] + unit[..., 1:, :],
                                      unit[..., -1:, :]], axis=-2))


def end_yaws(shape):
    """
    Yaw (rad) of the two end segments, both pointing from node 0 towards node N-1.

    Parameters
    ----------
    shape : array_like, shape (N, d) or (T, N, d)
        A shape or a trajectory.

    Returns
    -------
    tuple of (float or numpy.ndarray)
        ``(yaw of p[1] - p[0], yaw of p[N-1] - p[N-2])``, each of shape () or (T,).

    """
    seg = segments(shape)
    first = seg[..., 0, :]
    last = seg[..., -1, :]
    return (np.arctan2(first[..., 1], first[..., 0]),
            np.arctan2(last[..., 1], last[..., 0]))


def resample(shape, num_points):
    """
    Resample a polyline to ``num_points`` nodes at equal arc length along it.

    The first and last points are kept; the nodes in between lie on the input polyline. For a
    long input (e.g. 100,000 points) this costs O(M + num_points) in time and memory.

    Parameters
    ----------
    shape : array_like, shape (M, d)
        A polyline with no zero-length segment (see :func:`as_shape`).
    num_points : int
        N, the number of nodes wanted (at least 2).

    Returns
    -------
    numpy.ndarray, shape (num_points, d)

    """
    shape = np.asarray(shape, dtype=float)
    if num_points < 2:
        raise ValueError(f'num_points must be at least 2, got {num_points}')
    arc = np.concatenate([[0.0], np.cumsum(segment_lengths(shape))])
    wanted = np.linspace(0.0, arc[-1], num_points)
    # searchsorted finds the segment each wanted arc length falls in; clipping keeps the last
    # node on the last segment.
    index = np.clip(np.searchsorted(arc, wanted, side='right') - 1, 0, len(shape) - 2)
    fraction = (wanted - arc[index]) / (arc[index + 1] - arc[index])
    out = shape[index] + fraction[:, None] * (shape[index + 1] - shape[index])
    out[0], out[-1] = shape[0], shape[-1]
    return out


def at_length(shape, cable_length):
    """
    Return a shape ``cable_length`` long with the same ends: its bends deepened or flattened.

    The offsets of the nodes across the chord (first to last node) are scaled by one factor,
    found by root-finding, so a compressed shape takes up its slack the way its bends
    already go; along the chord nothing moves. Each segment's length grows with the factor,
    so the factor is unique. A shape that has no bend (all nodes on the chord) or whose
    length cannot be reached this way is returned unchanged.

    Parameters
    ----------
    shape : array_like, shape (N, d)
        The shape.
    cable_length : float
        The length wanted (m).

    Returns
    -------
    numpy.ndarray, shape (N, d)

    """
    from scipy.optimize import brentq
    shape = np.array(shape, dtype=float)
    chord = shape[-1] - shape[0]
    span = float(np.linalg.norm(chord))
    relative = shape - shape[0]
    if span > 0.0:
        along = np.outer(relative @ chord / span**2, chord)
    else:                           # a closed loop: scale the whole shape about its ends
        along = np.zeros_like(relative)
    across = relative - along

    def excess(factor):
        return length(shape[0] + along + factor * across) - cable_length

    if (abs(excess(1.0)) <= 4 * np.finfo(float).eps * cable_length
            or not np.any(np.abs(across) > 0.0) or excess(0.0) > 0.0):
        return shape
    high = 1.0
    while excess(high) < 0.0:
        high *= 2.0
        if high > 1e12:
            return shape
    factor = brentq(excess, 0.0, high, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    out = shape[0] + along + factor * across
    out[0], out[-1] = shape[0], shape[-1]           # exactly where the grippers hold them
    return out


def linear_interpolation(start, target, num_steps):
    """
    Linear interpolation ``g[t] = (1 - t/(T-1)) start + t/(T-1) target``.

    Parameters
    ----------
    start : array_like, shape (N, d)
        The shape at t = 0.
    target : array_like, shape (N, d)
        The shape at t = T - 1.
    num_steps : int
        T, the number of shapes including start and target (at least 2).

    Returns
    -------
    numpy.ndarray, shape (T, N, d)

    """
    start = np.asarray(start, dtype=float)
    target = np.asarray(target, dtype=float)
    s = np.linspace(0.0, 1.0, num_steps)[:, None, None]
    return (1.0 - s) * start[None] + s * target[None]


def shape_error(shape, reference):
    """
    Node-by-node distance between two shapes: (mean, max) over nodes.

    Parameters
    ----------
    shape : array_like, shape (N, d)
        The shape measured.
    reference : array_like, shape (N, d)
        The shape it is compared with.

    Returns
    -------
    Distance
        ``(mean, worst)`` over the nodes.

    """
    distance = np.linalg.norm(np.asarray(shape) - np.asarray(reference), axis=-1)
    return Distance(float(distance.mean()), float(distance.max()))


def smoothness(trajectory):
    r"""
    Return the smoothness S of a trajectory (T, N, d): summed squared node displacements.

    .. math:: S = \sum_{t=0}^{T-2} \sum_{i=0}^{N-1} \| p[t+1, i] - p[t, i] \|^2

    Returns
    -------
    float

    """
    return float(np.sum(np.diff(np.asarray(trajectory, dtype=float), axis=0) ** 2))


def shape_at(trajectory, progress):
    """Interpolate a trajectory (T, N, d) at a fractional step ``progress`` in [0, T-1]."""
    last = trajectory.shape[0] - 1
    progress = float(np.clip(progress, 0.0, last))
    k = min(int(np.floor(progress)), last - 1)
    s = progress - k
    return (1.0 - s) * trajectory[k] + s * trajectory[k + 1]
