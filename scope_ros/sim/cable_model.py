"""
Cable models for the mock gripper: how the cable's shape follows the grippers.

A model is told the two grippers' poses and, where a plan is being followed, the planned shape
at the grippers' progress; it returns the cable's shape (N, d). The ideal model takes the planned
shape; a physical model (an elastic rod) would find the equilibrium with the ends clamped and
may ignore the plan.
"""

import abc
import dataclasses

import numpy as np

from scope_ros.rod import BEND_STIFFNESS, relax, RodModel, STRETCH_STIFFNESS


@dataclasses.dataclass
class GripperPose:
    """A gripper's pose: position (d,) and yaw (rad) of the cable end it clamps."""

    position: np.ndarray
    yaw: float = 0.0


class CableModel(abc.ABC):
    """
    What the mock gripper needs of a cable model.

    Parameters
    ----------
    shape : array_like, shape (N, d)
        The cable's initial shape.

    """

    def __init__(self, shape):
        self._shape = np.array(shape, dtype=float)

    @property
    def shape(self):
        """Return the cable's current shape, an (N, d) array (a copy)."""
        return self._shape.copy()

    @abc.abstractmethod
    def update(self, left, right, planned_shape=None):
        """
        Move the cable for new gripper poses and return its shape (N, d).

        Parameters
        ----------
        left, right : GripperPose
            The poses of the grippers holding node 0 and node N-1.
        planned_shape : numpy.ndarray, shape (N, d), optional
            The plan's shape at the grippers' progress, when a plan is followed.

        """


class IdealCable(CableModel):
    """
    A cable that takes exactly the planned shape matching the grippers' progress.

    Without a plan it keeps its shape (the mock gripper moves only along plans it knows).
    """

    def update(self, left, right, planned_shape=None):
        """Take the planned shape if there is one (see base class)."""
        if planned_shape is not None:
            self._shape = np.array(planned_shape, dtype=float)
        return self.shape


class ElasticRod(CableModel):
    """
    A quasi-static discrete elastic rod (planar): the cable settles where its energy is least.

    Energy: ``0.5 K_s sum (|e_i| - l_s)^2 + 0.5 K_b sum (turning angle)^2`` (the energy-based
    baseline's model, :class:`scope_ros.rod.RodModel`; its stiffnesses are the defaults).
    Each gripper clamps its end segment: node 0 at the left gripper's position and node 1 one
    rest length along its yaw; node N-1 at the right gripper's position and node N-2 one rest
    length behind it along its yaw. Every update minimises the energy over the free nodes
    (L-BFGS-B, analytic gradient) warm-started from the previous shape, so the cable's history
    matters as it does for a real one.

    Parameters
    ----------
    shape : array_like, shape (N, 2)
        The initial shape; its length / (N - 1) is the rest length l_s.
    stretch_stiffness : float
        K_s * l_s (N); the baseline's 4.8491e3 by default.
    bend_stiffness : float
        K_b * l_s (N m^2); the baseline's 0.0447 by default.

    """

    def __init__(self, shape, stretch_stiffness=None, bend_stiffness=None):
        super().__init__(shape)
        if self._shape.shape[1] != 2 or len(self._shape) < 5:
            raise ValueError('the elastic rod is planar with at least 5 nodes; got a shape of '
                             f'{self._shape.shape}')
        self.rest_length = float(np.linalg.norm(np.diff(self._shape, axis=0), axis=1).sum()
                                 / (len(self._shape) - 1))
        self.rod = RodModel.published(
            self.rest_length,
            STRETCH_STIFFNESS if stretch_stiffness is None else stretch_stiffness,
            BEND_STIFFNESS if bend_stiffness is None else bend_stiffness)
        self._relax = relax

    def clamp(self, left, right):
        """Return the four clamped nodes (0, 1, N-2, N-1), shape (4, 2), for two gripper poses."""
        l_s = self.rest_length
        along_left = np.array([np.cos(left.yaw), np.sin(left.yaw)])
        along_right = np.array([np.cos(right.yaw), np.sin(right.yaw)])
        p0 = np.asarray(left.position, dtype=float)[:2]
        p_last = np.asarray(right.position, dtype=float)[:2]
        return np.array([p0, p0 + l_s * along_left, p_last - l_s * along_right, p_last])

    def update(self, left, right, planned_shape=None):
        """Clamp the ends to the grippers and settle the rest (the plan is not used)."""
        shape = self._shape.copy()
        shape[[0, 1, -2, -1]] = self.clamp(left, right)
        self._shape = self._relax(shape, self.rod, np.arange(2, len(shape) - 2))
        return self.shape


CABLE_MODELS = {'ideal': IdealCable, 'elastic_rod': ElasticRod}
"""Cable models by their ``cable_model`` parameter name."""
