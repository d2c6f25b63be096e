"""
The planner's decisions without ROS: what is planned from what, what is refused, what is said.

:class:`PlanningSession` holds the planner node's state (the latest current shape, the cable's
kept length, the last plan, the waypoint stream and the counts) and makes every decision that
needs no middleware: whether a request can be planned and with which settings, which previous
plan a request starts warm from, whether a plan compresses the cable too much to be sent, when
a closed-loop replan is due and what it plans, and what each status says. The node
(:mod:`scope_ros.ros.planner_node`) receives, converts, calls and publishes.
"""

import dataclasses
import enum
import threading
import time
import typing

import numpy as np
from scope_ros.core import motion, request, shapes
from scope_ros.core.request import FramedShape
from scope_ros.core.result import PlanResult, Status
from scope_ros.core.shapes import ShapeError
from scope_ros.physical.monitor import Departure, PlanMonitor
from scope_ros.physical.servo import EndOfPlan, Outcome, ServoSettings
from scope_ros.rod.clamped import ClampedRod
from scope_ros.ros.methods import PLANAR_METHODS
from scope_ros.ros.worker import Job, Replan, Settings, Stream

RECOVERIES = 2
"""How often a target is planned again from a cable that left its plan."""

WARM_DISTANCE = 0.1
"""A target whose nodes are on average within this fraction of L of the last plan's target is
planned from that plan's active cones and multipliers (``warm_start``)."""


def watched(settings, recovery):
    """
    Tell whether a plan is watched while it runs (and stopped if the cable leaves it).

    ``scope_physical`` plans with ``servo`` on and ``plan_deviation`` set: their shapes are the
    rod's, so a cable that follows its grippers takes them; until the target has been planned
    again (``recovery``: how often so far) RECOVERIES times, after which a plan runs to its end.
    """
    return (settings.servo and settings.method == 'scope_physical'
            and settings.plan_deviation > 0.0 and recovery < RECOVERIES)


def rest_deviation(settings, recovery):
    """
    Return how far (m) beyond its prediction a servoed cable may stay and the target end.

    Beyond it, the cable left its plan and is planned again from there, until that happened
    RECOVERIES times; from then on (``inf``) its servoing ends it wherever it stays.
    """
    return settings.recovery_deviation if recovery < RECOVERIES else np.inf


class Level(enum.Enum):
    """A status's severity (the node maps it to diagnostic_msgs' levels)."""

    OK = 'ok'
    WARN = 'warn'
    ERROR = 'error'


@dataclasses.dataclass(frozen=True)
class Report:
    """One status: its severity, its message, and its key-value pairs."""

    level: Level
    message: str
    values: tuple = ()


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


@dataclasses.dataclass(frozen=True)
class ReplanUse:
    """Whether a replan replaced its plan's stream, and what to warn of if it did not."""

    used: bool
    warning: str = ''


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


def compression(result, settings):
    """Return why a plan compresses the cable too much to be sent, or None."""
    lengths = shapes.length(result.trajectory)
    step = int(np.argmin(lengths))
    least = (1.0 - settings.max_compression) * result.cable_length
    if lengths[step] >= least:
        return None
    return (f'the plan compresses the cable to {lengths[step]:.4f} m at step {step} '
            f'({100 * lengths[step] / result.cable_length:.0f} % of its '
            f'{result.cable_length:.4f} m), beyond max_compression '
            f'{settings.max_compression:.2f}: SCOPE only forbids stretching; method '
            'scope_inextensible keeps every segment at its length')


def result_values(job, result):
    """Return the key-value pairs every plan status carries."""
    return (('solve_time_s', f'{result.solve_time:.6f}'), ('status', result.status.value),
            ('method', job.settings.method), ('solve_path', result.solve_path),
            ('compiled', result.compiled), ('warm_start', job.warm_start is not None))


def inexact(job, result):
    """Tell whether a scope_inextensible plan stopped short of exact lengths, shapes kept."""
    return (job.settings.method == 'scope_inextensible' and result.trajectory is not None
            and result.status in (Status.NOT_CONVERGED, Status.TIME_LIMIT))


def planned_report(job, result, in_node):
    """
    Return the status of a plan sent: OK, or WARN with what the user should know first.

    WARN where the method says so (``result.warning``: a step of small stability margin), or
    where the target is predicted further than the reach tolerance.
    """
    level, message = Level.OK, 'planned'
    if inexact(job, result):
        level, message = Level.WARN, (
            f'planned, inexact: the refinement stopped short ({result.reason}); its largest '
            f'segment is {1e3 * result.segment_error:.3f} mm from L / (N - 1), within '
            f'segment_tolerance {1e3 * job.settings.segment_tolerance:.3f} mm')
    elif result.warning:
        level, message = Level.WARN, f'planned: {result.warning}'
    elif not result.final_error <= job.settings.reach_tolerance:      # NaN: unknown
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


@dataclasses.dataclass
class Ending:
    """
    A plan whose waypoints have all gone out: its cable judged, and servoed, until it ends.

    Attributes
    ----------
    job : Job
        The plan's job.
    end : scope_ros.physical.servo.EndOfPlan
        What judges and corrects it.
    predicted : float
        The plan's predicted final error (m; nan where the method predicts none).
    seen_ns : int
        The receipt time of the last current shape it took.
    departure : scope_ros.physical.monitor.Departure or None
        Where the cable left the plan, if that is why it ended early.

    """

    job: Job
    end: EndOfPlan
    predicted: float
    seen_ns: int
    departure: typing.Optional[Departure] = None


@dataclasses.dataclass
class Watch:
    """A running plan's :class:`PlanMonitor` and the receipt time of the last shape it took."""

    monitor: PlanMonitor
    seen_ns: int = -1


def ending_report(ending, step):
    """Return the final status of a target: reached, closest or gave up, with its figures."""
    levels = {Outcome.REACHED: Level.OK, Outcome.CLOSEST: Level.WARN,
              Outcome.GAVE_UP: Level.WARN}
    tolerance = ending.end.settings.tolerance
    observed = f'{1e3 * step.error:.2f} mm' if np.isfinite(step.error) else 'unknown'
    words = {Outcome.REACHED: f'the cable is {observed} from the target (mean), within '
                              f'servo_tolerance {1e3 * tolerance:.2f} mm',
             Outcome.CLOSEST: f'the cable stopped {observed} from the target (mean), above '
                              f'servo_tolerance {1e3 * tolerance:.2f} mm: the closest reached',
             Outcome.GAVE_UP: f'no result within servo_time_limit '
                              f'{ending.end.settings.time_limit:.1f} s (best {observed})'}
    return Report(levels[step.outcome], f'{step.outcome.value}: {words[step.outcome]}', (
        ('outcome', step.outcome.value),
        ('observed_final_error_m', f'{step.error:.6f}'),
        ('open_loop_error_m', f'{ending.end.first_error:.6f}'),
        ('predicted_final_error_m', f'{ending.predicted:.6f}'),
        ('corrections', str(step.corrections)),
        ('servo_time_s', f'{step.elapsed:.3f}'),
        ('planned_again', str(ending.job.recovery))))


class PlanningSession:
    """
    The planner's state and decisions, request by request (no ROS).

    Parameters
    ----------
    decode : callable
        ``decode(observation) -> FramedShape``: reads a received current shape (the node's message
        conversion); raises ShapeError (a ValueError) for one that cannot be read.

    Attributes
    ----------
    plan : PlanResult or None
        The last plan sent (or replanned).
    stream : Stream or None
        The plan whose waypoints are going out.
    requests, plans, replans, departures : int
        Targets received, plans sent, replans streamed, plans stopped because the cable left
        them.
    replan_latency : float or None
        Seconds the last replan took from being queued to being streamed.

    """

    def __init__(self, decode):
        self._decode = decode
        self._lock = threading.Lock()
        self._current: typing.Optional[Observation] = None
        self._last_points = None
        self._kept_length = None
        self.plan: typing.Optional[PlanResult] = None
        self.stream: typing.Optional[Stream] = None
        self.watch: typing.Optional[Watch] = None
        self.ending: typing.Optional[Ending] = None
        self.requests = self.plans = self.replans = self.departures = 0
        self.replan_latency = None
        self._generation = 0

    # --- the current shape --------------------------------------------------------------------

    def observe(self, message, received_ns, from_tracker=False):
        """Keep the latest current shape (decoded only when planned from)."""
        observation = Observation(message, received_ns, from_tracker)
        with self._lock:
            self._current = observation

    @property
    def current(self):
        """Return the latest :class:`Observation`, or None before the first."""
        with self._lock:
            return self._current

    def current_shape(self, remember=False):
        """Return the latest current shape as a FramedShape (a tracker's oriented), or None."""
        current = self.current
        if current is None:
            return None
        shape = self._decode(current)
        if current.from_tracker:
            shape = FramedShape(shape.frame_id, oriented(shape.points, self._last_points))
        if remember:
            self._last_points = shape.points
        return shape

    def shape_age(self, now_ns):
        """Return the latest current shape's age (s) at ``now_ns``, or None before the first."""
        current = self.current
        return None if current is None else (now_ns - current.received_ns) * 1e-9

    def check_fresh(self, max_shape_age, now_ns):
        """Raise ShapeError if the current shape is older than ``max_shape_age`` (0: no limit)."""
        age = self.shape_age(now_ns)
        if age is not None and max_shape_age > 0.0 and age > max_shape_age:
            raise ShapeError(
                f'the current shape is {age:.2f} s old, beyond max_shape_age '
                f'{max_shape_age:.2f} s: is the cable still observed (current_shape published)?')

    # --- the cable's length -------------------------------------------------------------------

    def cable_length(self, points, values):
        """Return L: the parameter's, or the first planned-from shape's, kept until renewed."""
        if values['cable_length'] > 0.0:
            return values['cable_length']
        with self._lock:
            if self._kept_length is None:
                self._kept_length = request.prepare(
                    points, points, values['num_points'], 1.0, values['planar_tolerance'],
                    dimension=values['dimension']).cable_length
            return self._kept_length

    def renew_length(self):
        """Forget the kept length: the next current shape planned from sets it."""
        with self._lock:
            self._kept_length = None

    # --- requests ------------------------------------------------------------------------------

    def new_request(self):
        """Count a target; return its request number."""
        with self._lock:
            self.requests += 1
            return self.requests

    def job(self, request_id, target, values, received_at=0.0):
        """
        Validate a target (a FramedShape) against the current shape; return its :class:`Job`.

        ``values`` are the planner's parameters now (the job plans with them, whatever
        changes later). Raises ShapeError with the reason when it cannot be planned.
        """
        if self.current is None:
            raise ShapeError('no current_shape received yet: nothing to plan from')
        dimension, method = values['dimension'], values['method']
        if dimension == 3 and method in PLANAR_METHODS:
            raise ShapeError(f'method {method} is planar: set dimension to 2, or use scope')
        shape = self.current_shape(remember=True)
        prepared = request.prepare(
            shape.points, target.points, values['num_points'], values['length_tolerance'],
            values['planar_tolerance'], shape.frame_id, target.frame_id, dimension,
            self.cable_length(shape.points, values))
        return Job(request_id, prepared, Settings.from_values(values),
                   target.frame_id or shape.frame_id, warm_start=self.warm_start(prepared),
                   received_at=received_at)

    def warm_start(self, prepared):
        """Return the last plan if this target is close to its target (the active set's start)."""
        plan = self.plan
        if plan is None or plan.trajectory is None:
            return None
        last = plan.trajectory[-1]
        if last.shape != prepared.target.shape:
            return None
        distance = float(np.linalg.norm(last - prepared.target, axis=1).mean())
        return plan if distance <= WARM_DISTANCE * prepared.cable_length else None

    # --- plans ---------------------------------------------------------------------------------

    def refusal(self, job, result):
        """Return the ERROR report of a plan that must not be sent, or None if it may go."""
        if inexact(job, result) and not result.segment_error <= job.settings.segment_tolerance:
            return Report(Level.ERROR, (
                f'solver failed: {result.status.value}: {result.reason}: its largest segment '
                f'is {1e3 * result.segment_error:.3f} mm from L / (N - 1), beyond '
                f'segment_tolerance {1e3 * job.settings.segment_tolerance:.3f} mm'),
                result_values(job, result))
        if not result.success and not inexact(job, result):
            return Report(Level.ERROR, f'solver failed: {result.status.value}: {result.reason}',
                          result_values(job, result))
        reason = compression(result, job.settings)
        if reason:
            return Report(Level.ERROR, f'rejected: {reason}', result_values(job, result))
        return None

    def accept(self, result):
        """Make a plan the last one sent (its messages go out next, then :meth:`stream_plan`)."""
        with self._lock:
            self.plan = result
            self.plans += 1
            self._generation += 1

    def stream_plan(self, job, result, stamp_ns):
        """Start streaming the waypoints of the plan just sent, stamped ``stamp_ns``."""
        self.stream = Stream.of(result, job, stamp_ns, self._generation)
        self.watch = self._watch(job, result, stamp_ns)
        return self.stream

    @staticmethod
    def _watch(job, result, stamp_ns):
        """Return the Watch of a plan about to run, or None where it is not :func:`watched`."""
        settings = job.settings
        if not watched(settings, job.recovery):
            return None
        return Watch(PlanMonitor(result.trajectory, stamp_ns * 1e-9, settings.step_duration,
                                 settings.plan_deviation))

    def watch_step(self):
        """
        Compare the latest current shape, if new, with the running plan; return a Departure.

        None while the cable follows the plan (or nothing is watched, or no new shape came).
        """
        watch, current = self.watch, self.current
        if watch is None or current is None or current.received_ns <= watch.seen_ns:
            return None
        watch.seen_ns = current.received_ns
        departure = watch.monitor.observe(
            current.received_ns * 1e-9, self._observed_points(len(watch.monitor.trajectory[0])))
        if departure is not None:
            with self._lock:
                self.departures += 1
        return departure

    def _observed_points(self, nodes):
        """Return the latest current shape's (x, y), resampled to ``nodes`` if need be."""
        points = self.current_shape().points[:, :2]
        return points if len(points) == nodes else shapes.resample(points, nodes)

    def stop(self):
        """Stop the stream; return the one that was going out, or None."""
        stream, self.stream, self.watch = self.stream, None, None
        return stream

    def end_plan(self, stream, now_ns, departure=None):
        """
        Start judging the plan whose last waypoint just went out (servoing it if allowed).

        ``scope_physical`` plans are servoed with the planner's rod when ``servo`` is on; other
        methods (and servo off) only wait for the cable to settle and judge it. With a
        ``departure``, the plan was stopped because the cable left it: once the cable is at
        rest, it is planned again from there.
        """
        job, settings = stream.job, stream.job.settings
        target = job.request.target[:, :2]
        rod = None
        if settings.servo and settings.method == 'scope_physical':
            rod = ClampedRod(len(target), job.request.cable_length, settings.rod_subdivisions,
                             stretch_stiffness=settings.stretch_stiffness,
                             bend_stiffness=settings.bend_stiffness)
        # Where the grippers were sent last: the plan's end, or where it was stopped.
        sent = max(stream.next_step - 1, 0)
        directions, positions = stream.directions[sent], stream.positions[sent]
        yaws = np.arctan2(directions[:, 1], directions[:, 0])
        poses = np.concatenate([positions[0, :2], [yaws[0]], positions[1, :2], [yaws[1]]])
        servo = ServoSettings(tolerance=settings.servo_tolerance,
                              time_limit=settings.servo_time_limit)
        predicted = float(self.plan.final_error) if self.plan is not None else np.nan
        deviation = rest_deviation(settings, job.recovery) if rod is not None else np.inf
        current = self.current
        self.ending = Ending(job, EndOfPlan(target, poses, now_ns * 1e-9, rod, servo, predicted,
                                            deviation, departed=departure is not None),
                             predicted, -1 if current is None else current.received_ns,
                             departure)
        return self.ending

    def recovery_job(self, ending):
        """
        Return the job that plans an ended plan's target again from the current shape.

        For a cable that came to rest off its plan (another buckling mode): its shape is the
        start the model plans its way out of. Raises ShapeError if it cannot be planned from.
        """
        active = ending.job
        prepared = active.request
        target = prepared.target
        if target.shape[1] == 2:
            target = np.column_stack([target, np.full(len(target), prepared.plane_z)])
        shape = self.current_shape(remember=True)
        again = request.prepare(
            shape.points, target, len(prepared.target), active.settings.length_tolerance,
            active.settings.planar_tolerance, shape.frame_id, active.frame_id,
            prepared.target.shape[1], cable_length=prepared.cable_length)
        return dataclasses.replace(active, request=again, warm_start=None,
                                   received_at=time.perf_counter(),
                                   recovery=active.recovery + 1)

    def ending_step(self):
        """
        Feed the ending the latest current shape if it is new; return its Step, or None.

        None when nothing ends or no new shape has come.
        """
        ending, current = self.ending, self.current
        if ending is None or current is None or current.received_ns <= ending.seen_ns:
            return None
        ending.seen_ns = current.received_ns
        return ending.end.observe(current.received_ns * 1e-9,
                                  self._observed_points(len(ending.end.target)))

    def stop_ending(self):
        """Stop judging and servoing; return the ending that was running, or None."""
        ending, self.ending = self.ending, None
        return ending

    def cancel_message(self, stream):
        """Return what a cancel of ``stream`` says."""
        return (f'cancelled: the waypoints of target {stream.job.request_id} stopped after '
                f'step {stream.next_step - 1} of {len(stream.positions) - 1}')

    # --- closed loop ---------------------------------------------------------------------------

    def replan_job(self, values, now_ns):
        """
        Return the replan of the streaming plan from the latest current shape, or None.

        None when nothing streams or a replan is not due in this slot. Raises ShapeError (or
        ValueError) when the current shape cannot be planned from (stale, unreadable).
        """
        stream = self.stream
        slot = None if stream is None else stream.replan_slot()
        if slot is None:
            return None
        step0_due_ns, num_steps = slot
        active = stream.job
        prepared = active.request
        target = prepared.target
        if target.shape[1] == 2:
            target = np.column_stack([target, np.full(len(target), prepared.plane_z)])
        self.check_fresh(values['max_shape_age'], now_ns)    # no replans from a stale shape
        shape = self.current_shape(remember=True)
        replanned = request.prepare(
            shape.points, target, len(prepared.target), active.settings.length_tolerance,
            active.settings.planar_tolerance, shape.frame_id, active.frame_id,
            prepared.target.shape[1], cable_length=prepared.cable_length)
        settings = dataclasses.replace(active.settings, num_steps=num_steps)
        return Job(active.request_id, replanned, settings, active.frame_id,
                   Replan(stream.generation, step0_due_ns, time.perf_counter()),
                   warm_start=self.plan)

    def accept_replan(self, job, result):
        """
        Stream a replan in place of its plan if it is still wanted; return a ReplanUse.

        A replan for a plan no longer streaming, or solved after its last slot, is dropped
        without a word; one that failed or compresses the cable is refused with a warning.
        """
        stream = self.stream
        if stream is None or job.replan.generation != stream.generation:
            return ReplanUse(False)          # a newer plan, or the stream ended: too late
        if not result.success:
            return ReplanUse(False, f'replan failed, the stream goes on: {result.reason}')
        reason = compression(result, job.settings)
        if reason:
            return ReplanUse(False, f'replan refused, the stream goes on: {reason}')
        if not stream.replace(result, job.replan):
            return ReplanUse(False)          # solved too late to use
        if self.watch is not None:
            self.watch = self._watch(stream.job, result, job.replan.step0_due_ns)
        with self._lock:
            self.plan = result
            self.replans += 1
            self.replan_latency = time.perf_counter() - job.replan.queued_at
        return ReplanUse(True)

    # --- the state -----------------------------------------------------------------------------

    def state_report(self, now_ns, max_shape_age, solving, waiting_for_clock, point_count):
        """
        Return the 1 Hz state status: whether the planner can plan right now.

        ``point_count(message)`` counts the points of a received current shape.
        """
        with self._lock:
            current = self._current
            values = (('requests', self.requests), ('plans', self.plans),
                      ('replans', self.replans), ('departures', self.departures),
                      ('last_replan_latency_s', 'none' if self.replan_latency is None
                       else f'{self.replan_latency:.6f}'),
                      ('solving', solving), ('streaming', self.stream is not None))
        if waiting_for_clock:
            return Report(Level.WARN, 'waiting for /clock (use_sim_time is true)', values)
        if current is None:
            return Report(Level.WARN, 'waiting for current_shape', values)
        age = (now_ns - current.received_ns) * 1e-9
        values += (('current_shape_points', point_count(current.message)),
                   ('current_shape_age_s', f'{age:.3f}'))
        if 0.0 < max_shape_age < age:
            return Report(Level.WARN, f'current_shape is stale: {age:.1f} s old, beyond '
                          f'max_shape_age {max_shape_age:.1f} s', values)
        return Report(Level.OK, 'ready', values)
