"""
Requests and refusals: what a target is planned from, with which settings, and what is refused.

Every job starts from the latest current shape: a new target's, a replan's of a streaming plan,
and a plan again from where a cable that left its plan came to rest (one function,
:meth:`Requests.from_current`, for the last two). A plan that must not be sent is refused with
its :class:`~scope_ros.planning.reports.Reason`.
"""

import dataclasses
import threading
import time

import numpy as np
from scope_ros.core import request, shapes
from scope_ros.core.result import Status
from scope_ros.core.shapes import ShapeError
from scope_ros.planning.observations import StaleShape
from scope_ros.planning.reports import Reason, refusal_report, Refused
from scope_ros.planning.worker import Job, Replan

WARM_DISTANCE = 0.1
"""A target whose nodes are on average within this fraction of L of the last plan's target is
planned from that plan's active cones and multipliers (``warm_start``)."""


def compression(result, settings):
    """Return why a plan compresses the cable too much to be sent, or None."""
    lengths = shapes.length(result.trajectory)
    step = int(np.argmin(lengths))
    least = (1.0 - settings.acceptance.max_compression) * result.cable_length
    if lengths[step] >= least:
        return None
    return (f'the plan compresses the cable to {lengths[step]:.4f} m at step {step} '
            f'({100 * lengths[step] / result.cable_length:.0f} % of its '
            f'{result.cable_length:.4f} m), beyond max_compression '
            f'{settings.acceptance.max_compression:.2f}: SCOPE only forbids stretching; method '
            'scope_inextensible keeps every segment at its length')


def inexact(job, result):
    """Tell whether a plan stopped short of exact lengths, shapes kept, where its method may."""
    return (job.settings.method.capabilities.keeps_inexact and result.trajectory is not None
            and result.status in (Status.NOT_CONVERGED, Status.TIME_LIMIT))


def refusal(job, result):
    """Return the ERROR report of a plan that must not be sent, or None if it may go."""
    tolerance = job.settings.acceptance.segment_tolerance
    short = inexact(job, result)
    if short and not result.segment_error <= tolerance:
        return refusal_report(job, result, Reason.INEXACT, (
            f'solver failed: {result.status.value}: {result.reason}: its largest segment '
            f'is {1e3 * result.segment_error:.3f} mm from L / (N - 1), beyond '
            f'segment_tolerance {1e3 * tolerance:.3f} mm'))
    if not result.success and not short:
        return refusal_report(job, result, Reason.SOLVER_FAILED,
                              f'solver failed: {result.status.value}: {result.reason}')
    reason = compression(result, job.settings)
    if reason:
        return refusal_report(job, result, Reason.COMPRESSED, f'rejected: {reason}')
    return None


def why_refused(error):
    """Return a :class:`Refused` for why a request cannot be planned (a ValueError)."""
    if isinstance(error, Refused):
        return error
    if isinstance(error, StaleShape):
        return Refused(str(error), Reason.STALE_SHAPE)
    if isinstance(error, ShapeError):
        return Refused(str(error), Reason.INVALID_SHAPE, error.fault)
    return Refused(str(error), Reason.INVALID_SHAPE)


class Requests:
    """
    Turns targets into jobs against the current shape; keeps the cable's length.

    Parameters
    ----------
    observations : scope_ros.planning.observations.Observations
        The current shape.

    """

    def __init__(self, observations):
        self.observations = observations
        self._lock = threading.Lock()
        self._kept_length = None

    # --- the cable's length -------------------------------------------------------------------

    def cable_length(self, points, settings):
        """Return L: the parameter's, or the first planned-from shape's, kept until renewed."""
        given = settings.request.cable_length
        if given is not None:
            return given
        with self._lock:
            if self._kept_length is None:
                self._kept_length = request.prepare(
                    points, points, settings.request.num_points, 1.0,
                    settings.request.planar_tolerance,
                    dimension=settings.request.dimension).cable_length
            return self._kept_length

    def renew_length(self):
        """Forget the kept length: the next current shape planned from sets it."""
        with self._lock:
            self._kept_length = None

    # --- jobs ----------------------------------------------------------------------------------

    def job(self, request_id, target, settings, received_at=0.0, last_plan=None):
        """
        Validate a target (a FramedShape) against the current shape; return its :class:`Job`.

        The job plans with ``settings`` (whatever changes later), warm from ``last_plan`` where
        its target is near. Raises :class:`Refused` with the reason when it cannot be planned.
        """
        if self.observations.latest is None:
            raise Refused('no current_shape received yet: nothing to plan from',
                          Reason.NO_CURRENT_SHAPE)
        method, dimension = settings.method, settings.request.dimension
        if not method.plans_in(dimension):
            raise Refused(f'method {method.value} does not plan in {dimension}D: set dimension '
                          'to one it plans in, or use scope',
                          Reason.METHOD_DIMENSION)
        try:
            shape = self.observations.shape(remember=True)
            prepared = request.prepare(
                shape.points, target.points, settings.request.num_points,
                settings.request.length_tolerance, settings.request.planar_tolerance,
                shape.frame_id, target.frame_id, dimension,
                self.cable_length(shape.points, settings))
        except ValueError as error:
            raise why_refused(error) from None
        return Job(request_id, prepared, settings, target.frame_id or shape.frame_id,
                   warm_start=warm_start(prepared, last_plan), received_at=received_at)

    def from_current(self, job):
        """
        Return ``job``'s target prepared against the current shape, at the cable's kept length.

        What a replan and a plan again from where the cable rests both plan from. Raises a
        ValueError (ShapeError) when the current shape cannot be planned from.
        """
        prepared = job.request
        target = prepared.target
        if target.shape[1] == 2:
            target = np.column_stack([target, np.full(len(target), prepared.plane_z)])
        shape = self.observations.shape(remember=True)
        return request.prepare(
            shape.points, target, len(prepared.target), job.settings.request.length_tolerance,
            job.settings.request.planar_tolerance, shape.frame_id, job.frame_id,
            prepared.target.shape[1], cable_length=prepared.cable_length)

    def replan_job(self, stream, plan, now_ns, max_shape_age):
        """
        Return the replan of the streaming plan from the latest current shape, or None.

        None when a replan is not worth it now (Stream.replannable, or the cable is still at
        step 0). Raises a ValueError
        (StaleShape, ShapeError) when the current shape cannot be planned from: older than
        ``max_shape_age`` (s; None: any age), or unreadable.
        """
        if not stream.replannable:
            return None
        active = stream.job
        self.observations.check_fresh(max_shape_age, now_ns)
        prepared = self.from_current(active)
        # Its step 0 is the planned step the cable is seen at; it ends in the plan's last slot.
        # A cable still at step 0 has not gone along the plan: no replan yet.
        step = stream.reached(plan.trajectory, prepared.start)
        if step == 0:
            return None
        slot = stream.replan_slot(step)
        return Job(active.request_id, prepared, active.settings.with_steps(slot.num_steps),
                   active.frame_id,
                   Replan(stream.generation, slot.step0_due_ns, time.perf_counter()),
                   warm_start=plan)

    def recovery_job(self, job):
        """
        Return the job that plans an ended plan's target again from the current shape.

        For a cable that came to rest off its plan (another buckling mode): its shape is the
        start the model plans its way out of. Raises a ValueError if it cannot be planned from.
        """
        return dataclasses.replace(job, request=self.from_current(job), warm_start=None,
                                   received_at=time.perf_counter(), recovery=job.recovery + 1)


def warm_start(prepared, plan):
    """Return ``plan`` if this target is close to its target (the active set's start)."""
    if plan is None or plan.trajectory is None:
        return None
    last = plan.trajectory[-1]
    if last.shape != prepared.target.shape:
        return None
    distance = float(np.linalg.norm(last - prepared.target, axis=1).mean())
    return plan if distance <= WARM_DISTANCE * prepared.cable_length else None
