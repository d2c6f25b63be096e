"""
Feedback during execution: telling when the cable has left its plan.

A ``scope_physical`` plan is a sequence of equilibria of the planner's rod, so a cable that
follows its grippers takes, at every moment, a shape near the plan's shape for that moment. A
real cable may not: friction holds its middle while the grippers compress it and it buckles into
the next mode (a W for a bump), or a straight start snaps to the other side. Carrying on from
there reaches the wrong shape, and no small correction of the final poses brings it back: the
model must plan its way out from the shape the cable is in.

:class:`PlanMonitor` compares each observed shape with the planned shapes near its moment and
says when the cable has left the plan. It allows for any lag (a cable on a table trails its
grippers, and grippers slower than the plan's schedule trail it): the deviation is the mean
node distance to the nearest of the planned shapes up to one step beyond the step the grippers
are heading for, and it must stay above the threshold for ``CONFIRM`` observations in a row (a
single bad frame of the tracker is not a departure). A cable that has left its plan is in none
of its shapes. It is ROS-free: the node, and the benchmark, feed it observations.
"""

import dataclasses
import math

import numpy as np

CONFIRM = 3
"""Observations in a row beyond the threshold that make a departure (0.1 s at 30 Hz)."""


@dataclasses.dataclass(frozen=True)
class Departure:
    """
    The cable has left its plan.

    Attributes
    ----------
    step : int
        The step the grippers were heading for.
    deviation : float
        Mean node distance (m) from the observed shape to the nearest planned shape near then.
    time : float
        When it was seen (s, the observations' clock).

    """

    step: int
    deviation: float
    time: float


class PlanMonitor:
    """
    Watch a plan being executed; tell when the observed cable leaves it.

    Parameters
    ----------
    trajectory : array_like, shape (T, N, 2)
        The planned shapes; step k is due at ``began + k * step_duration``.
    began : float
        When step 0 was due (s).
    step_duration : float
        Seconds per planned step.
    threshold : float
        Mean node distance (m) beyond which the cable has left the plan.

    Attributes
    ----------
    deviation : float
        The last observation's deviation (m; nan before the first).
    largest : float
        The largest deviation seen (m).

    """

    def __init__(self, trajectory, began, step_duration, threshold):
        self.trajectory = np.asarray(trajectory, dtype=float)[..., :2]
        self.began = float(began)
        self.step_duration = float(step_duration)
        self.threshold = float(threshold)
        self.deviation = np.nan
        self.largest = 0.0
        self._beyond = 0

    def heading_for(self, now):
        """Return the step the grippers are heading for at ``now`` (clamped to the plan)."""
        last = len(self.trajectory) - 1
        return min(last, max(0, math.ceil((float(now) - self.began) / self.step_duration)))

    def observe(self, now, shape):
        """Take an observed shape (N, 2) at ``now``; return a :class:`Departure`, or None."""
        step = self.heading_for(now)
        near = self.trajectory[:step + 2]
        shape = np.asarray(shape, dtype=float)[:, :2]
        distances = np.linalg.norm(near - shape[None], axis=-1).mean(axis=1)
        self.deviation = float(distances.min())
        self.largest = max(self.largest, self.deviation)
        self._beyond = self._beyond + 1 if self.deviation > self.threshold else 0
        if self._beyond >= CONFIRM:
            return Departure(step, self.deviation, float(now))
        return None
