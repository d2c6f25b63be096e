"""
How a running plan is watched, and how its end is judged: the closed loop's rules and records.

A physical method's plan is watched while it runs (:class:`Watch`: a PlanMonitor), and its end
judged and servoed (:class:`Ending`: an EndOfPlan with the planner's rod) until its outcome;
a cable that left its plan is planned again from where it rests, at most RECOVERIES times.
"""

import dataclasses
import typing

import numpy as np
from scope_ros.physical.monitor import PlanMonitor
from scope_ros.physical.servo import EndOfPlan
from scope_ros.rod.clamped import ClampedRod

RECOVERIES = 2
"""How often a target is planned again from a cable that left its plan."""


def watched(settings, recovery):
    """
    Tell whether a plan is watched while it runs (and stopped if the cable leaves it).

    A physical method's plans with ``servo`` on and ``plan_deviation`` set: their shapes are
    the rod's, so a cable that follows its grippers takes them; until the target has been
    planned again (``recovery``: how often so far) RECOVERIES times, after which a plan runs
    to its end.
    """
    return (settings.servoed and settings.loop.plan_deviation is not None
            and recovery < RECOVERIES)


def rest_deviation(settings, recovery):
    """
    Return how far (m) beyond its prediction a servoed cable may stay and the target end.

    Beyond it, the cable left its plan and is planned again from there, until that happened
    RECOVERIES times; from then on (``inf``) its servoing ends it wherever it stays.
    """
    return settings.loop.recovery_deviation if recovery < RECOVERIES else np.inf


@dataclasses.dataclass
class Watch:
    """A running plan's :class:`PlanMonitor` and the receipt time of the last shape it took."""

    monitor: PlanMonitor
    seen_ns: typing.Optional[int] = None


@dataclasses.dataclass
class Ending:
    """
    A plan whose waypoints have all gone out (or stopped): judged, and servoed, until it ends.

    Attributes
    ----------
    job : scope_ros.planning.worker.Job
        The plan's job.
    end : scope_ros.physical.servo.EndOfPlan
        What judges and corrects it.
    predicted : float
        The plan's predicted final error (m; nan where the method predicts none).
    seen_ns : int or None
        The receipt time of the last current shape it took (None: none yet).
    departed : bool
        Whether the plan was stopped because the cable left it.

    """

    job: object
    end: EndOfPlan
    predicted: float
    seen_ns: typing.Optional[int]
    departed: bool = False


def watch_of(job, result, stamp_ns):
    """Return the Watch of a plan about to run, or None where it is not :func:`watched`."""
    settings = job.settings
    if not watched(settings, job.recovery):
        return None
    return Watch(PlanMonitor(result.trajectory, stamp_ns * 1e-9, settings.step_duration,
                             settings.loop.plan_deviation))


def rod_of(job):
    """Return the planner's rod of a job (the servo's model of the cable)."""
    rod = job.settings.rod
    return ClampedRod(len(job.request.target), job.request.cable_length, rod.subdivisions,
                      stretch_stiffness=rod.stretch_stiffness,
                      bend_stiffness=rod.bend_stiffness)


def ending_of(stream, plan, latest, now_ns, departed):
    """
    Return the Ending of a stream whose last waypoint went out (or that was stopped) now.

    ``plan`` is the plan that streamed (its predicted final error), ``latest`` the latest
    observation (the ending takes only newer ones). A physical plan is servoed with the
    planner's rod when servo is on; any other only judged once the cable rests.
    """
    job, settings = stream.job, stream.job.settings
    rod = rod_of(job) if settings.servoed else None
    predicted = float(plan.final_error) if plan is not None else np.nan
    deviation = rest_deviation(settings, job.recovery) if rod is not None else np.inf
    end = EndOfPlan(job.request.target, stream.sent, now_ns * 1e-9, rod,
                    settings.loop.servo_settings(), predicted, deviation, departed=departed)
    return Ending(job, end, predicted, None if latest is None else latest.received_ns, departed)
