"""
Turning raw start and target points into a plannable request, or a specific refusal.

Nodes hand over the points they received; everything here is plain numpy, so every reason a
request is refused is tested without ROS.
"""

import dataclasses

import numpy as np
from scope_ros.core import shapes
from scope_ros.core.shapes import Fault, ShapeError


@dataclasses.dataclass(frozen=True)
class FramedShape:
    """A shape as a message gave it: its frame ('' for unknown) and its points (M, 3)."""

    frame_id: str
    points: np.ndarray


@dataclasses.dataclass
class PlanRequest:
    """
    A validated request: start and target resampled to N nodes.

    Attributes
    ----------
    start, target : numpy.ndarray, shape (N, d)
        Resampled shapes in the planning dimension d.
    cable_length : float
        L (m): the resampled start shape's length.
    plane_z : float
        The plane's z in 2D (the start's z), used when converting back to 3D messages.

    """

    start: np.ndarray
    target: np.ndarray
    cable_length: float
    plane_z: float = 0.0


def prepare(start_points, target_points, num_points, length_tolerance, planar_tolerance=1e-3,
            start_frame='', target_frame='', dimension=2, cable_length=None):
    """
    Validate and resample a planning request.

    Parameters
    ----------
    start_points : array_like, shape (M, 3)
        The cable's current points (x, y, z).
    target_points : array_like, shape (K, 3)
        The target's points (x, y, z); K may differ from M and from N.
    num_points : int
        N. A shape of another number of points is resampled to N nodes at equal arc length; a
        shape of N points is taken as the cable's nodes, as it is.
    length_tolerance : float
        How much (m) the target's length may differ from the cable's.
    planar_tolerance : float
        How far (m) any z may be from the cable's plane (the current shape's first z).
    start_frame : str
        The current shape's frame; '' for unknown.
    target_frame : str
        The target's frame; '' takes the current shape's.
    dimension : int
        2: plan in the cable's plane (x, y; points off it are refused); 3: plan in space.
    cable_length : float, optional
        L (m), the cable's length as known; the resampled current shape's length by default
        (a shape observed compressed would shrink the cable).

    Returns
    -------
    PlanRequest

    Raises
    ------
    ShapeError
        With the reason: too few points, non-finite values, zero-length segments, frames that
        differ, points off the plane, or a target whose length differs from the cable's by more
        than ``length_tolerance``.

    """
    if target_frame and start_frame and target_frame != start_frame:
        raise ShapeError(f"target shape is in frame '{target_frame}' but the current shape in "
                         f"'{start_frame}': send the target in the cable's frame", Fault.FRAME)
    start = shapes.as_shape(start_points, name='current shape')
    target = shapes.as_shape(target_points, name='target shape')
    if start.shape[1] != target.shape[1]:
        raise ShapeError(
            f'the current shape has {start.shape[1]} coordinates per point but the target shape '
            f'{target.shape[1]}: send both as (x, y) or both as (x, y, z)', Fault.ARRAY)
    if dimension == 3:
        start, target = (np.column_stack([p, np.zeros(len(p))]) if p.shape[1] == 2 else p
                         for p in (start, target))
        start, target = _to_nodes(start, num_points), _to_nodes(target, num_points)
        return _checked_length(start, target, length_tolerance, 0.0, cable_length)
    plane_z = 0.0
    if start.shape[1] == 3:
        plane_z = float(start[0, 2])
        for name, shape in (('current shape', start), ('target shape', target)):
            off = np.abs(shape[:, 2] - plane_z)
            if off.max() > planar_tolerance:
                worst = int(np.argmax(off))
                raise ShapeError(
                    f"{name} leaves the cable's plane z = {plane_z:.4f} m: point {worst} is "
                    f'at z = {shape[worst, 2]:.4f} m, {off[worst]:.4f} m off (planar_tolerance '
                    f'{planar_tolerance:.4f} m; planning is 2D)', Fault.OFF_PLANE)
    start = _to_nodes(start[:, :2], num_points)
    target = _to_nodes(target[:, :2], num_points)
    return _checked_length(start, target, length_tolerance, plane_z, cable_length)


def _checked_length(start, target, length_tolerance, plane_z, cable_length=None):
    cable_length = float(shapes.length(start) if cable_length is None else cable_length)
    target_length = float(shapes.length(target))
    difference = target_length - cable_length
    if abs(difference) > length_tolerance:
        raise ShapeError(
            f'target shape is {target_length:.4f} m long but the cable is {cable_length:.4f} m: '
            f'{"longer" if difference > 0 else "shorter"} by {abs(difference):.4f} m, beyond '
            f'length_tolerance {length_tolerance:.4f} m (an inextensible cable cannot reach it)',
            Fault.LENGTH)
    return PlanRequest(start=start, target=target, cable_length=cable_length,
                       plane_z=plane_z)


NODE_SPACING = 1e-3
"""An N-point input is taken as the nodes only if no segment is shorter than this times the
mean: a near-duplicate point would set a gripper's yaw from a tiny segment and stretch the
others."""


def _to_nodes(points, num_points):
    # A shape that already has N nodes is the cable's own nodes (e.g. a shape measured or
    # simulated mid-motion, unevenly spaced): resampling it would move material points along it.
    if len(points) == num_points:
        lengths = shapes.segment_lengths(points)
        if lengths.min() >= NODE_SPACING * lengths.mean():
            return points.copy()
    return shapes.resample(points, num_points)


def points_from_flat(values, dimension=2, name='points'):
    """
    Reshape a flat list [x0, y0, x1, y1, ...] into an (N, dimension) array.

    Raises
    ------
    ValueError
        If the list's length is not a multiple of ``dimension``.

    """
    values = np.asarray(values, dtype=float)
    if values.size % dimension:
        raise ValueError(
            f'{name} holds {values.size} numbers, not a multiple of {dimension} coordinates')
    return values.reshape(-1, dimension)
