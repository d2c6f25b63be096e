r"""
An elastic rod in space, held by two grippers and hanging under its own weight.

The planar rod (:mod:`scope_ros.rod.clamped`) in three dimensions, with gravity
(docs/method.md, section 10):

.. math::

    E = \tfrac12 K_s \sum_j (|e_j| - l_r)^2 + K_b \sum_i (1 - t_i \cdot t_{i+1})
        - \sum_p m_p\, g \cdot x_p, \qquad K_s = k_s / l_r,\; K_b = k_b / l_r

with the same stiffnesses (k_s = EA, k_b = EI), t the links' unit tangents, and node masses
m_p = rho l_r (half at the two end nodes: the link masses lumped at their nodes) under a gravity
vector g (-9.81 m/s^2 along z by default). Each gripper clamps one end segment of the cable: the
left holds nodes 0..s along the direction it clamps from its position, the right nodes
M-1-s..M-1 ending at its position, as in the plane.

What is modelled, and what not: bending, stretch (a real cable's EA, so that a plan cannot
reach a shape by pulling) and gravity. Twist is not: the rod is isotropic and untwisted, so a
gripper's roll about the cable's end does not change its shape, and a gripper's pose is its
position and the direction of the end it clamps (five numbers; the poses are written as twelve:
two positions and two directions of any length, so that no angle has a pole). That is the
independent judge's model too (MuJoCo's flexcomp has no twist: its clamps leave the roll free),
and the planner's grippers add none: their orientations are carried along their directions by
the smallest turn (:class:`scope_ros.core.poses.GripperPoses`). A cable with a twist stiffness,
rolled by its grippers, would take other shapes (a plectoneme is the extreme); see
docs/planning-methods.md.
"""

import numpy as np

from scope_ros.core.motion import YAW_LENGTH
from scope_ros.core.poses import GripperPoses
from scope_ros.rod import banded, kernel3d
from scope_ros.rod.clamped import ClampedRod

GRAVITY = np.array([0.0, 0.0, -9.81])
"""The gravity vector (m/s^2): down along z."""

LINEAR_DENSITY = 0.05
"""The cable's mass per length (kg/m) by default: a thin power or USB cable's."""


class HangingRod(ClampedRod):
    """
    The rod of a cable of ``num_points`` nodes and length ``cable_length``, in space.

    Parameters
    ----------
    num_points, cable_length, subdivisions, stretch_stiffness, bend_stiffness
        As :class:`~scope_ros.rod.clamped.ClampedRod`'s.
    linear_density : float
        rho (kg/m).
    gravity : array_like, shape (3,)
        g (m/s^2).

    """

    kernel = kernel3d
    dimension = 3
    coordinates = kernel3d.COORDINATES

    def __init__(self, num_points, cable_length, subdivisions=1, stretch_stiffness=None,
                 bend_stiffness=None, linear_density=LINEAR_DENSITY, gravity=GRAVITY):
        options = {name: value for name, value in (('stretch_stiffness', stretch_stiffness),
                                                   ('bend_stiffness', bend_stiffness))
                   if value is not None}
        super().__init__(num_points, cable_length, subdivisions, **options)
        if not linear_density > 0.0:
            raise ValueError(f'linear_density must be positive, got {linear_density}')
        self.linear_density = float(linear_density)
        self.gravity = np.array(gravity, dtype=float).reshape(3)
        self.masses = np.full(self.size, self.linear_density * self.rest)
        self.masses[[0, -1]] *= 0.5
        weight = self.linear_density * float(np.linalg.norm(self.gravity)) * self.cable_length
        # A node's force tolerance: the planar one, or a millionth of the cable's weight.
        self.tolerance = max(self.tolerance, 1e-9 * weight)

    @property
    def physics(self):
        """Return the kernel's physical arguments: stiffnesses, node masses, gravity."""
        return self.k_s, self.k_b, self.masses, self.gravity

    @property
    def node_weight(self):
        """Return an inner node's weight, m |g| (N)."""
        return self.linear_density * self.rest * float(np.linalg.norm(self.gravity))

    @property
    def stability_unit(self):
        """
        Return the stability margin's unit (N/m): EI / L^3, or the weight's, if it is less.

        A hanging cable's softest mode is its swing about the line through its grippers,
        held by its weight, not its bending: a node's weight over the cable's length, m |g| /
        L, is its stiffness's scale (the swing's margin is m |g| over the distance of the
        nodes from that line, two to six of it). In EI / L^3 a soft cable's healthy swing would
        read as about to snap.
        """
        return min(self.bend_stiffness / self.cable_length ** 3,
                   self.node_weight / self.cable_length)

    @property
    def stability_unit_name(self):
        """Return the stability unit's name: EI/L^3, or the weight's, m g/L, where less."""
        return ('EI/L^3' if self.bend_stiffness / self.cable_length ** 3
                <= self.node_weight / self.cable_length else 'm g/L')

    @property
    def weight_ratio(self):
        """Return EI / (rho |g| L^3): bending against weight (small: the cable hangs)."""
        return self.bend_stiffness / (self.linear_density * float(np.linalg.norm(self.gravity))
                                      * self.cable_length ** 3)

    def weight_sensitivity(self, equilibrium):
        """
        Return d(nodes)/d(rho), (M, 3) in m per kg/m, at an equilibrium: the weight's lever.

        Only the weight depends on rho: the free nodes' gradient is elastic - rho l_r g, so
        H_ff dx_f/d rho = l_r g, one banded solve on the equilibrium's own factor (the clamped
        nodes do not move). With the pose sensitivities it is what a Broyden-type update needs
        to correct the poses and the stiffness-to-weight ratio EI / (rho g L^3) together (at a
        fixed EI, d rho / d ratio = -rho / ratio).
        """
        free = self.free
        rhs = np.tile(self.rest * self.gravity, free.stop - free.start)
        banded.solve(equilibrium.factor, rhs)
        out = np.zeros((self.size, 3))
        out[free] = rhs.reshape(-1, 3)
        return out

    # --- poses ------------------------------------------------------------------------------

    @property
    def pose_scale(self):
        """Return each pose coordinate's length (12,): metres; a direction's as YAW_LENGTH L."""
        turn = YAW_LENGTH * self.cable_length
        return np.array([1.0, 1.0, 1.0, turn, turn, turn] * 2)

    def still(self, poses, threshold):
        """
        Return which pose coordinates (12,) hardly move from first to last of ``poses``.

        A position's coordinate moved by less than ``threshold`` (m); a direction's three
        where it turned by less than ``threshold`` over YAW_LENGTH L (its scale): a direction
        is still or not as a whole, as one of its components goes out and back as it turns.
        """
        poses = np.asarray(poses, dtype=float)
        net = np.abs(poses[-1] - poses[0]) < threshold
        for offset in (3, 9):
            first, last = poses[0, offset:offset + 3], poses[-1, offset:offset + 3]
            cosine = first @ last / (np.linalg.norm(first) * np.linalg.norm(last))
            turn = np.arccos(np.clip(cosine, -1.0, 1.0)) * self.pose_scale[offset]
            net[offset:offset + 3] = turn < threshold
        return net

    @staticmethod
    def moves(poses):
        """Return the poses' moves from step to step (T - 1, 12)."""
        return np.diff(np.asarray(poses, dtype=float), axis=0)

    @staticmethod
    def normalized(poses):
        """Return poses (..., 12) with both directions of unit length (only theirs counts)."""
        poses = np.array(poses, dtype=float)
        for offset in (3, 9):
            part = poses[..., offset:offset + 3]
            poses[..., offset:offset + 3] = part / np.linalg.norm(part, axis=-1, keepdims=True)
        return poses

    @staticmethod
    def poses_of(shape):
        """Return the clamps (12,) that hold a cable shape (N, 3) as it is: ends, end tangents."""
        shape = np.asarray(shape, dtype=float)
        first, last = shape[1] - shape[0], shape[-1] - shape[-2]
        return np.concatenate([shape[0], first / np.linalg.norm(first),
                               shape[-1], last / np.linalg.norm(last)])

    @staticmethod
    def coordinates_of(poses):
        """Return the clamps (..., 12) of GripperPoses in space (their x axes' directions)."""
        positions, directions = poses.positions, poses.directions
        return np.concatenate([positions[..., 0, :], directions[..., 0, :],
                               positions[..., 1, :], directions[..., 1, :]], axis=-1)

    @staticmethod
    def gripper_poses(coordinates):
        """
        Return the GripperPoses (T, 2, 3) of the clamps (T, 12) of a plan.

        Each gripper's x axis along its clamped direction; its roll carried from step to step
        by the smallest turn (the rod has no twist: the roll is the robot's to keep).
        """
        coordinates = np.asarray(coordinates, dtype=float)
        positions = np.stack([coordinates[..., 0:3], coordinates[..., 6:9]], axis=-2)
        directions = np.stack([coordinates[..., 3:6], coordinates[..., 9:12]], axis=-2)
        return GripperPoses.along(positions, directions)

    def between(self, poses_from, poses_to, fraction):
        """Return the poses ``fraction`` of the way (as :meth:`follow`: coordinates linearly)."""
        poses_from = np.asarray(poses_from, dtype=float)
        return poses_from + fraction * (np.asarray(poses_to, dtype=float) - poses_from)

    def clamp(self, nodes, poses):
        """Return a copy of the nodes (..., M, 3), both clamped end segments set by ``poses``."""
        nodes = np.array(nodes, dtype=float)
        poses = np.asarray(poses, dtype=float)
        s, l_r = self.subdivisions, self.rest
        steps = l_r * np.arange(s + 1)[:, None]                          # (s+1, 1)
        left = poses[..., None, 3:6] / np.linalg.norm(poses[..., None, 3:6], axis=-1,
                                                      keepdims=True)
        right = poses[..., None, 9:12] / np.linalg.norm(poses[..., None, 9:12], axis=-1,
                                                        keepdims=True)
        nodes[..., :s + 1, :] = poses[..., None, 0:3] + steps * left
        nodes[..., self.size - 1 - s:, :] = poses[..., None, 6:9] - steps[::-1] * right
        return nodes

    def substeps(self, poses, increment):
        """Return, per pose, the increments the move to it takes (none to the first)."""
        poses = np.asarray(poses, dtype=float).reshape(len(poses), 2, 6)
        moves = np.linalg.norm(np.diff(poses[:, :, :3], axis=0), axis=-1)       # (T-1, 2)
        units = poses[:, :, 3:] / np.linalg.norm(poses[:, :, 3:], axis=-1, keepdims=True)
        cosine = np.clip(np.sum(units[1:] * units[:-1], axis=-1), -1.0, 1.0)
        # The clamped node farthest from a gripper is s rest lengths along its direction.
        farthest = moves + np.arccos(cosine) * self.subdivisions * self.rest
        counts = np.ceil(farthest.max(axis=1) / increment).astype(np.int64)
        return np.concatenate([[0], np.maximum(counts, 1)])
