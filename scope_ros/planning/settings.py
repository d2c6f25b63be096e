"""
What a job is planned with: the planner's parameters, typed, nested by what they govern.

:meth:`Settings.from_values` builds them once per accepted parameter update from the parameters'
values (the node's, or :data:`scope_ros.planning.parameters.DEFAULTS` offline); a job keeps the
settings of the moment its request arrived, whatever changes later. A parameter's "0 = off"
becomes None here, so no code compares against a sentinel.
"""

import dataclasses
import typing

from scope_ros.physical.servo import ServoSettings
from scope_ros.planning.methods import Method


def _positive(value):
    """Return a parameter whose 0 means "none" as None, any other value as a float."""
    return float(value) if value > 0.0 else None


@dataclasses.dataclass(frozen=True)
class RequestSettings:
    """
    How a request's shapes are read and checked.

    Attributes
    ----------
    num_points : int
        N: nodes per shape.
    dimension : int
        2 (in the cable's plane) or 3 (in space).
    length_tolerance, planar_tolerance : float
        m: the target's length against the cable's; any point's distance from the plane (2D).
    cable_length : float or None
        L (m) as set; None: the first planned-from current shape's, kept until renewed.
    max_shape_age : float or None
        s: a current shape older than this is not planned from; None: no limit.

    """

    num_points: int
    dimension: int
    length_tolerance: float
    planar_tolerance: float
    cable_length: typing.Optional[float]
    max_shape_age: typing.Optional[float]


@dataclasses.dataclass(frozen=True)
class ScopeSettings:
    """SCOPE's objective: the weights w1, w2 and the guide's name."""

    w_smooth: float
    w_guide: float
    guide: str


@dataclasses.dataclass(frozen=True)
class RodSettings:
    """
    The planner's rod (``scope_physical``, and the energy baseline in space).

    Attributes
    ----------
    subdivisions : int
        Links per cable segment.
    stretch_stiffness, bend_stiffness : float
        EA (N) and EI (N m^2).
    max_tension, min_stability : float
        A plan's limits: N; the stability margin's unit (the rod's).
    linear_density : float
        kg/m: the cable's weight in space (in the plane the table carries it).
    gravity : tuple of float
        m/s^2 (3): the gravity vector in space.

    """

    subdivisions: int
    stretch_stiffness: float
    bend_stiffness: float
    max_tension: float
    min_stability: float
    linear_density: float
    gravity: tuple


@dataclasses.dataclass(frozen=True)
class LoopSettings:
    """
    The closed loop around a running plan.

    Attributes
    ----------
    servo : bool
        Servo the final poses of a physical plan (else only judge where the cable rests).
    servo_tolerance, servo_time_limit : float
        m (mean) that counts as reached; s within which servoing ends.
    recovery_deviation : float
        m beyond the prediction at which a servoed cable has left its plan.
    plan_deviation : float or None
        m from every planned shape so far at which a running plan is stopped; None: not watched.
    replan_rate : float or None
        Hz at which a streaming plan is planned again from the current shape; None: off.

    """

    servo: bool
    servo_tolerance: float
    servo_time_limit: float
    recovery_deviation: float
    plan_deviation: typing.Optional[float]
    replan_rate: typing.Optional[float]

    def servo_settings(self):
        """Return the servo's :class:`~scope_ros.physical.servo.ServoSettings`."""
        return ServoSettings(tolerance=self.servo_tolerance, time_limit=self.servo_time_limit)


@dataclasses.dataclass(frozen=True)
class AcceptanceSettings:
    """What a plan must meet to be sent, and when its status warns."""

    reach_tolerance: float
    max_compression: float
    segment_tolerance: float


@dataclasses.dataclass(frozen=True)
class Settings:
    """
    Everything one job is planned and run with.

    Attributes
    ----------
    method : Method
        The planning method.
    num_steps : int
        T: shapes per plan (a replan's: the steps that remain).
    step_duration : float
        Seconds between planned shapes and streamed waypoints.
    time_limit : float or None
        Seconds a plan may take; None: no limit.
    request, scope, rod, loop, acceptance
        The nested settings.

    """

    method: Method
    num_steps: int
    step_duration: float
    time_limit: typing.Optional[float]
    request: RequestSettings
    scope: ScopeSettings
    rod: RodSettings
    loop: LoopSettings
    acceptance: AcceptanceSettings

    @classmethod
    def from_values(cls, values):
        """Build from the parameters' values by name (extra names are ignored)."""
        v = values
        return cls(
            method=Method(v['method']), num_steps=int(v['num_steps']),
            step_duration=float(v['step_duration']),
            time_limit=_positive(v['solver_time_limit']),
            request=RequestSettings(
                int(v['num_points']), int(v['dimension']), float(v['length_tolerance']),
                float(v['planar_tolerance']), _positive(v['cable_length']),
                _positive(v['max_shape_age'])),
            scope=ScopeSettings(float(v['w_smooth']), float(v['w_guide']), str(v['guide'])),
            rod=RodSettings(int(v['rod_subdivisions']), float(v['stretch_stiffness']),
                            float(v['bend_stiffness']), float(v['max_tension']),
                            float(v['min_stability']), float(v['linear_density']),
                            tuple(float(g) for g in v['gravity'])),
            loop=LoopSettings(bool(v['servo']), float(v['servo_tolerance']),
                              float(v['servo_time_limit']), float(v['recovery_deviation']),
                              _positive(v['plan_deviation']), _positive(v['replan_rate'])),
            acceptance=AcceptanceSettings(float(v['reach_tolerance']),
                                          float(v['max_compression']),
                                          float(v['segment_tolerance'])))

    def with_steps(self, num_steps):
        """Return these settings for a plan of ``num_steps`` shapes (a replan's)."""
        return dataclasses.replace(self, num_steps=int(num_steps))

    @property
    def servoed(self):
        """
        Tell whether a plan ends in servoing (and is watched): a physical method, servo on.

        In the plane only: the servo and the plan monitor use the planar rod's Jacobian and
        shapes; in space a physical plan is judged where the cable comes to rest.
        """
        return (self.loop.servo and self.method.capabilities.physical
                and self.request.dimension == 2)
