"""
Shape servoing: correcting the final gripper poses from the observed shape.

A plan is exact for the planner's rod; a real cable (friction on a table, an unknown stiffness)
ends elsewhere. At the end of a plan the servo moves the grippers from what the tracker sees,
as adaptive-Jacobian shape controllers do:

- the Jacobian of the cable's N nodes with respect to the six pose coordinates comes from the
  rod at the observed shape (its equilibrium nearest the observation, the implicit function
  theorem) when servoing begins, and is then corrected by what each correction actually did
  (Broyden's update);
- each correction is a damped least-squares step towards the target, limited to ``max_step``
  (m) per gripper and ``max_turn`` (rad), and halved while the rod, moved along it, snaps
  or ends less stable than ``min_stability`` (a cable of another stiffness may be past its
  fold where our rod is near its own);
- it is accepted only if the observed error falls; otherwise the next step is half as long,
  from the last accepted poses (going back first would cost a move and, with friction, not
  restore the shape), and after HOLD_AFTER rejections in a row the servo stops;
- a correction is judged on the observed shape once it has settled (:class:`SettleDetector`:
  the mean of the last observations stops moving beyond the tracker's noise), not after a
  fixed wait;
- it stops when the error is below ``tolerance`` (REACHED), when it is within the tracker's
  noise or no step can be made that lowers it (CLOSEST), or at its limit of corrections or time
  (GAVE_UP);
- if it stops with the cable worse than at the best poses it found (a last correction
  rejected), the grippers go back to those poses once, or to the plan's if it is worse than
  when servoing began (friction let go of it), and the outcome is judged there
  (:class:`EndOfPlan`).

It is ROS-free: the node feeds it observations and sends the poses it asks for.
"""

import dataclasses
import enum

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.motion import YAW_LENGTH
from scope_ros.core.poses import GripperPoses
from scope_ros.physical.planner import MIN_STABILITY
from scope_ros.rod.clamped import EquilibriumError


HOLD_AFTER = 2
"""Rejected steps in a row after which the servo stops (CLOSEST): on a table every further
probe moves the cable, and friction does not give the shape back."""

RETURN_GRACE = 5.0
"""Seconds a last move back to the best poses may take to settle, beyond the time limit."""

NOISE_FLOOR = 3.0
"""An error within this many standard errors of the observation is the tracker's noise: there
is nothing left to correct that it can see."""


class Outcome(enum.Enum):
    """How servoing ended."""

    REACHED = 'reached'
    CLOSEST = 'closest'
    GAVE_UP = 'gave up'


@dataclasses.dataclass(frozen=True)
class ServoSettings:
    """
    What the servo aims for and how far it may go.

    Attributes
    ----------
    tolerance : float
        Mean node distance (m) to the target that counts as reached.
    max_step, max_turn : float
        Largest move of a gripper per correction (m) and largest turn (rad).
    max_corrections : int
        Corrections (accepted or not) at the most.
    time_limit : float
        Seconds of servoing at the most.
    damping : float
        The least-squares step's damping, relative to the Jacobian's largest singular value.
    min_step : float
        A trust radius (m) below which the servo has stalled.
    min_stability : float
        Least stability margin of the rod's equilibrium at corrected poses, in units of
        EI / L^3 (the planner's ``min_stability``): a correction may not make the cable's shape
        less stable than that, or than it was if it was less.

    """

    tolerance: float = 1e-3
    max_step: float = 0.01
    max_turn: float = np.deg2rad(2.0)
    max_corrections: int = 30
    time_limit: float = 30.0
    damping: float = 0.05
    min_step: float = 5e-4
    min_stability: float = MIN_STABILITY

    def __post_init__(self):
        """Refuse settings no servo can run with."""
        for name in ('tolerance', 'max_step', 'max_turn', 'time_limit', 'min_step'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name} must be positive, got {getattr(self, name)}')
        if self.max_corrections < 1 or self.damping < 0.0:
            raise ValueError('max_corrections must be at least 1 and damping not negative, '
                             f'got {self.max_corrections} and {self.damping}')


@dataclasses.dataclass(frozen=True)
class Command:
    """
    What the servo asks for next.

    Attributes
    ----------
    coordinates : numpy.ndarray or None
        The grippers' next poses as the rod's coordinates (6,: left x, y, yaw, right x, y,
        yaw), or None when done.
    outcome : Outcome or None
        How servoing ended, once it has.
    error : float
        The best observed error so far (mean node distance to the target, m).
    corrections : int
        Corrections sent so far.

    """

    coordinates: np.ndarray
    outcome: Outcome
    error: float
    corrections: int


class ShapeServo:
    """
    Corrects the grippers' poses until the observed shape is at the target.

    Parameters
    ----------
    rod : scope_ros.rod.clamped.ClampedRod
        The planner's rod (its Jacobian guesses how the cable responds).
    target : array_like, shape (N, 2)
        The shape wanted.
    settings : ServoSettings, optional
        Tolerance and limits.

    """

    def __init__(self, rod, target, settings=None):
        self.rod = rod
        self.target = np.asarray(target, dtype=float)
        self.settings = settings or ServoSettings()
        # Pose coordinates in metres: a yaw weighs as YAW_LENGTH L per radian.
        self.scale = np.array([1.0, 1.0, YAW_LENGTH * rod.cable_length] * 2)
        self.jacobian = None
        self.accepted = None
        self.accepted_shape = None
        self.sent = None
        self.sent_from_shape = None
        self.best_error = np.inf
        self.radius = self.settings.max_step
        self.corrections = 0
        self.started = None
        self.resolution = 0.0
        self.rejected = 0
        self.latest_error = np.nan

    def error(self, shape):
        """Return the mean node distance (m) of ``shape`` to the target."""
        return shapes.shape_error(shape, self.target).mean

    def start(self, coordinates, observed, now, resolution=0.0):
        """
        Begin at the grippers' rod ``coordinates`` (6,) and the settled ``observed`` shape (N, 2).

        ``resolution`` (m) is the filtered observation's standard error per coordinate
        (SettleDetector.resolution): errors closer than a few of it cannot be told apart.
        """
        self.started = now
        self.resolution = float(resolution)
        self.accepted = np.asarray(coordinates, dtype=float).copy()
        self.accepted_shape = np.asarray(observed, dtype=float).copy()
        self.best_error = self.latest_error = self.error(observed)
        if self.best_error <= self.settings.tolerance:
            return self._done(Outcome.REACHED)
        if self.best_error <= NOISE_FLOOR * self.resolution:
            return self._done(Outcome.CLOSEST)
        try:
            self.jacobian = self._rod_jacobian(self.accepted, self.accepted_shape)
        except EquilibriumError:
            return self._done(Outcome.GAVE_UP)
        return self._propose(now)

    def settled(self, observed, now, resolution=None):
        """Judge the last correction on the settled ``observed`` shape; return what next."""
        observed = np.asarray(observed, dtype=float)
        if resolution is not None:
            self.resolution = float(resolution)
        error = self.latest_error = self.error(observed)
        dq, ds = self.sent - self.accepted, observed - self.accepted_shape
        self._broyden(dq, ds)
        if error < self.best_error:
            self.rejected = 0
            self.accepted, self.accepted_shape = self.sent, observed
            self.best_error = error
            self.radius = min(2.0 * self.radius, self.settings.max_step)
            if error <= self.settings.tolerance:
                return self._done(Outcome.REACHED)
            if error <= NOISE_FLOOR * self.resolution:
                return self._done(Outcome.CLOSEST)
            return self._next(now)
        self.radius *= 0.5
        self.rejected += 1
        if self.rejected >= HOLD_AFTER:
            return self._done(Outcome.CLOSEST)
        # Worse: a shorter step from the last accepted poses in its place, sent from where the
        # grippers are (going back first costs a move and, with friction, does not restore
        # the shape).
        return self._next(now)

    def _next(self, now):
        if self.radius < self.settings.min_step:
            return self._done(Outcome.CLOSEST)
        if (self.corrections >= self.settings.max_corrections
                or now - self.started >= self.settings.time_limit):
            return self._done(Outcome.GAVE_UP)
        return self._propose(now)

    def _propose(self, now):
        """Send the damped least-squares step from the accepted poses, within the radius."""
        J = self.jacobian / self.scale                       # per scaled coordinate
        residual = (self.accepted_shape - self.target).ravel()
        sigma = np.linalg.norm(J, 2)
        mu = self.settings.damping * sigma
        step = np.linalg.solve(J.T @ J + mu ** 2 * np.eye(6), -J.T @ residual) / self.scale
        # Per gripper (rows: left, right): its move (x, y) and its turn (yaw).
        per_gripper = step.reshape(2, 3)
        moves = np.linalg.norm(per_gripper[:, :2], axis=1)
        turns = np.abs(per_gripper[:, 2])
        turn_limit = self.settings.max_turn * self.radius / self.settings.max_step
        limits = np.concatenate([[1.0], self.radius / moves[moves > self.radius],
                                 turn_limit / turns[turns > turn_limit]])
        limit = float(limits.min())
        step = limit * step
        # Halved while it may let the cable jump (at most four times: then it is short); a step
        # still unsafe then is not sent: no correction that lowers the error is.
        try:
            accepted, floor = self._accepted_state()
        except EquilibriumError:
            return self._done(Outcome.CLOSEST)
        for _ in range(5):
            if not self._risky(accepted, floor, step):
                break
            step = 0.5 * step
        else:
            return self._done(Outcome.CLOSEST)
        self.sent = self.accepted + step
        self.corrections += 1
        return Command(self.sent.copy(), None, self.best_error, self.corrections)

    def _accepted_state(self):
        """
        Return the rod's equilibrium at the accepted state and the margin (N/m) a step keeps.

        The margin is ``min_stability`` (in EI / L^3), or the state's own if it is less.
        Raises EquilibriumError where the rod has no equilibrium there.
        """
        rod = self.rod
        equilibrium = rod.equilibrium(rod.refine(self.accepted_shape), self.accepted)
        floor = self.settings.min_stability * rod.bend_stiffness / rod.cable_length ** 3
        if not rod.stable_beyond(equilibrium, floor):
            floor = rod.stability(equilibrium).margin
        return equilibrium, floor

    def _risky(self, accepted, floor, step):
        """
        Tell whether a step is unsafe: the rod, moved by it from ``accepted``, snaps.

        Or it ends less stable than ``floor`` (N/m): a real cable of another stiffness, near a
        fold of our rod, may already be past its own.
        """
        rod = self.rod
        poses = self.accepted + step
        try:
            nodes = rod.follow(accepted.nodes, np.array([self.accepted, poses]))[-1]
            end = rod.equilibrium(nodes, poses)
        except EquilibriumError:
            return True
        return not rod.stable_beyond(end, floor)

    def _done(self, outcome):
        return Command(None, outcome, self.best_error, self.corrections)

    def _rod_jacobian(self, poses, observed):
        """Return d(N nodes)/d(poses), (2 N, 6), of the rod's equilibrium nearest ``observed``."""
        equilibrium = self.rod.equilibrium(self.rod.refine(observed), poses)
        moved = self.rod.sensitivity(equilibrium)                 # (M, 2, 6)
        return self.rod.coarse(moved).reshape(-1, 6)

    def _broyden(self, dq, ds):
        """Correct the Jacobian by what a correction did: J dq = ds afterwards (Broyden)."""
        scaled = dq * self.scale
        norm = float(scaled @ scaled)
        if norm <= 0.0:
            return
        predicted = self.jacobian @ dq
        self.jacobian = self.jacobian + np.outer(ds.ravel() - predicted,
                                                 scaled * self.scale) / norm


class SettleDetector:
    """
    Tells when an observed cable has come to rest, and what its shape is, filtered.

    Observations (time, shape) come in at the tracker's rate, with its noise. The cable is at
    rest when the mean shape of the last ``window`` s and the mean shape of the ``window`` s
    before it differ by less than ``motion`` (m, largest node distance) plus four standard
    errors of the tracker's noise estimated from the same samples. The filtered shape is the
    last window's mean.
    """

    def __init__(self, window=0.5, motion=2e-4):
        self.window = float(window)
        self.motion = float(motion)
        self.samples = []
        self.resolution = 0.0

    def reset(self):
        """Forget the observations (the grippers were sent somewhere new)."""
        self.samples = []

    def add(self, now, shape):
        """Add an observation; return the filtered shape if the cable is at rest, else None."""
        self.samples.append((float(now), np.asarray(shape, dtype=float)))
        while self.samples and self.samples[0][0] < now - 2.0 * self.window:
            self.samples.pop(0)
        if self.samples[-1][0] - self.samples[0][0] < 1.9 * self.window:
            return None
        half = now - self.window
        older = np.array([s for t, s in self.samples if t < half])
        newer = np.array([s for t, s in self.samples if t >= half])
        if len(older) < 2 or len(newer) < 2:
            return None
        spread = np.sqrt(0.5 * (older.var(axis=0).mean() + newer.var(axis=0).mean()))
        noise = 4.0 * spread * np.sqrt(1.0 / len(older) + 1.0 / len(newer))
        moved = np.linalg.norm(newer.mean(axis=0) - older.mean(axis=0), axis=-1).max()
        if moved >= self.motion + noise:
            return None
        # The filtered shape's own standard error, per coordinate.
        self.resolution = float(spread / np.sqrt(len(newer)))
        return newer.mean(axis=0)


@dataclasses.dataclass(frozen=True)
class Step:
    """
    What the end of a plan asks for after an observation.

    Attributes
    ----------
    poses : GripperPoses or None
        Poses to send the grippers to now (a correction), or None.
    outcome : Outcome or None
        How the target ended, once it has; then ``error`` is the observed final error.
    error : float
        The best observed error so far (m, mean node distance; nan before the first judgement);
        with the outcome, the last observed one (where the cable ended).
    corrections : int
        Corrections sent.
    elapsed : float
        Seconds since the plan's last waypoint.
    replan : bool
        The cable left the plan (it rests farther from the target than predicted by more than
        ``deviation``): plan again from where it is instead of correcting it.

    """

    poses: GripperPoses = None
    outcome: Outcome = None
    error: float = np.nan
    corrections: int = 0
    elapsed: float = 0.0
    replan: bool = False


class EndOfPlan:
    """
    After a plan's last waypoint: wait until the cable settles, judge it, servo if allowed.

    Parameters
    ----------
    target : array_like, shape (N, 2)
        The shape wanted.
    poses : GripperPoses
        The plan's last poses (where the grippers were sent).
    began : float
        When the last waypoint went out (s, any monotonic clock the observations share).
    rod : scope_ros.rod.clamped.ClampedRod or None
        The planner's rod; None judges the outcome without correcting it.
    settings : ServoSettings, optional
        Tolerance and limits; ``time_limit`` also bounds the wait for the cable to settle.
    predicted, deviation : float, optional
        The plan's predicted final error and how much farther (m) the servoed cable may stay
        before it counts as having left the plan (servoing only; inf: never).
    departed : bool, optional
        The plan was stopped because the cable left it (:mod:`scope_ros.physical.monitor`):
        once at rest, it is planned again from there (servoing only).

    """

    def __init__(self, target, poses, began, rod=None, settings=None, predicted=np.nan,
                 deviation=np.inf, departed=False):
        self.settings = settings or ServoSettings()
        self.predicted = float(predicted)
        self.deviation = float(deviation)
        self.departed = bool(departed)
        self.target = np.asarray(target, dtype=float)
        self.poses = poses
        self._coordinates = poses.vector()
        self.began = float(began)
        self.servo = None if rod is None else ShapeServo(rod, self.target, self.settings)
        self.detector = SettleDetector()
        self.judged = False
        self.error = np.nan
        self.first_error = np.nan
        self.corrections = 0
        self.deadline = self.settings.time_limit
        self.returning = None

    def observe(self, now, shape):
        """Take an observed shape (N, 2) at ``now``; return the :class:`Step` it leads to."""
        elapsed = float(now) - self.began
        filtered = self.detector.add(now, shape)
        if filtered is None:
            if elapsed > self.deadline:
                # Never at rest: where it is now, as seen (unfiltered), is all there is.
                return self._stop(Outcome.GAVE_UP, shapes.shape_error(shape, self.target).mean,
                                  elapsed)
            return Step(error=self.error, corrections=self.corrections, elapsed=elapsed)
        resolution = self.detector.resolution
        if self.servo is None:
            error = self.first_error = shapes.shape_error(filtered, self.target).mean
            outcome = Outcome.REACHED if error <= self.settings.tolerance else Outcome.CLOSEST
            return Step(outcome=outcome, error=error, elapsed=elapsed)
        if self.returning is not None:
            error = shapes.shape_error(filtered, self.target).mean
            return Step(outcome=self.returning, error=error, corrections=self.corrections,
                        elapsed=elapsed)
        if not self.judged:
            error = shapes.shape_error(filtered, self.target).mean
            if self.departed:
                # Stopped on its way: the model plans its way on from where the cable is.
                self.first_error = error
                return Step(error=error, elapsed=elapsed, replan=True)
            self.judged = True
            command = self.servo.start(self._coordinates, filtered, now, resolution)
            self.first_error = command.error
        else:
            command = self.servo.settled(filtered, now, resolution)
        self.error, self.corrections = command.error, command.corrections
        if command.coordinates is not None:
            self.detector.reset()
        if command.outcome is not None:
            return self._stop(command.outcome, self.servo.latest_error, elapsed)
        return Step(GripperPoses.from_vector(command.coordinates), None, self.error,
                    command.corrections, elapsed)

    def _stop(self, outcome, error, elapsed):
        """
        End with ``outcome``, the cable ``error`` (m) from the target where it is now.

        A cable the servo could not bring within ``deviation`` of the prediction is not in the
        shape planned (another buckling mode: no correction of the final poses undoes it, while
        friction's drag, corrected, comes within it): it is planned again from where it is.

        Where the last correction left the cable worse than the best poses did (beyond what the
        noise can tell apart), the grippers go back to those poses first, and the outcome comes
        once the cable is at rest there; where the cable is worse than when servoing began
        (friction let go of it at the corrected poses), back to the plan's poses: servoing does
        not leave it worse than it found it.
        """
        servo = self.servo
        if (self.judged and outcome is not Outcome.REACHED and self.returning is None
                and np.isfinite(self.predicted)
                and min(error, servo.best_error) > self.predicted + self.deviation):
            return Step(error=error, corrections=self.corrections, elapsed=elapsed, replan=True)
        if servo is None or self.returning is not None or servo.sent is None:
            return Step(outcome=outcome, error=error, corrections=self.corrections,
                        elapsed=elapsed)
        margin = NOISE_FLOOR * servo.resolution
        back = None
        if error > self.first_error + margin:
            back = self.poses
        elif not np.array_equal(servo.sent, servo.accepted) and error > servo.best_error + margin:
            back = GripperPoses.from_vector(servo.accepted)
        if back is None:
            return Step(outcome=outcome, error=error, corrections=self.corrections,
                        elapsed=elapsed)
        self.returning = outcome
        self.deadline = max(self.deadline, elapsed + RETURN_GRACE)
        self.detector.reset()
        return Step(back, None, servo.best_error, self.corrections, elapsed)
