"""
The two grippers' poses: one type for one moment, a plan's steps, and a correction.

A gripper clamps one end segment of the cable: the left gripper node 0, its x axis along
p[1] - p[0]; the right gripper node N-1, its x axis along p[N-1] - p[N-2] (both pointing from
node 0 towards node N-1). :class:`GripperPoses` holds where the grippers are and how they are
turned, as positions and unit quaternions (x, y, z, w, ROS's order), with any number of
leading axes: ``(2, d)`` for one moment, ``(T, 2, d)`` for a plan. In the plane the rotation is
a yaw about z; the planar rod's coordinates (x, y, yaw of each gripper) are its ``vector``.
"""

import dataclasses

import numpy as np


def direction_quaternions(directions):
    """
    Return the quaternions (x, y, z, w) turning the x axis onto ``directions``, no roll.

    Yaw about z, then pitch about the new y axis (positive pitch tilts x down, ROS's REP 103).

    Parameters
    ----------
    directions : array_like, shape (..., 2) or (..., 3)
        Where each frame's x axis is to point (need not be unit length).

    Returns
    -------
    numpy.ndarray, shape (..., 4)

    Notes
    -----
    The half angles come from the cosines by the half-angle formulas, ``cos(a / 2) =
    sqrt((1 + cos a) / 2)``, with the sine's sign taken from the direction: the rotation of
    that yaw and pitch to rounding, without the trigonometric calls that took most of a plan's
    serialization. A zero direction is the identity, as ``atan2(0, 0) = 0`` makes it there.

    """
    v = np.asarray(directions, dtype=float)
    horizontal = np.hypot(v[..., 0], v[..., 1])
    cy, sy = _half_angle(v[..., 0], v[..., 1], horizontal)
    q = np.zeros(v.shape[:-1] + (4,))
    if v.shape[-1] < 3:                 # in the plane: yaw only, q = (0, 0, sin, cos)
        q[..., 2], q[..., 3] = sy, cy
        return q
    # Pitch is -atan2(z, horizontal), within [-pi/2, pi/2]: its cosine is never negative.
    cp, sp = _half_angle(horizontal, -v[..., 2], np.hypot(horizontal, v[..., 2]))
    q[..., 0], q[..., 1], q[..., 2], q[..., 3] = -sy * sp, cy * sp, sy * cp, cy * cp
    return q


def _half_angle(x, y, norm):
    """Return (cos, sin) of half the angle atan2(y, x), ``norm`` = hypot(x, y)."""
    with np.errstate(invalid='ignore', divide='ignore'):
        # A zero direction is the identity; a NaN one stays NaN (bad input is not hidden).
        cosine = np.clip(np.where(norm == 0.0, 1.0, x / norm), -1.0, 1.0)
        sine = np.where(norm == 0.0, 0.0, np.abs(y) / norm)
        # The larger of the two half-angle values is exact to rounding; the smaller, taken
        # the same way, would lose digits to 1 -+ cos, so it comes from sin = 2 sin/2 cos/2.
        big = np.sqrt(0.5 * (1.0 + np.abs(cosine)))
        small = 0.5 * sine / big
    half_cos, half_sin = np.where(cosine >= 0.0, big, small), np.where(cosine >= 0.0, small, big)
    # atan2(+-0, -x) = +-pi: the sign of a zero y chooses the half turn's sign, as copysign does.
    return half_cos, np.copysign(half_sin, y)


def yaw_quaternions(yaws):
    """Return the quaternions (..., 4) of rotations by ``yaws`` (rad) about z."""
    yaws = np.asarray(yaws, dtype=float)
    q = np.zeros(yaws.shape + (4,))
    q[..., 2], q[..., 3] = np.sin(0.5 * yaws), np.cos(0.5 * yaws)
    return q


def quaternion_x_axes(quaternions):
    """Return the unit vectors (..., 3) that quaternions (..., 4: x, y, z, w) turn x onto."""
    x, y, z, w = np.moveaxis(np.asarray(quaternions, dtype=float), -1, 0)
    return np.stack([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z),
                     2.0 * (x * z - w * y)], axis=-1)


def end_directions(trajectory):
    """
    Return the unit directions (..., 2, d) of the end segments the grippers clamp.

    Both point from node 0 towards node N-1: p[1] - p[0] and p[N-1] - p[N-2].
    """
    trajectory = np.asarray(trajectory, dtype=float)
    ends = np.stack([trajectory[..., 1, :] - trajectory[..., 0, :],
                     trajectory[..., -1, :] - trajectory[..., -2, :]], axis=-2)
    return ends / np.linalg.norm(ends, axis=-1, keepdims=True)


@dataclasses.dataclass(frozen=True, eq=False)
class GripperPoses:
    """
    Both grippers' poses: left (node 0) then right (node N-1), at one or many moments.

    Attributes
    ----------
    positions : numpy.ndarray, shape (..., 2, d)
        Where each gripper clamps its cable end (m).
    quaternions : numpy.ndarray, shape (..., 2, 4)
        How each gripper is turned: x, y, z, w; its x axis is along the end segment it clamps.

    """

    positions: np.ndarray
    quaternions: np.ndarray

    def __post_init__(self):
        """Refuse arrays that are not the poses of two grippers."""
        positions, quaternions = np.asarray(self.positions), np.asarray(self.quaternions)
        if (positions.ndim < 2 or positions.shape[-2] != 2 or positions.shape[-1] not in (2, 3)
                or quaternions.shape != positions.shape[:-1] + (4,)):
            raise ValueError(f'gripper poses are positions (..., 2, 2 or 3) and quaternions '
                             f'(..., 2, 4); got {positions.shape} and {quaternions.shape}')

    @classmethod
    def of(cls, shapes):
        """Return the poses that hold a shape (N, d) or a plan's shapes (T, N, d) at its ends."""
        shapes = np.asarray(shapes, dtype=float)
        positions = np.stack([shapes[..., 0, :], shapes[..., -1, :]], axis=-2)
        return cls.along(positions, end_directions(shapes))

    @classmethod
    def along(cls, positions, directions):
        """
        Return poses whose x axes point along ``directions`` (..., 2, d), at ``positions``.

        In the plane each orientation is the yaw of its direction. In space a direction leaves
        the roll about it open: one moment's is none (yaw, then pitch), and along a plan's
        steps (T, 2, 3) each orientation is the last one turned by the smallest rotation that
        takes the last direction to this one, so that a gripper never spins about the cable's
        end between steps (a yaw-then-pitch frame would, passing near the vertical).
        """
        positions = np.asarray(positions, dtype=float)
        directions = np.asarray(directions, dtype=float)
        quaternions = direction_quaternions(directions)
        if directions.shape[-1] == 3 and directions.ndim == 3:
            unit = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
            for t in range(1, len(unit)):
                quaternions[t] = _multiply(_shortest_turn(unit[t - 1], unit[t]),
                                           quaternions[t - 1])
        return cls(positions, quaternions)

    @classmethod
    def planar(cls, positions, yaws):
        """Return poses in the plane: positions (..., 2, 2) and yaws (..., 2) in rad."""
        return cls(np.asarray(positions, dtype=float), yaw_quaternions(yaws))

    @classmethod
    def from_vector(cls, vector):
        """Return planar poses from the rod's coordinates (..., 6): x, y, yaw of each gripper."""
        grid = np.asarray(vector, dtype=float).reshape(np.shape(vector)[:-1] + (2, 3))
        return cls.planar(grid[..., :2], grid[..., 2])

    @classmethod
    def stack(cls, poses):
        """Return a sequence of GripperPoses as one with a leading axis."""
        return cls(np.stack([p.positions for p in poses]),
                   np.stack([p.quaternions for p in poses]))

    @property
    def dimension(self):
        """Return d: 2 in the plane, 3 in space."""
        return self.positions.shape[-1]

    @property
    def directions(self):
        """Return each gripper's x axis (..., 2, d): the direction of the end it clamps."""
        return quaternion_x_axes(self.quaternions)[..., :self.dimension]

    @property
    def yaws(self):
        """Return each gripper's heading about z (..., 2), rad."""
        x, y, z, w = np.moveaxis(self.quaternions, -1, 0)
        return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def vector(self):
        """Return the planar rod's coordinates (..., 6): x, y, yaw of the left, then right."""
        grid = np.concatenate([self.positions[..., :2], self.yaws[..., None]], axis=-1)
        return grid.reshape(grid.shape[:-2] + (6,))

    def __len__(self):
        """Return the length of the leading axis (the steps of a plan's poses)."""
        return len(self.positions)

    def __getitem__(self, index):
        """Return the poses at ``index`` of the leading axes (a step, a slice of steps)."""
        return GripperPoses(self.positions[index], self.quaternions[index])

    def interpolate(self, other, fraction):
        """
        Return the poses ``fraction`` of the way (0 to 1) from these to ``other``.

        Positions move linearly; each rotation turns the short way round at a steady rate
        (spherical linear interpolation), as a gripper moved from one pose to the next does.
        """
        s = float(fraction)
        positions = (1.0 - s) * self.positions + s * other.positions
        return GripperPoses(positions, slerp(self.quaternions, other.quaternions, s))


def _multiply(a, b):
    """Return the products a b of quaternions (..., 4: x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    product = np.stack([aw * bx + ax * bw + ay * bz - az * by,
                        aw * by - ax * bz + ay * bw + az * bx,
                        aw * bz + ax * by - ay * bx + az * bw,
                        aw * bw - ax * bx - ay * by - az * bz], axis=-1)
    return product / np.linalg.norm(product, axis=-1, keepdims=True)


def _shortest_turn(before, after):
    """Return the quaternions (..., 4) of the smallest rotations taking ``before`` to ``after``."""
    cross = np.cross(before, after)
    dot = np.sum(before * after, axis=-1, keepdims=True)
    q = np.concatenate([cross, 1.0 + dot], axis=-1)
    opposite = q[..., 3] < 1e-12
    if np.any(opposite):
        # A half turn: about any axis across the direction.
        across = np.cross(before, [1.0, 0.0, 0.0])
        across = np.where(np.linalg.norm(across, axis=-1, keepdims=True) < 1e-6,
                          np.cross(before, [0.0, 1.0, 0.0]), across)
        q[opposite] = np.concatenate([across, np.zeros(across.shape[:-1] + (1,))],
                                     axis=-1)[opposite]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def slerp_vectors(a, b, fraction):
    """Return unit vectors ``fraction`` of the way from unit ``a`` to ``b`` on great circles."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return _great_circle(a, b, np.sum(a * b, axis=-1, keepdims=True), fraction)


def slerp(a, b, fraction):
    """Return unit quaternions ``fraction`` of the way from ``a`` to ``b``, the short way."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0.0, -b, b)                  # q and -q are one rotation: the short way
    return _great_circle(a, b, np.abs(dot), fraction)


def _great_circle(a, b, dot, fraction):
    """Return the unit vectors ``fraction`` of the way along the great circles from a to b."""
    angle = np.arccos(np.clip(dot, -1.0, 1.0))
    sine = np.sin(angle)
    with np.errstate(invalid='ignore', divide='ignore'):
        wa = np.where(sine > 1e-12, np.sin((1.0 - fraction) * angle) / sine, 1.0 - fraction)
        wb = np.where(sine > 1e-12, np.sin(fraction * angle) / sine, fraction)
    v = wa * a + wb * b
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
