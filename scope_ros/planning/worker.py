"""
The jobs and the solver thread: what is solved when, and which request supersedes which.

Plain classes with dataclass state, tested without rclpy; the planner node owns a
:class:`PlanWorker` and hands its outcomes to the closed loop (:mod:`scope_ros.planning.loop`).

Rules:

- One job waits at a time. A new request replaces a waiting one, which is reported superseded;
  a request that finishes solving while a newer request waits is reported superseded too.
- A replan (closed loop) is queued only when the solver is idle and no outcome waits; it never
  supersedes a request, and a request replaces a waiting replan, or drops a running one when it
  finishes, without a report.
"""

import collections
import dataclasses
import threading
import time
import typing

from scope_ros.core.request import PlanRequest
from scope_ros.core.result import failure, PlanResult, Status
from scope_ros.planning.settings import Settings


@dataclasses.dataclass(frozen=True)
class Replan:
    """What a replan belongs to: the plan it replans and the slot of its step 0."""

    generation: int
    step0_due_ns: int
    queued_at: float
    """time.perf_counter() when it was queued (for its latency)."""

    def latency(self):
        """Return the seconds since the replan was queued."""
        return time.perf_counter() - self.queued_at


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
    def is_recovery(self):
        """Tell whether this job plans a target again from where its cable came to rest."""
        return self.recovery > 0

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
            if not self._idle():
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
            if not self._idle():
                return False
            self._pending = job
            self._lock.notify_all()
            return True

    def _idle(self):
        """Tell (the lock held) that no job waits or is solved, and no outcome waits."""
        return self._pending is None and self._solving is None and not self._done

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
