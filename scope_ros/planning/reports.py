"""
What the planner says: every status's severity, words, reason kind and figures (no ROS).

A :class:`Report` is one status; the node publishes it on /diagnostics and logs it. Words are for
people; a refusal's :class:`Reason` (and a bad shape's :class:`~scope_ros.core.shapes.Fault`)
travel in its values as ``reason`` and ``fault``, for clients and tests to match.
"""

import dataclasses
import enum

import numpy as np
from scope_ros.core import motion
from scope_ros.physical.servo import Outcome


class Level(enum.Enum):
    """A status's severity (the node maps it to diagnostic_msgs' levels)."""

    OK = 'ok'
    WARN = 'warn'
    ERROR = 'error'


class Reason(enum.Enum):
    """Why a target got no plan, or its plan stopped: a status's ``reason`` value."""

    NO_CLOCK = 'no_clock'
    """use_sim_time is true and no /clock has come: nothing could be stamped."""
    NO_CURRENT_SHAPE = 'no_current_shape'
    STALE_SHAPE = 'stale_shape'
    INVALID_SHAPE = 'invalid_shape'
    """The target or the current shape cannot be planned from (its ``fault`` says why)."""
    UNREADABLE = 'unreadable'
    """The target message could not be read at all."""
    METHOD_DIMENSION = 'method_dimension'
    """The method does not plan in the requested dimension."""
    SOLVER_FAILED = 'solver_failed'
    INEXACT = 'inexact'
    """A refinement stopped short beyond segment_tolerance."""
    COMPRESSED = 'compressed'
    """A shape shorter than max_compression allows."""
    NOT_PUBLISHED = 'not_published'
    SUPERSEDED = 'superseded'
    CANCELLED = 'cancelled'
    RECOVERY_FAILED = 'recovery_failed'
    """The cable left its plan and could not be planned again from where it is."""


class Channel(enum.Enum):
    """Which of the node's statuses a report goes to."""

    PLAN = 'plan'
    """The one status each target gets: planned, or refused and why."""
    OUTCOME = 'outcome'
    """Once the plan has run and the cable settled: reached, closest, gave up, cancelled."""


@dataclasses.dataclass(frozen=True)
class Report:
    """One status: its severity, its message, and its key-value pairs."""

    level: Level
    message: str
    values: tuple = ()

    @property
    def reason(self):
        """Return the status's :class:`Reason`, or None for a plan sent or an outcome."""
        value = dict(self.values).get('reason')
        return None if value is None else Reason(value)


class Refused(ValueError):
    """A request that cannot be planned, with its :class:`Reason` (and a shape's fault)."""

    def __init__(self, message, reason, fault=None):
        super().__init__(message)
        self.reason = reason
        self.fault = fault

    def report(self):
        """Return the ERROR status of the refusal."""
        values = (('reason', self.reason.value),)
        if self.fault is not None:
            values += (('fault', self.fault.value),)
        return Report(Level.ERROR, f'rejected: {self}', values)


def result_values(job, result):
    """Return the key-value pairs every plan status carries."""
    return (('solve_time_s', f'{result.solve_time:.6f}'), ('status', result.status.value),
            ('method', job.settings.method.value), ('solve_path', result.solve_path),
            ('compiled', result.compiled), ('warm_start', job.warm_start is not None))


def refusal_report(job, result, reason, message):
    """Return the ERROR status of a plan that is not sent."""
    return Report(Level.ERROR, message, (('reason', reason.value),) + result_values(job, result))


def planned_report(job, result, in_node, inexact):
    """
    Return the status of a plan sent: OK, or WARN with what the user should know first.

    WARN for an ``inexact`` plan (a refinement stopped short, within segment_tolerance), where
    the method says so (``result.warning``: a step of small stability margin), or where the
    target is predicted further than the reach tolerance. ``in_node`` is the seconds from the
    request's arrival to its plan's publication.
    """
    acceptance = job.settings.acceptance
    level, message = Level.OK, 'planned'
    if inexact:
        level, message = Level.WARN, (
            f'planned, inexact: the refinement stopped short ({result.reason}); its largest '
            f'segment is {1e3 * result.segment_error:.3f} mm from L / (N - 1), within '
            f'segment_tolerance {1e3 * acceptance.segment_tolerance:.3f} mm')
    elif result.warning:
        level, message = Level.WARN, f'planned: {result.warning}'
    elif not result.final_error <= acceptance.reach_tolerance:      # NaN: unknown
        level, message = Level.WARN, (
            'planned: the target is not a resting shape of the cable; the closest reachable '
            f'one is {1e3 * result.final_error:.1f} mm away')
    values = result_values(job, result) + (
        ('max_length_error_m', f'{result.max_length_error:.6f}'),
        ('predicted_final_error_m', f'{result.final_error:.6f}'),
        ('node_latency_s', f'{in_node:.6f}'),
        ('smoothness', f'{result.smoothness:.6f}'),
        ('cable_length_m', f'{result.cable_length:.6f}'),
        ('num_points', result.trajectory.shape[1]),
        ('num_steps', result.trajectory.shape[0]))
    return Report(level, message, values + motion_values(result))


def motion_values(result):
    """Return the grippers' motion and the plan's rod figures as status values."""
    values = (('largest_stretch_m',
               f'{motion.largest_stretch(result.trajectory, result.cable_length):.6f}'),)
    if result.trajectory.shape[-1] == 2:
        for side, gripper in zip(('left', 'right'), motion.gripper_motions(
                result.trajectory, result.cable_length)):
            values += ((f'{side}_path_m', f'{gripper.path_length:.6f}'),
                       (f'{side}_largest_step_m', f'{gripper.largest_step:.6f}'))
    if np.isfinite(result.min_stability):
        values += (('min_stability_n_per_m', f'{result.min_stability:.4f}'),
                   ('max_tension_n', f'{result.max_tension:.3f}'))
    return values


LEVELS = {Outcome.REACHED: Level.OK, Outcome.CLOSEST: Level.WARN, Outcome.GAVE_UP: Level.WARN}
"""Each servo outcome's severity."""


def ending_report(ending, step):
    """Return the final status of a target: reached, closest or gave up, with its figures."""
    settings = ending.end.settings
    observed = f'{1e3 * step.error:.2f} mm' if np.isfinite(step.error) else 'unknown'
    words = {Outcome.REACHED: f'the cable is {observed} from the target (mean), within '
                              f'servo_tolerance {1e3 * settings.tolerance:.2f} mm',
             Outcome.CLOSEST: f'the cable stopped {observed} from the target (mean), above '
                              f'servo_tolerance {1e3 * settings.tolerance:.2f} mm: the closest '
                              'reached',
             Outcome.GAVE_UP: f'no result within servo_time_limit '
                              f'{settings.time_limit:.1f} s (best {observed})'}
    return Report(LEVELS[step.outcome], f'{step.outcome.value}: {words[step.outcome]}', (
        ('outcome', step.outcome.value),
        ('observed_final_error_m', f'{step.error:.6f}'),
        ('open_loop_error_m', f'{ending.end.first_error:.6f}'),
        ('predicted_final_error_m', f'{ending.predicted:.6f}'),
        ('corrections', str(step.corrections)),
        ('servo_time_s', f'{step.elapsed:.3f}'),
        ('planned_again', str(ending.job.recovery))))


def gave_up_report(message, reason):
    """Return an outcome that ended without a result: the cable could not be planned again."""
    return Report(Level.WARN, f'gave up: {message}',
                  (('outcome', Outcome.GAVE_UP.value), ('reason', reason.value)))


def superseded_report(job):
    """Return the plan status of a request replaced before its plan was published."""
    return Report(Level.WARN, f'superseded: target {job.request_id} was replaced by a newer '
                  'target before its plan was published', (('reason', Reason.SUPERSEDED.value),))


def cancelled_report(message):
    """Return the status of a cancel."""
    return Report(Level.WARN, message, (('reason', Reason.CANCELLED.value),))


@dataclasses.dataclass(frozen=True)
class Counts:
    """What the planner has done so far, for the state status."""

    requests: int = 0
    plans: int = 0
    replans: int = 0
    departures: int = 0
    replan_latency: float = None
    """Seconds the last replan took from being queued to being streamed (None: no replan)."""

    def plus(self, **increments):
        """Return the counts with ``increments`` added (requests=1, plans=1 ...)."""
        return dataclasses.replace(self, **{name: getattr(self, name) + count
                                            for name, count in increments.items()})

    def values(self):
        """Return the counts as a status's key-value pairs (a latency once there is one)."""
        values = (('requests', self.requests), ('plans', self.plans),
                  ('replans', self.replans), ('departures', self.departures))
        if self.replan_latency is not None:
            values += (('last_replan_latency_s', f'{self.replan_latency:.6f}'),)
        return values


def state_report(counts, phase, age, max_shape_age, solving, waiting_for_clock, points):
    """
    Return the 1 Hz state status: whether the planner can plan right now.

    ``age`` is the current shape's age (s; None before the first), ``points`` its count.
    """
    values = counts.values() + (('solving', solving), ('phase', phase.value),
                                ('streaming', phase.streaming))
    if waiting_for_clock:
        return Report(Level.WARN, 'waiting for /clock (use_sim_time is true)', values)
    if age is None:
        return Report(Level.WARN, 'waiting for current_shape', values)
    values += (('current_shape_points', points), ('current_shape_age_s', f'{age:.3f}'))
    if max_shape_age is not None and age > max_shape_age:
        return Report(Level.WARN, f'current_shape is stale: {age:.1f} s old, beyond '
                      f'max_shape_age {max_shape_age:.1f} s', values)
    return Report(Level.OK, 'ready', values)
