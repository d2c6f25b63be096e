"""
Turning raw start and target points into a plannable request, or a specific refusal.

Nodes hand over the points they received; everything here is plain numpy, so every reason a
request is refused is tested without ROS.
"""

import dataclasses

import numpy as np
from scope_ros import shapes
from scope_ros.shapes import ShapeError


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


def prepare(start_points, target_points, num_points, length_tolerance):
    """
    Validate and resample a planning request.

    Parameters
    ----------
    start_points, target_points : array_like, shape (M, 3)
        The received points (x, y, z); M may differ between the two and from N.
    num_points : int
        N, the nodes to resample both shapes to.
    length_tolerance : float
        How much (m) the target's length may differ from the cable's.

    Returns
    -------
    PlanRequest

    Raises
    ------
    ShapeError
        With the reason: too few points, non-finite values, zero-length segments, or a target
        whose length differs from the cable's by more than ``length_tolerance``.

    """
    start = shapes.as_shape(start_points, name='current shape')
    target = shapes.as_shape(target_points, name='target shape')
    plane_z = float(start[0, 2]) if start.shape[1] == 3 else 0.0
    start = shapes.resample(start[:, :2], num_points)
    target = shapes.resample(target[:, :2], num_points)
    cable_length = float(shapes.length(start))
    target_length = float(shapes.length(target))
    difference = target_length - cable_length
    if abs(difference) > length_tolerance:
        raise ShapeError(
            f'target shape is {target_length:.4f} m long but the cable is {cable_length:.4f} m: '
            f'{"longer" if difference > 0 else "shorter"} by {abs(difference):.4f} m, beyond '
            f'length_tolerance {length_tolerance:.4f} m (an inextensible cable cannot reach it)')
    return PlanRequest(start=start, target=target, cable_length=cable_length,
                       plane_z=plane_z)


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
