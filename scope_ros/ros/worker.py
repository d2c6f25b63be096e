"""
The planner's state machines without ROS: the job queue, the solver thread, the waypoint stream.

The planner node (:mod:`scope_ros.ros.planner_node`) converts messages and publishes; everything
that decides what is planned when, which request supersedes which, and which waypoint goes out
in which slot lives here, as plain classes with dataclass state, tested without rclpy.

Rules:

- One job waits at a time. A new request replaces a waiting one, which is reported superseded;
  a request that finishes solving while a newer request waits is reported superseded too.
- A replan (closed loop) is queued only when the solver is idle and no outcome waits; it never
  supersedes a request, and a request replaces a waiting replan, or drops a running one when it
  finishes, without a report.
- A stream sends waypoint k at ``stamp + k * step``; a replan's step 0 is the slot the grippers
  were heading for when it was queued, so the stream goes on in its own slots without a jump.
"""

import collections
import dataclasses
import threading
import time
import typing

import numpy as np
from scope_ros.core import shapes
from scope_ros.core.request import PlanRequest
from scope_ros.core.result import failure, PlanResult, Status


@dataclasses.dataclass(frozen=True)
class Settings:
    """The planner parameters one job is planned with, read when its request arrived."""

    num_steps: int
    step_duration: float
    w_smooth: float
    w_guide: float
    guide: str
    method: str
    solver_time_limit: float
    length_tolerance: float
    planar_tolerance: float
    rod_subdivisions: int
    reach_tolerance: float
    max_compression: float
    stretch_stiffness: float
    bend_stiffness: float
    max_tension: float
    min_stability: float
    servo: bool = True
    servo_tolerance: float = 1e-3
    servo_time_limit: float = 30.0
    recovery_deviation: float = 0.005
    plan_deviation: float = 0.025
    segment_tolerance: float = 0.001

    @classmethod
    def from_values(cls, values):
        """Build from a mapping of parameter names to values (extra names are ignored)."""
        return cls(**{field.name: values[field.name] for field in dataclasses.fields(cls)})


@dataclasses.dataclass(frozen=True)
class Replan:
    """What a replan belongs to: the plan it replans and the slot of its step 0."""

    generation: int
    step0_due_ns: int
    queued_at: float
    """time.perf_counter() when it was queued (for its latency)."""


@dataclasses.dataclass
class Job:
    """
    One planning job: a validated request and the settings to plan it with.

    Attributes
    ----------
    request_id : int
        The request's number (its status carries it); a replan keeps its plan's number.
    request : PlanRequest
        Start and target, resampled.
    settings : Settings
        The parameters it is planned with.
    frame_id : str
        The frame of the plan's messages.
    replan : Replan or None
        Set for a closed-loop replan.
    warm_start : PlanResult or None
        A previous plan for the method to start from (the streaming one, for a replan).

    """

    request_id: int
    request: PlanRequest
    settings: Settings
    frame_id: str
    replan: typing.Optional[Replan] = None
    warm_start: typing.Optional[PlanResult] = None
    received_at: float = 0.0
    """time.perf_counter() when its request arrived (for the node's latency)."""
    recovery: int = 0
    """For a plan from where the cable came to rest off its plan: the how-manieth (no status of
    its own: the target's outcome tells)."""

    @property
    def is_replan(self):
        """Tell whether this job is a closed-loop replan."""
        return self.replan is not None


@dataclasses.dataclass
class Outcome:
    """A finished job: its result, or None when a newer request superseded it."""

    job: Job
    result: typing.Optional[PlanResult]

    @property
    def superseded(self):
        """Tell whether a newer request replaced this job before its plan was used."""
        return self.result is None


class PlanWorker:
    """
    Solves jobs one at a time on a thread of its own; finished jobs wait for :meth:`take`.

    Parameters
    ----------
    solve : callable
        ``solve(job) -> PlanResult``; an exception becomes a ``Status.SOLVER_ERROR`` result.
    notify : callable
        Called (from the worker thread) when an outcome is ready to be taken.

    """

    def __init__(self, solve, notify):
        self._solve = solve
        self._notify = notify
        self._lock = threading.Condition()
        self._pending = None
        self._solving = None
        self._done = collections.deque()
        self._closing = False
        self._thread = threading.Thread(target=self._run, name='scope_planner_solver',
                                        daemon=True)
        self._thread.start()

    @property
    def busy(self):
        """Tell whether a job is waiting or being solved."""
        with self._lock:
            return self._pending is not None or self._solving is not None

    def submit(self, job):
        """Queue a request's job; return the waiting request it replaced, or None."""
        with self._lock:
            replaced, self._pending = self._pending, job
            self._lock.notify_all()
        return None if replaced is None or replaced.is_replan else replaced

    def solve_now(self, job):
        """
        Solve a request's job on the calling thread if the solver is idle; return its Outcome.

        Returns None, solving nothing, when a job waits or is being solved or an outcome waits:
        then the job must be :meth:`submit`-ted. A request submitted meanwhile (from another
        thread) waits for this solve and supersedes it.
        """
        with self._lock:
            if self._pending is not None or self._solving is not None or self._done:
                return None
            self._solving = job
        result = self._solve_safely(job)
        with self._lock:
            self._solving = None
            newer = self._pending is not None
            if newer:
                # Only a request submitted meanwhile waits for this solve. Waking the solver
                # thread for nothing made it take the interpreter from this one just as the
                # plan was to go out (0.4 ms of a 1.8 ms answer).
                self._lock.notify_all()
        return Outcome(job, None if newer else result)

    def offer_replan(self, job):
        """Queue a replan if the solver is idle and no outcome waits; return whether it did."""
        with self._lock:
            if self._pending is not None or self._solving is not None or self._done:
                return False
            self._pending = job
            self._lock.notify_all()
            return True

    def take(self):
        """Return the outcomes finished since the last call, oldest first."""
        with self._lock:
            outcomes = list(self._done)
            self._done.clear()
        return outcomes

    def close(self, timeout=None):
        """Stop the thread after the job it is solving; wait at most ``timeout`` s."""
        with self._lock:
            self._closing = True
            self._pending = None
            self._lock.notify_all()
        self._thread.join(timeout)

    def _run(self):
        while True:
            with self._lock:
                # Not while a job is solved on the caller's thread (solve_now): one at a time.
                self._lock.wait_for(lambda: (self._pending is not None and self._solving is None)
                                    or self._closing)
                if self._closing:
                    return
                job, self._pending = self._pending, None
                self._solving = job
            result = self._solve_safely(job)
            with self._lock:
                self._solving = None
                if self._closing:
                    return                  # the owner is going away: touch nothing
                # A replan is only queued when the solver is idle, so what waits is a request.
                newer = self._pending is not None
                if newer and job.is_replan:
                    continue                # a replan nobody waits for: drop it quietly
                self._done.append(Outcome(job, None if newer else result))
            self._notify()

    def _solve_safely(self, job):
        try:
            return self._solve(job)
        except Exception as error:  # noqa: B902 - a solver bug must not kill the planner
            return failure(Status.SOLVER_ERROR, f'{type(error).__name__}: {error}',
                           cable_length=job.request.cable_length)


@dataclasses.dataclass(frozen=True)
class Waypoint:
    """One step's waypoints: the step, its due time, the two grippers' poses (2, d)."""

    step: int
    due_ns: int
    positions: np.ndarray
    directions: np.ndarray


@dataclasses.dataclass
class Stream:
    """
    A plan's gripper poses going out one step per slot.

    Attributes
    ----------
    positions, directions : numpy.ndarray, shape (T, 2, d)
        The grippers' planned positions and end-segment directions.
    stamp_ns : int
        The plan's stamp: step k is due at ``stamp_ns + k * step_ns``.
    step_ns : int
        The slot length (ns).
    job : Job
        The job whose plan streams.
    generation : int
        Counts the plans of requests; replans keep their plan's.
    next_step : int
        The next step to send.
    fresh : bool
        Whether a replan replaced the poses since the last waypoint went out.

    """

    positions: np.ndarray
    directions: np.ndarray
    stamp_ns: int
    step_ns: int
    job: Job
    generation: int
    next_step: int = 0
    fresh: bool = False

    @classmethod
    def of(cls, result, job, stamp_ns, generation):
        """Return the stream of a plan stamped ``stamp_ns``."""
        positions, directions = shapes.gripper_directions(result.trajectory)
        return cls(positions, directions, int(stamp_ns),
                   int(round(job.settings.step_duration * 1e9)), job, generation)

    @property
    def done(self):
        """Tell whether every step has gone out."""
        return self.next_step >= len(self.positions)

    def due_ns(self, step):
        """Return when a step is due (ns)."""
        return self.stamp_ns + step * self.step_ns

    def take(self):
        """Return the next :class:`Waypoint` and move on."""
        k = self.next_step
        self.next_step, self.fresh = k + 1, False
        return Waypoint(k, self.due_ns(k), self.positions[k], self.directions[k])

    def replan_slot(self):
        """
        Return ``(step0_due_ns, num_steps)`` for a replan now, or None if none is worth it.

        None while a replan's poses have not gone out yet, and with one step to go.
        """
        remaining = len(self.positions) - self.next_step
        if self.fresh or self.next_step == 0 or remaining < 2:
            return None
        return self.due_ns(self.next_step - 1), remaining + 1

    def replace(self, result, replan):
        """
        Stream a replan's poses from the next slot on; return whether it was in time.

        The replan's step 0 is due at ``replan.step0_due_ns``; its step for the next slot is the
        one due then. A replan finished after its last step's slot is not used.
        """
        due_next = self.due_ns(self.next_step)
        next_step = int(round((due_next - replan.step0_due_ns) / self.step_ns))
        if next_step >= len(result.trajectory):
            return False
        self.positions, self.directions = shapes.gripper_directions(result.trajectory)
        self.stamp_ns, self.next_step, self.fresh = replan.step0_due_ns, next_step, True
        return True


def replan_latency(replan):
    """Return the seconds since a replan was queued."""
    return time.perf_counter() - replan.queued_at
