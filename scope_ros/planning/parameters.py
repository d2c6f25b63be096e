"""
The planner's parameters as data: names, defaults (config/planner.yaml), descriptions, ranges.

A :class:`Spec` row is plain Python, so the ROS-free planner (its settings, the offline runner,
the benchmark) reads the same table the node declares (:func:`scope_ros.ros.parameters.declare`
turns each row into a ParameterDescriptor).
"""

import dataclasses
import math
import typing

from scope_ros.core import guides
from scope_ros.planning.methods import Method


@dataclasses.dataclass(frozen=True)
class Spec:
    """One parameter: name, default, description, and optional range or choices."""

    name: str
    default: object
    description: str
    low: object = None
    high: object = None
    choices: tuple = ()
    rule: typing.Optional[typing.Callable] = None

    def check(self, value):
        """Return the reason ``value`` is refused, or None if it is acceptable."""
        if self.choices and value not in self.choices:
            return (f'{self.name} must be one of {", ".join(map(str, self.choices))}; '
                    f'got {value!r}')
        if self.rule is not None:
            return self.rule(self.name, value)
        return None


def _vector_3(name, value):
    """Return why ``value`` is not a vector of 3 finite numbers of size at most 100, or None."""
    values = list(value)
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        return f'{name} must be 3 finite numbers (x, y, z); got {values}'
    if math.hypot(*values) > 100.0:
        return f'{name} must be at most 100 m/s^2 in size; got {math.hypot(*values):.1f}'
    return None


PARAMETERS = (
    Spec('num_points', 20, 'N: nodes per shape; inputs of another size are resampled to it',
         3, 500),
    Spec('num_steps', 20, 'T: shapes per plan, start and target included', 3, 500),
    Spec('step_duration', 0.5, 'seconds between planned shapes (and streamed waypoints)',
         0.001, 60.0),
    Spec('w_smooth', 1.0, 'w1: weight of the smoothness term S', 1e-6, 1e6),
    Spec('w_guide', 0.1, 'w2: weight of the guide term M', 0.0, 1e6),
    Spec('length_tolerance', 0.01,
         'largest difference (m) between the target length and the cable length', 0.0, 1.0),
    Spec('guide', 'angle', 'SCOPE guide: angle (segment angles turned from start to target, '
         'at their lengths: the plans that compress least and run best) or linear '
         "(interpolation of every node, the paper's default)", choices=tuple(guides.GUIDES)),
    Spec('method', 'scope', 'planning method: scope (the convex problem), scope_inextensible '
         '(SCOPE, then convex refinements to every segment at its length), scope_physical '
         '(gripper poses whose elastic-rod equilibria follow the refined plan: the shapes the '
         'cable takes; in the plane on a table, in space hanging under gravity) or energy (the '
         'energy-based baseline, for comparison; seconds per plan)',
         choices=tuple(m.value for m in Method)),
    Spec('rod_subdivisions', 3, "scope_physical: links per cable segment of the planner's "
         'elastic rod (the mock gripper has its own)', 1, 10),
    Spec('stretch_stiffness', 2e4, "scope_physical: the planner's rod in stretch, EA (N); a "
         "real cable's is 1e4-1e5 N", 1e2, 1e9),
    Spec('bend_stiffness', 0.0447, "scope_physical: the planner's rod in bending, EI (N m^2); "
         "0.0447 is the energy baseline's, thin cables 1e-3 to 5e-3", 1e-6, 10.0),
    Spec('linear_density', 0.05, "scope_physical in space (dimension 3): the cable's mass per "
         'length (kg/m); it hangs under gravity (in the plane the table carries it)',
         1e-5, 100.0),
    Spec('gravity', [0.0, 0.0, -9.81], 'scope_physical in space: the gravity vector (m/s^2, '
         "in the cable's frame): 3 numbers, at most 100 m/s^2", rule=_vector_3),
    Spec('max_tension', 5.0, 'scope_physical: largest axial force (N) a plan may put in the '
         'cable (and on the grippers)', 0.01, 1000.0),
    Spec('min_stability', 4.0, 'scope_physical: least stability margin of every planned '
         "shape, in units of EI / L^3 (the rod's smallest stiffness with the clamps held; in "
         "space the lesser of it and a node's weight over L, a hanging cable's swing); a "
         'plan below it is published with a WARN naming the step', 0.0, 1000.0),
    Spec('reach_tolerance', 0.005, 'largest predicted distance (m, mean over nodes) between a '
         "plan's last shape and the target before the status says the target is not a resting "
         'shape of the cable (WARN)', 0.0, 1.0),
    Spec('solver_time_limit', 0.0, 'Clarabel time limit per plan (s); 0 = none; hitting it '
         'is a failure', 0.0, 3600.0),
    Spec('planar_tolerance', 0.001, 'largest distance (m) of any input point from the '
         "cable's plane (the current shape's z)", 0.0, 10.0),
    Spec('dimension', 2, "2: plan in the cable's plane (input z must be constant); 3: plan in "
         'space (Path z used; gripper orientation from the end tangents)', 2, 3),
    Spec('cable_length', 0.0, "the cable's length L (m) that plans keep and targets are "
         "checked against; 0 = the first current shape's, then kept (a new value or the "
         '~/reset_cable_length service renews it)', 0.0, 1000.0),
    Spec('max_compression', 0.25, 'a plan in which a shape is shorter than (1 - this) x L is '
         'refused (SCOPE compresses; scope_inextensible does not)', 0.0, 1.0),
    Spec('max_shape_age', 1.0, 'a target whose current_shape is older than this (s) is refused, '
         'and the state status warns; 0 = no limit', 0.0, 3600.0),
    Spec('replan_rate', 0.0, 'closed loop: while a plan streams, replan from the latest '
         'current_shape to its target over the remaining steps this often (Hz); 0 = off',
         0.0, 100.0),
    Spec('servo', True, 'scope_physical: after the last waypoint, correct the final gripper '
         'poses from the observed current_shape until it is within servo_tolerance of the '
         'target or stops improving (false: only judge where the cable came to rest)'),
    Spec('servo_tolerance', 0.001, 'mean node distance (m) to the target that counts as '
         'reached, once the observed cable has settled', 1e-5, 0.1),
    Spec('recovery_deviation', 0.005, 'scope_physical with servo: a cable servoing leaves '
         'this much (m, mean) farther from the target than predicted has left the plan (e.g. '
         'buckled into another mode): it is planned again from where it is (twice at most), then '
         'servoed',
         1e-4, 1.0),
    Spec('plan_deviation', 0.025, 'scope_physical with servo: while a plan runs, a cable this far '
         '(m, mean) from every planned shape so far has left its plan (snapped to the '
         'other side, buckled into another mode): the waypoints stop, and once the cable is at '
         'rest it is planned again from there; 0 = not watched', 0.0, 1.0),
    Spec('segment_tolerance', 0.001, 'scope_inextensible: a refinement that stops short of '
         'exact lengths (its iteration cap, solver_time_limit) still gives a plan, published '
         'with a WARN naming its largest segment error if that is at most this (m), refused '
         'beyond it; 0 = exact plans only', 0.0, 0.1),
    Spec('servo_time_limit', 30.0, 'seconds after the last waypoint within which the cable '
         'must settle and servoing end', 0.1, 600.0),
)

DEFAULTS = {spec.name: spec.default for spec in PARAMETERS}
"""Every parameter's default, by name (as config/planner.yaml sets them)."""
