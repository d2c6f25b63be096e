"""
What the planner sees of the cable: the latest current shape, its age, a tracker's ordering.

A current shape is kept as it came (a Path's bytes, a tracker's cloud) and read only when
planned from or compared with a plan: a tracker's 30-60 Hz cost nothing in between.
"""

import dataclasses
import threading
import typing

import numpy as np
from scope_ros.core import shapes
from scope_ros.core.request import FramedShape


@dataclasses.dataclass(frozen=True)
class Observation:
    """
    The latest current shape, as it came: decoded only when planned from.

    Attributes
    ----------
    message : object
        What the node received (a Path's bytes, or a tracker's point cloud).
    received_ns : int
        When, on the node's clock (ns).
    from_tracker : bool
        Whether it is a tracker's cloud, whose first point may be either end of the cable.

    """

    message: object
    received_ns: int
    from_tracker: bool = False


class StaleShape(ValueError):
    """The current shape is older than ``max_shape_age``."""


def oriented(points, last):
    """
    Return a tracker's points (M, 3) turned round if its ends are nearer ``last``'s other ends.

    A tracker may list the cable from either end; node 0 stays at the left gripper.
    """
    if last is None or len(points) < 2:
        return points
    kept = np.linalg.norm(points[0] - last[0]) + np.linalg.norm(points[-1] - last[-1])
    turned = np.linalg.norm(points[0] - last[-1]) + np.linalg.norm(points[-1] - last[0])
    return points[::-1].copy() if turned < kept else points


class Observations:
    """
    The latest current shape and how to read it.

    Parameters
    ----------
    decode : callable
        ``decode(observation) -> FramedShape``: reads a received current shape (the node's
        message conversion); raises ShapeError (a ValueError) for one that cannot be read.

    """

    def __init__(self, decode):
        self._decode = decode
        self._lock = threading.Lock()
        self._latest: typing.Optional[Observation] = None
        self._last_points = None

    def observe(self, message, received_ns, from_tracker=False):
        """Keep the latest current shape (decoded only when planned from)."""
        observation = Observation(message, received_ns, from_tracker)
        with self._lock:
            self._latest = observation

    @property
    def latest(self):
        """Return the latest :class:`Observation`, or None before the first."""
        with self._lock:
            return self._latest

    def newer_than(self, seen_ns):
        """Return the latest observation if it came after ``seen_ns`` (None: any), else None."""
        latest = self.latest
        if latest is None or (seen_ns is not None and latest.received_ns <= seen_ns):
            return None
        return latest

    def shape(self, remember=False):
        """
        Return the latest current shape as a FramedShape, or None before the first.

        A tracker's cloud is turned round to the order of the last shape planned from
        (``remember``: this one is planned from, and sets that order).
        """
        latest = self.latest
        if latest is None:
            return None
        shape = self._decode(latest)
        if latest.from_tracker:
            shape = FramedShape(shape.frame_id, oriented(shape.points, self._last_points))
        if remember:
            self._last_points = shape.points
        return shape

    def points(self, like):
        """Return the latest current shape as ``like`` (N, d) is: N nodes, its d coordinates."""
        nodes, dimension = np.shape(like)
        points = self.shape().points[:, :dimension]
        return points if len(points) == nodes else shapes.resample(points, nodes)

    def age(self, now_ns):
        """Return how old (s) the latest current shape is at ``now_ns``; None before the first."""
        latest = self.latest
        return None if latest is None else (now_ns - latest.received_ns) * 1e-9

    def check_fresh(self, max_shape_age, now_ns):
        """Raise :class:`StaleShape` if the current shape is older than ``max_shape_age`` (s)."""
        age = self.age(now_ns)
        if age is not None and max_shape_age is not None and age > max_shape_age:
            raise StaleShape(
                f'the current shape is {age:.2f} s old, beyond max_shape_age '
                f'{max_shape_age:.2f} s: is the cable still observed (current_shape published)?')
