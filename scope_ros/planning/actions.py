"""
What the closed loop asks for: each action a frozen dataclass, carried out by its driver.

The planner node turns them into messages, timers and calls of its solver thread; the offline
runner (:mod:`scope_ros.planning.simulation`) into moves of a simulated robot on a simulated
clock. Neither decides anything: the decisions are :class:`~scope_ros.planning.loop.ClosedLoop`'s.
"""

import dataclasses
import enum
import typing

from scope_ros.core.poses import GripperPoses
from scope_ros.planning.reports import Channel, Level, planned_report, Report
from scope_ros.planning.requests import inexact


class Announce(enum.Enum):
    """How a plan sent is announced."""

    STATUS = 'status'
    """A target's plan: its one plan status."""
    LOG = 'log'
    """A plan again from where the cable rests: logged (the target's outcome follows)."""
    NONE = 'none'
    """A replan of a streaming plan: the stream goes on, nothing is said."""


@dataclasses.dataclass(frozen=True)
class Submit:
    """Solve this job (on the caller's thread if the method says it is quick and none waits)."""

    job: object


@dataclasses.dataclass(frozen=True)
class OfferReplan:
    """Solve this replan if the solver is idle (it never supersedes a request)."""

    job: object


@dataclasses.dataclass(frozen=True)
class PublishPlan:
    """
    Publish a plan's messages stamped ``stamp_ns``, then announce it.

    The announcement's status needs the time the plan went out (the node's latency): the driver
    calls :meth:`report` with it.
    """

    job: object
    result: object
    stamp_ns: int
    announce: Announce

    def report(self, in_node):
        """Return the plan's status, ``in_node`` s after its request arrived."""
        return planned_report(self.job, self.result, in_node, inexact(self.job, self.result))


@dataclasses.dataclass(frozen=True)
class SendPoses:
    """
    Send both grippers to ``poses``, stamped ``stamp_ns``.

    A plan's waypoint (``step``: which; stamped when it is due), or a correction after the plan
    (``step`` None; stamped when sent, after the plan's last step).
    """

    job: object
    stamp_ns: int
    poses: GripperPoses
    step: typing.Optional[int]


@dataclasses.dataclass(frozen=True)
class Say:
    """Publish a status of target ``request_id`` on a channel, and log it."""

    request_id: int
    report: Report
    channel: Channel


@dataclasses.dataclass(frozen=True)
class Log:
    """
    Log a line.

    ``throttled``: at most once a second per ``kind``, for a fault that repeats every frame.
    """

    level: Level
    text: str
    throttled: bool = True
    kind: str = ''

    @classmethod
    def fault(cls, kind, error):
        """Return the throttled warning of a fault of ``kind`` (its words begin the line)."""
        return cls(Level.WARN, f'{kind}: {error}', throttled=True, kind=kind)


@dataclasses.dataclass(frozen=True)
class Schedule:
    """
    Run exactly these timers from now on (each restarted from now).

    Attributes
    ----------
    waypoints : float or None
        Seconds between waypoint ticks (ClosedLoop.waypoint_due); None: none.
    replans : float or None
        Seconds between replan ticks (ClosedLoop.replan_due); None: none.
    look : bool
        Whether to look at the latest current shape often (ClosedLoop.look).

    """

    waypoints: typing.Optional[float] = None
    replans: typing.Optional[float] = None
    look: bool = False


@dataclasses.dataclass(frozen=True)
class Answer:
    """The answer to a cancel: whether something was stopped, in words."""

    success: bool
    message: str
