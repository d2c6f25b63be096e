"""
The closed loop offline: :class:`~scope_ros.planning.loop.ClosedLoop` on a simulated clock.

What the planner node does over ROS, without ROS and in simulated time, so that a benchmark's
figures do not depend on the machine's load: the same class decides, this module only carries
out its actions. A simulated robot holds a cable model (MuJoCo's, on a table or not, or the
planner's rod) and moves its grippers linearly to each pose it is sent over ``step_duration``;
a simulated tracker sees the cable every ``1 / rate`` s with Gaussian noise; jobs are solved at
once (zero simulated time) by the package's methods; the loop's timers fire at their periods,
and it looks at every frame the tracker sends.
"""

import dataclasses
import time

import numpy as np
from scope_ros.core import shapes
from scope_ros.core.poses import GripperPoses
from scope_ros.core.request import FramedShape
from scope_ros.physical.monitor import PlanMonitor
from scope_ros.planning import actions as act
from scope_ros.planning.loop import ClosedLoop, Phase
from scope_ros.planning.methods import Methods
from scope_ros.planning.reports import Channel, Level
from scope_ros.planning.worker import Outcome

SECOND = 1_000_000_000


@dataclasses.dataclass
class Robot:
    """
    Two simulated grippers holding a cable model, and its tracker.

    Each pose sent is reached linearly (turning the short way round) over ``move_time`` s from
    where the grippers are when it is sent.
    """

    cable: object
    move_time: float
    noise: float = 0.0
    seed: int = 0

    def __post_init__(self):
        """Hold the cable where it is, and seed the tracker."""
        self.rng = np.random.default_rng(self.seed)
        self.held = GripperPoses.of(self.cable.shape)
        self._from, self._to = self.held, self.held
        self._began = self._until = 0

    def send(self, poses, now_ns):
        """Start moving the grippers from where they are to ``poses``."""
        self._from, self._to = self.poses_at(now_ns), poses
        self._began, self._until = now_ns, now_ns + int(round(self.move_time * SECOND))

    def poses_at(self, now_ns):
        """Return where the grippers are at ``now_ns``."""
        if now_ns >= self._until:
            return self._to
        fraction = (now_ns - self._began) / (self._until - self._began)
        return self._from.interpolate(self._to, fraction)

    def advance(self, now_ns, dt):
        """Move the grippers and the cable over the last ``dt`` s, to ``now_ns``."""
        self.held = self.poses_at(now_ns)
        self.cable.update(self.held, dt=dt)

    def observe(self):
        """Return what the tracker sees (N, 3): the cable, in its plane, with noise."""
        shape = self.cable.shape
        if self.noise > 0.0:
            shape = shape + self.rng.normal(0.0, self.noise, shape.shape)
        return np.column_stack([shape, np.zeros(len(shape))]) if shape.shape[1] == 2 else shape


@dataclasses.dataclass
class Run:
    """
    One target run to its outcome offline.

    Attributes
    ----------
    final_error : float
        Mean node distance (m) of the cable (without the tracker's noise) to the target.
    outcome : scope_ros.planning.reports.Report or None
        The target's outcome status (None when it got no plan: see ``refusal``).
    refusal : scope_ros.planning.reports.Report or None
        The target's plan status when it was refused.
    predicted_error : float
        The first plan's predicted final error (m).
    plans, replans, departures : int
        Plans run (the first and those made again from where the cable rested), replans
        streamed, departures seen.
    largest_deviation : float
        The largest distance (m) of the observed cable from the plan running, near its moment.
    last_waypoint, end : float
        Seconds from the target to the last plan's last waypoint, and to the outcome.
    times, errors : numpy.ndarray
        When the tracker saw the cable, and the cable's true error to the target then (m).
    solve_times : list of float
        Wall seconds of every job solved (first plans, replans, plans again).
    log : list of str
        What the loop logged.

    """

    final_error: float
    outcome: object
    refusal: object
    predicted_error: float
    plans: int
    replans: int
    departures: int
    largest_deviation: float
    last_waypoint: float
    end: float
    times: np.ndarray
    errors: np.ndarray
    solve_times: list
    log: list

    @property
    def values(self):
        """Return the outcome status's values by name."""
        return dict(self.outcome.values) if self.outcome is not None else {}

    @property
    def to_outcome(self):
        """Return the seconds from the last plan's last waypoint to the outcome."""
        return self.end - self.last_waypoint


class Simulation:
    """
    Runs targets through a :class:`ClosedLoop` with a :class:`Robot` on a simulated clock.

    Parameters
    ----------
    robot : Robot
        The simulated robot and tracker.
    settings : scope_ros.planning.settings.Settings
        The planner's settings.
    rate : float
        The tracker's rate (Hz).
    methods : scope_ros.planning.methods.Methods, optional
        What solves the jobs (a new registry by default).

    """

    def __init__(self, robot, settings, rate=30.0, methods=None):
        self.robot = robot
        self.loop = ClosedLoop(lambda observation: FramedShape('world', observation.message),
                               settings)
        self.methods = methods or Methods()
        self.rate = float(rate)
        self.now_ns = 0
        self._frames = 0
        self._timers = {}
        self._look = False
        self._measure = None

    def run(self, target, limit=600.0):
        """
        Send ``target`` (N, 2) once the tracker has seen the cable; run until its outcome.

        ``limit`` bounds the simulated seconds (a RuntimeError beyond).
        """
        target = np.asarray(target, dtype=float)
        self._target, self._outcome, self._refusal = target, None, None
        self._times, self._errors, self._log, self._solves = [], [], [], []
        self._plans, self._largest, self._last_waypoint, self._steps = 0, 0.0, 0, 0
        self._predicted = np.nan
        began = self.now_ns
        self._frame()
        xyz = np.column_stack([target, np.zeros(len(target))])
        self._act(self.loop.target(lambda: FramedShape('world', xyz), self.now_ns))
        while self._outcome is None and self._refusal is None:
            if self.now_ns - began > limit * SECOND:
                raise RuntimeError(f'no outcome within {limit} s of simulated time')
            self._next()
        loop = self.loop
        return Run(float(self._errors[-1]), self._outcome, self._refusal, self._predicted,
                   self._plans, loop.counts.replans, loop.counts.departures, self._largest,
                   (self._last_waypoint - began) / SECOND, (self.now_ns - began) / SECOND,
                   (np.array(self._times) - began) / SECOND, np.array(self._errors),
                   self._solves, self._log)

    # --- the clock ------------------------------------------------------------------------------

    def _next(self):
        """Advance to the next event (a tracker frame first, then timers due with it)."""
        frame_due = self._frame_time(self._frames + 1)
        due = min([frame_due] + [t for _, t in self._timers.values()])
        dt = (due - self.now_ns) / SECOND
        self.now_ns = due
        self.robot.advance(due, dt)
        if due == frame_due:
            self._frame()
        for name in ('waypoints', 'replans'):
            timer = self._timers.get(name)
            if timer is not None and timer[1] == due:
                self._timers[name] = (timer[0], due + timer[0])
                self._act(self.loop.waypoint_due(due) if name == 'waypoints'
                          else self.loop.replan_due(due, solver_busy=False))

    def _frame_time(self, frame):
        """Return when the tracker sends frame ``frame`` (ns; exact at any rate, no drift)."""
        return int(round(frame * SECOND / self.rate))

    def _frame(self):
        """Show the loop what the tracker sees now, and let it look if it is looking."""
        if self._frame_time(self._frames + 1) <= self.now_ns:
            self._frames += 1
        seen = self.robot.observe()
        self.loop.observe(seen, self.now_ns)
        self._times.append(self.now_ns)
        self._errors.append(shapes.shape_error(self.robot.cable.shape, self._target).mean)
        if self._measure is not None and self.loop.phase is Phase.EXECUTING:
            self._measure.observe(self.now_ns / SECOND, seen[:, :2])
            self._largest = max(self._largest, self._measure.largest)
        if self._look:
            self._act(self.loop.look(self.now_ns))

    # --- the actions ----------------------------------------------------------------------------

    def _act(self, actions):
        for action in actions:
            self._carry_out(action)

    def _carry_out(self, action):
        if isinstance(action, (act.Submit, act.OfferReplan)):
            began = time.perf_counter()
            result = self.methods.solve(action.job)
            self._solves.append(time.perf_counter() - began)
            self._act(self.loop.finished(Outcome(action.job, result), self.now_ns))
        elif isinstance(action, act.PublishPlan):
            self._published(action)
        elif isinstance(action, act.SendPoses):
            self.robot.send(action.poses, self.now_ns)
            if action.step is not None and action.step == self._steps - 1:
                self._last_waypoint = self.now_ns
        elif isinstance(action, act.Schedule):
            self._schedule(action)
        elif isinstance(action, act.Say):
            self._said(action)
        elif isinstance(action, act.Log):
            self._log.append(action.text)

    def _published(self, action):
        result = action.result
        self._steps = len(result.trajectory)
        if action.announce is not act.Announce.NONE:
            self._plans += 1
            if self._plans == 1:
                self._predicted = float(result.final_error)
        step = action.job.settings.step_duration
        # Measured, not decided: how far the cable runs from the plan (never stops it).
        self._measure = PlanMonitor(result.trajectory, action.stamp_ns / SECOND, step, np.inf)

    def _schedule(self, action):
        self._timers = {name: (int(round(period * SECOND)),
                               self.now_ns + int(round(period * SECOND)))
                        for name, period in (('waypoints', action.waypoints),
                                             ('replans', action.replans)) if period is not None}
        self._look = action.look

    def _said(self, action):
        if action.channel is Channel.OUTCOME:
            self._outcome = action.report
        elif action.report.level is Level.ERROR and self.loop.phase in (Phase.DONE,
                                                                        Phase.IDLE):
            self._refusal = action.report
