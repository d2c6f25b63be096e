"""
Cables in the air: the hanging-cable tasks, their resting starts and targets (no ROS).

A cable of 0.6 m held by two grippers 0.4 m apart, both ends horizontal along x, hangs under
its weight: that is every task's start but the arch's. Each task moves the grippers to other
poses; the target is where the cable comes to rest when they are moved there (linearly, turning
the short way round) from the start: a resting shape of that cable, reached as a robot would
reach it.
The cable is MuJoCo's (the independent judge, :mod:`scope_ros.sim.mujoco_cable` in the air) or
the planner's hanging rod (:mod:`scope_ros.rod.hanging`, for quick tests).

Tasks (:data:`TASKS`): ``lift`` (the right end raised 0.15 m and turned 50 degrees up),
``swing`` (both grippers swung 70 degrees about the vertical through the middle), ``S`` (a
double curve in the vertical plane: the left end turned 60 degrees down, the right raised
0.15 m, 0.3 m from the left, and turned 30 degrees up), ``sideways`` (both ends turned 60
degrees out of the vertical plane), ``arch`` (a stiff cable, EI / (rho g L^3) = 1, arched up
between its grippers with its ends turned 20 degrees up, then turned 45 degrees up and brought
0.05 m closer: the middle rises); and ``random K``: poses drawn at random near the start's.

The arch starts with its ends turned up because a cable without a twist stiffness, arched up
between two clamps that both point along the line through them, is not at rest: turning the
whole arch about that line costs no bending (the clamped directions lie on it), and its weight
pulls it over; turned up 10 degrees, the arch is held (its stability margin 85 times the
weight's unit, :attr:`scope_ros.rod.hanging.HangingRod.stability_unit`).

A planar S with one inflection, held in the vertical plane, is not a resting shape of a cable
without a twist stiffness (this rod, and MuJoCo's flexcomp): it rests there only by symmetry,
and a small sideways push sends it 57 mm off (seen in MuJoCo), so the S here curves twice.
"""

import dataclasses

import numpy as np

from scope_ros.core.poses import GripperPoses

LENGTH = 0.6
"""The cable's length (m)."""

SPAN = 0.4
"""The grippers' distance at the start (m)."""

NUM_POINTS = 20
"""N."""


def _poses(left, left_direction, right, right_direction):
    """Return the clamps (12,): positions and unit directions."""
    unit = [np.asarray(d, dtype=float) / np.linalg.norm(d)
            for d in (left_direction, right_direction)]
    return np.concatenate([left, unit[0], right, unit[1]]).astype(float)


def _direction(yaw_deg, pitch_up_deg):
    """Return a unit direction: turned ``yaw`` about z from x, tilted ``pitch_up`` above."""
    yaw, pitch = np.deg2rad(yaw_deg), np.deg2rad(pitch_up_deg)
    return np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])


START = _poses([0.0, 0.0, 0.0], [1, 0, 0], [SPAN, 0.0, 0.0], [1, 0, 0])
"""A task's start: the grippers 0.4 m apart, both ends horizontal along x."""

ARCH_START = _poses([0.0, 0.0, 0.0], _direction(0, 20), [SPAN, 0.0, 0.0], _direction(0, -20))
"""The arch's start: the grippers 0.4 m apart, their ends turned 20 degrees up."""


def _swing(poses, degrees):
    """Return the clamps turned ``degrees`` about the vertical through the grippers' middle."""
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    middle = 0.5 * (poses[0:3] + poses[6:9])
    out = poses.copy()
    for offset in (0, 6):
        out[offset:offset + 3] = middle + turn @ (poses[offset:offset + 3] - middle)
        out[offset + 3:offset + 6] = turn @ poses[offset + 3:offset + 6]
    return out


TASKS = {
    'lift': _poses([0.0, 0.0, 0.0], [1, 0, 0], [SPAN, 0.0, 0.15], _direction(0, 50)),
    'swing': _swing(START, 70.0),
    'S': _poses([0.0, 0.0, 0.0], _direction(0, -60), [0.3, 0.0, 0.15], _direction(0, 30)),
    'sideways': _poses([0.0, 0.0, 0.0], _direction(60, 0), [SPAN, 0.0, 0.0],
                       _direction(-60, 0)),
    'arch': _poses([0.025, 0.0, 0.0], _direction(0, 45), [SPAN - 0.025, 0.0, 0.0],
                   _direction(0, -45)),
}
"""Each task's target clamps (12,): positions and directions of the left and right grippers."""

STARTS = {'arch': ARCH_START}
"""Tasks whose start is not START: their cable starts arched up between its grippers."""

STIFF = {'arch': 1.0}
"""Tasks of their own cable: its EI / (rho g L^3)."""


def random_poses(seed):
    """Return random target clamps near the start's: 0.1 m and 40 degrees at the most."""
    rng = np.random.default_rng(seed)
    out = START.copy()
    for offset in (0, 6):
        out[offset:offset + 3] += rng.uniform(-0.1, 0.1, 3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.deg2rad(rng.uniform(10.0, 40.0))
        d = out[offset + 3:offset + 6]
        # Rodrigues: the direction turned by ``angle`` about ``axis``.
        out[offset + 3:offset + 6] = (d * np.cos(angle) + np.cross(axis, d) * np.sin(angle)
                                      + axis * (axis @ d) * (1.0 - np.cos(angle)))
    if np.linalg.norm(out[6:9] - out[0:3]) > 0.95 * LENGTH:
        out[6:9] = out[0:3] + 0.9 * LENGTH * (out[6:9] - out[0:3]) / np.linalg.norm(
            out[6:9] - out[0:3])
    return out


def start_poses(name):
    """Return a task's start clamps (12,)."""
    return STARTS.get(name, START)


def target_poses(name):
    """Return a task's target clamps (12,): a name of TASKS or ``random K``."""
    if name.startswith('random'):
        return random_poses(int(name.split()[1]))
    if name not in TASKS:
        raise ValueError(f'unknown task {name!r}; known: {", ".join(TASKS)}, random K')
    return TASKS[name]


def straight(num_points=NUM_POINTS):
    """Return a straight cable along x from the origin (N, 3)."""
    x = np.linspace(0.0, LENGTH, num_points)
    return np.column_stack([x, np.zeros(num_points), np.zeros(num_points)])


def arc(num_points=NUM_POINTS, up=False):
    """
    Return the cable (N, 3) bent along a circle from the origin to (SPAN, 0, 0), down or up.

    Where the cables are first placed: bent already, so that no straight rod has to choose a
    side to buckle to.
    """
    # Half the arc's angle: sin(a) / a = SPAN / LENGTH, by Newton's method.
    a = 1.5
    for _ in range(50):
        a -= (np.sin(a) / a - SPAN / LENGTH) / ((a * np.cos(a) - np.sin(a)) / a ** 2)
    radius = LENGTH / (2.0 * a)
    angles = np.linspace(-a, a, num_points)
    sign = 1.0 if up else -1.0
    x = SPAN / 2.0 + radius * np.sin(angles)
    z = sign * radius * (np.cos(angles) - np.cos(a))
    return np.column_stack([x, np.zeros(num_points), z])


@dataclasses.dataclass(frozen=True)
class Cable:
    """A cable in the air: its bending stiffness (N m^2) and mass per length (kg/m)."""

    bend_stiffness: float = 0.02
    linear_density: float = 0.05

    @property
    def weight_ratio(self):
        """Return EI / (rho g L^3): bending against weight."""
        return self.bend_stiffness / (self.linear_density * 9.81 * LENGTH ** 3)

    @classmethod
    def of_ratio(cls, ratio, linear_density=0.05):
        """Return the cable of a stiffness-to-weight ratio EI / (rho g L^3)."""
        return cls(ratio * linear_density * 9.81 * LENGTH ** 3, linear_density)


def to_gripper_poses(clamps):
    """Return clamps (12,) as GripperPoses (x axes along the clamped directions)."""
    clamps = np.asarray(clamps, dtype=float)
    return GripperPoses.along(np.stack([clamps[0:3], clamps[6:9]]),
                              np.stack([clamps[3:6], clamps[9:12]]))


def on_rod(cable, poses, first, num_points=NUM_POINTS, subdivisions=3):
    """
    Return the resting shapes (K, N, 3) of the planner's hanging rod moved along ``poses``.

    ``poses`` (K, 12): from the ``first`` shape (N, 3) held at its own ends, to each in turn.
    """
    from scope_ros.rod.hanging import HangingRod
    rod = HangingRod(num_points, LENGTH, subdivisions, bend_stiffness=cable.bend_stiffness,
                     linear_density=cable.linear_density, stretch_stiffness=2e4)
    out = rod.follow(rod.refine(first), np.vstack([rod.poses_of(first), poses]))
    return np.array([rod.coarse(nodes) for nodes in out[1:]])


def on_mujoco(cable, poses, first, num_points=NUM_POINTS, move_time=2.0, settle_time=5.0):
    """Return MuJoCo's cable's resting shapes (K, N, 3), moved to each of ``poses`` in turn."""
    from scope_ros.sim.mujoco_cable import MujocoCable
    simulated = MujocoCable(first, properties(cable, len(first)))
    out = []
    for clamps in poses:
        simulated.step(to_gripper_poses(clamps), move_time)
        out.append(simulated.settle(settle_time))
    return np.array(out)


def properties(cable, num_points=NUM_POINTS, subdivisions=3):
    """
    Return MuJoCo's CableProperties of a cable in the air, of N nodes.

    Its radius is 3 mm, or less where MuJoCo's vertices would be closer than its diameter
    (which MuJoCo refuses): in the air, with no contacts, the radius sets nothing but the
    Young's modulus that gives the cable its EI.
    """
    from scope_ros.sim.mujoco_cable import CableProperties
    spacing = LENGTH / ((num_points - 1) * subdivisions)
    return CableProperties(bend_stiffness=cable.bend_stiffness,
                           linear_density=cable.linear_density,
                           radius=min(0.003, 0.45 * spacing), air=True)


def cable_of(name, cable=None):
    """Return a task's cable: its own (STIFF), or ``cable`` (the default Cable if None)."""
    if name in STIFF:
        return Cable.of_ratio(STIFF[name])
    return cable or Cable()


def task(name, cable=None, cable_model=on_rod, num_points=NUM_POINTS):
    """
    Return a task's start and target (each (N, 3)): resting shapes of the cable.

    ``cable_model`` moves the cable: :func:`on_rod` (the planner's hanging rod) or
    :func:`on_mujoco` (MuJoCo's cable, the judge). The cable is placed bent (an arc, down or,
    for the tasks of STARTS, up), held at the start's poses, then moved to the target's.
    """
    first = arc(num_points, up=name in STARTS)
    rest = cable_model(cable_of(name, cable), np.array([start_poses(name), target_poses(name)]),
                       first, num_points)
    return rest[0], rest[1]
