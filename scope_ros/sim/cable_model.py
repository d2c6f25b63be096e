"""
Cable models for the mock gripper: how the cable's shape follows the grippers.

A model is told the two grippers' poses and, where a plan is being followed, the planned shape
at the grippers' progress; it returns the cable's shape (N, d). The ideal model takes the planned
shape; a physical model (an elastic rod) finds the equilibrium with the ends clamped and may
ignore the plan. :mod:`scope_ros.sim.cables` has them by name.
"""

import abc

import numpy as np

from scope_ros.core import shapes
from scope_ros.rod.clamped import ClampedRod, EquilibriumError


class CableModel(abc.ABC):
    """
    What the mock gripper needs of a cable model.

    Parameters
    ----------
    shape : array_like, shape (N, d)
        The cable's initial shape.

    """

    time = 0.0
    """Simulated seconds so far (a model that moves in time counts them)."""

    engine_warnings = 0
    """A physics engine's warnings so far (a model that has an engine counts them)."""

    def __init__(self, shape):
        self._shape = np.array(shape, dtype=float)

    @property
    def shape(self):
        """Return the cable's current shape, an (N, d) array (a copy)."""
        return self._shape.copy()

    def settle(self, most=0.0):
        """
        Hold the grippers still until the cable rests (at most ``most`` s); return its shape.

        A quasi-static model is at rest after every update.
        """
        return self.shape

    @abc.abstractmethod
    def update(self, poses, planned_shape=None, dt=0.0):
        """
        Move the cable for new gripper poses and return its shape (N, d).

        Parameters
        ----------
        poses : scope_ros.core.poses.GripperPoses
            The poses of the grippers holding node 0 and node N-1, now.
        planned_shape : numpy.ndarray, shape (N, d), optional
            The plan's shape at the grippers' progress, when a plan is followed.
        dt : float
            Seconds since the last update (a dynamic model moves the grippers over them; a
            quasi-static one settles at once).

        """


class IdealCable(CableModel):
    """
    A cable that takes the planned shape matching the grippers' progress, at its own length.

    A real cable does not shorten: where a plan's shape is shorter than the cable (SCOPE only
    forbids stretching), the cable takes up the slack in the plan's own bends
    (:func:`~scope_ros.core.shapes.at_length`: same ends, the offsets across the chord
    scaled). Without a plan it keeps its shape (the mock gripper moves only along plans it
    knows).
    """

    def __init__(self, shape):
        super().__init__(shape)
        self.cable_length = float(shapes.length(self._shape))

    def update(self, poses, planned_shape=None, dt=0.0):
        """Take the planned shape, at the cable's length, if there is one (see base class)."""
        if planned_shape is not None:
            self._shape = shapes.at_length(planned_shape, self.cable_length)
        return self.shape


class ElasticRod(CableModel):
    """
    A quasi-static discrete elastic rod (planar): the cable settles where its energy is least.

    The rod of :class:`scope_ros.rod.clamped.ClampedRod`: ``subdivisions`` links per cable
    segment, the baseline's stiffnesses per unit length by default, each gripper clamping one
    end segment of the cable (node 0 at the left gripper, node 1 one segment length along its
    yaw; node N-1 at the right gripper, node N-2 one segment behind it). Every update finds the
    equilibrium with Newton's method started from the previous one, so the cable's history (the
    branch it buckled into) matters as it does for a real one. The shape it reports is the
    cable's N nodes (every s-th node of the rod).

    Parameters
    ----------
    shape : array_like, shape (N, 2)
        The initial shape; its length is the rod's length.
    stretch_stiffness : float, optional
        k_s = K_s * l (N); the baseline's 4.8491e3 by default.
    bend_stiffness : float, optional
        k_b = K_b * l (N m^2); the baseline's 0.0447 by default.
    subdivisions : int
        Links per cable segment (1: the baseline's rod).

    """

    def __init__(self, shape, stretch_stiffness=None, bend_stiffness=None, subdivisions=1):
        super().__init__(shape)
        if self._shape.shape[1] != 2 or len(self._shape) < 5:
            raise ValueError('the elastic rod is planar with at least 5 nodes; got a shape of '
                             f'{self._shape.shape}')
        stiffness = {name: value for name, value in (('stretch_stiffness', stretch_stiffness),
                                                     ('bend_stiffness', bend_stiffness))
                     if value is not None}
        self.rod = ClampedRod(len(self._shape), float(shapes.length(self._shape)),
                              subdivisions, **stiffness)
        self.rest_length = self.rod.cable_length / (len(self._shape) - 1)
        self._nodes = self.rod.refine(self._shape)

    @property
    def nodes(self):
        """Return every node of the rod (M, 2) (a copy)."""
        return self._nodes.copy()

    def update(self, poses, planned_shape=None, dt=0.0):
        """
        Clamp the ends to the grippers and settle the rest (the plan is not used; quasi-static).

        Raises
        ------
        scope_ros.rod.clamped.EquilibriumError
            When no equilibrium is found at all; the cable keeps its last shape.

        """
        poses = poses.vector()
        # A real cable goes through every pose between the last and these: the rod is
        # followed along them in small increments, so that it stays on the branch it was on.
        before = self.rod.poses_of(self._shape)
        try:
            self._nodes = self.rod.follow(self._nodes, np.array([before, poses]))[-1]
        except EquilibriumError:
            # The branch ends in a fold on the way: the cable snaps, to where its energy
            # descends from the last shape clamped at the new poses.
            self._nodes = self.rod.equilibrium(self._nodes, poses).nodes
        self._shape = self.rod.coarse(self._nodes)
        return self.shape
