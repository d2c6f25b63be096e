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


CABLE_MODELS = {'ideal': IdealCable}
"""Cable models by their ``cable_model`` parameter name."""
