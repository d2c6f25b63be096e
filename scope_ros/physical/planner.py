"""
``method: scope_physical``: stable equilibria of the rod, with poses a robot can run.

Every planned shape is a stable equilibrium of the rod, and the gripper poses that hold them
move as a robot can run them.

SCOPE (refined towards exact segment lengths, angle guide by default) gives the shapes the cable
should pass through: a guide, which need not be exact. The rod cannot take most of them: a cable
held at two poses settles into the equilibrium those poses and its history allow. So the poses
of every step are chosen together (:mod:`scope_ros.physical.poses`): the rod's equilibria as
close as they come to SCOPE's shapes along the way and to the target at the end, the poses
moving smoothly, no link pulled beyond ``max_tension``. Then every step is checked: its stability
margin (the rod's stiffness against its softest motion, clamps held) and the way to it (the
cable followed along the poses in small increments, as a moved cable goes, must come to every
planned equilibrium: no fold and no snap lies between).
A plan through a fold is refused; one whose margin stays below ``min_stability`` is planned with
the step named (docs/planning-methods.md).
"""

import dataclasses
import time
import typing

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.planner import Planner
from scope_ros.core.result import failure, PlanResult, Status
from scope_ros.physical.poses import (directions, END_WEIGHT, END_WEIGHT_IN_AIR,
                                      initial_poses, PoseSearch, rigid_poses)
from scope_ros.rod.clamped import ClampedRod, EquilibriumError
from scope_ros.rod.hanging import GRAVITY, HangingRod, LINEAR_DENSITY

REFERENCE_TOLERANCE = 1e-4
"""Segment-length tolerance (m) of the refined SCOPE plan the rod follows: the rod's own
shapes differ from it by millimetres."""

REFERENCE_ITERATIONS = 20
"""Refinement iterations the reference may take: its last iterate guides, exact or not."""

STRETCH_STIFFNESS = 2e4
"""The planner's rod in stretch, k_s (N): a real cable's order (1e4-1e5 N), so that a plan
cannot reach a shape by pulling (0.17 mm of stretch at 5 N over 0.7 m)."""

MAX_TENSION = 5.0
"""Largest axial force (N) a plan may put in the cable (and on the grippers)."""

MIN_STABILITY = 4.0
"""Least stability margin a plan's steps should keep, in units of EI / L^3 (the stiffness of
the cable's softest mode as a whole, 0.14 N/m for the baseline's cable): below about that,
MuJoCo's cable and the planner's rod part by more than half a millimetre at the target."""

OTHER_GUIDE = {'angle': 'linear', 'linear': 'angle'}
"""The guide whose poses a plan searches from when its own guide's lead the cable astray."""

BRANCH_MATCH = 1e-5
"""The cable, followed along the planned poses, must come to every planned equilibrium
within this (m): else the plan's shape is one it cannot reach without snapping."""


class Follow(typing.NamedTuple):
    """
    The cable moved along a plan's poses (:meth:`PhysicalPlanner.check`).

    Attributes
    ----------
    fold : str or None
        Why it does not take the planned shapes (a fold on its way, another branch); None
        where it does.
    followed : numpy.ndarray
        The nodes it comes to at each step.
    reached : int
        The steps it reaches before a fold (all of them without one).
    snap : float or None
        Where the plan lets the cable snap at its first move: the fraction of that move at
        which it does, after which it lands on the plan (None: no snap).

    """

    fold: typing.Optional[str]
    followed: np.ndarray
    reached: int
    snap: typing.Optional[float] = None


@dataclasses.dataclass(frozen=True)
class Plan:
    """
    What a physical plan leaves for a replan.

    Its poses, equilibria, reference and the net directions of its poses (a replan's: those
    of the plan it continues).
    """

    result: PlanResult
    poses: np.ndarray
    nodes: np.ndarray
    reference: np.ndarray
    directions: np.ndarray


class PhysicalPlanner:
    """
    Plans with ``method: scope_physical``; keeps SCOPE's problems and the last plan.

    Parameters
    ----------
    planner : scope_ros.core.Planner, optional
        SCOPE's planner for the reference shapes (a new one by default).
    subdivisions : int
        Links per cable segment of the planner's rod.
    stretch_stiffness, bend_stiffness : float, optional
        The rod's k_s (N) and k_b = EI (N m^2): STRETCH_STIFFNESS and the baseline's k_b by
        default.
    max_tension : float
        Largest axial force (N) of any link in a plan.
    min_stability : float
        Least stability margin, in the rod's unit (EI / L^3; a hanging cable's may be its
        weight's, :attr:`scope_ros.rod.hanging.HangingRod.stability_unit`), below which a plan
        is reported.
    linear_density : float
        In space: the cable's mass per length (kg/m); the rod hangs under gravity.
    gravity : array_like, shape (3,)
        In space: the gravity vector (m/s^2), down z by default. In the plane the table
        carries the cable: no gravity.

    """

    def __init__(self, planner=None, subdivisions=3, stretch_stiffness=None,
                 bend_stiffness=None, max_tension=MAX_TENSION, min_stability=MIN_STABILITY,
                 linear_density=LINEAR_DENSITY, gravity=GRAVITY):
        self.planner = planner or Planner()
        self.subdivisions = int(subdivisions)
        self.stiffness = {'stretch_stiffness': STRETCH_STIFFNESS if stretch_stiffness is None
                          else float(stretch_stiffness)}
        if bend_stiffness is not None:
            self.stiffness['bend_stiffness'] = float(bend_stiffness)
        self.max_tension = float(max_tension)
        self.min_stability = float(min_stability)
        self.weight = {'linear_density': float(linear_density),
                       'gravity': np.array(gravity, dtype=float).reshape(3)}
        self.last = None

    def rod(self, num_points, cable_length, dimension=2):
        """Return the planner's rod for a cable of N nodes and length L: planar, or hanging."""
        if dimension == 3:
            return HangingRod(num_points, cable_length, self.subdivisions, **self.stiffness,
                              **self.weight)
        return ClampedRod(num_points, cable_length, self.subdivisions, **self.stiffness)

    def plan(self, start, target, num_steps, guide='angle', w_smooth=1.0, w_guide=0.1,
             cable_length=None, warm_start=None, time_limit=None, snap_start=False):
        """
        Plan T stable equilibria of the rod from ``start`` towards ``target`` (both (N, d)).

        In the plane (d = 2) the planar rod, in space (d = 3) the rod hanging under gravity.

        Takes :func:`scope_ros.core.plan`'s arguments (the guide and weights of the reference
        SCOPE plan). ``warm_start``, the last plan this planner made, when the plan replans its
        remaining steps from the cable's shape now (a closed-loop replan): its poses and
        equilibria are the first guesses, its reference the shapes to follow. ``time_limit``
        bounds the plan. ``snap_start``, for a cable that came to rest off its plan (on another
        branch of the rod's equilibria, perhaps, a W for a U), lets the first move snap it,
        where it lands on the plan (checked: :meth:`check`); the plan then warns of it.

        Returns
        -------
        PlanResult
            ``Status.CONVERGED``: every step a stable equilibrium, no fold between steps;
            ``final_error`` the last equilibrium's mean node distance to the target,
            ``min_stability`` and ``max_tension`` its margin and largest force.

        """
        began = time.perf_counter()
        start = np.asarray(start, dtype=float)
        target = np.asarray(target, dtype=float)
        if start.ndim != 2 or start.shape[1] not in (2, 3) or target.shape != start.shape:
            raise ValueError(f'scope_physical plans shapes (N, 2) or (N, 3): start '
                             f'{start.shape} and target {target.shape}')
        if cable_length is None:
            cable_length = float(shapes.length(start))
        deadline = None if not time_limit else began + float(time_limit)
        rod = self.rod(len(start), cable_length, start.shape[1])

        def failed(status, reason, compiled=False):
            return dataclasses.replace(
                failure(status, reason, cable_length, cable_length / (len(start) - 1),
                        time.perf_counter() - began, 'scope_physical'), compiled=compiled)

        def timed_out(compiled):
            return failed(Status.TIME_LIMIT, f'time_limit {time_limit} s was hit', compiled)

        def refined(name):
            """Return SCOPE refined towards exact lengths with a guide: the rod's reference."""
            return self.planner.plan_inextensible(
                start, target, num_steps, name, w_smooth, w_guide, cable_length=cable_length,
                time_limit=time_limit, tolerance=REFERENCE_TOLERANCE,
                max_iterations=REFERENCE_ITERATIONS, keep_last=True)

        seed = self._seed(warm_start, num_steps, start.shape)
        compiled, kept_directions, search = False, None, 0
        if seed is None:
            reference = refined(guide)
            if reference.trajectory is None:
                return failed(reference.status,
                              f'the reference SCOPE plan failed: {reference.reason}')
            wanted, compiled = reference.trajectory, reference.compiled
            if rod.dimension == 3:
                # SCOPE's shapes know no weight: the poses that hold them as they are turn the
                # ends of a hanging cable this way and that (a swing's reference tilts them
                # 4 degrees at its first step, and the cable, moved so, snaps over).
                guess_poses = rigid_poses(rod, start, target, num_steps)
            else:
                guess_poses = initial_poses(rod, wanted)
            guess_nodes = None
        else:
            wanted, guess_poses, guess_nodes, kept_directions = seed
        try:
            first = rod.equilibrium(rod.refine(start), rod.poses_of(start))
            try:
                state, search = self._search(rod, first, wanted, target, guess_poses,
                                             guess_nodes, kept_directions, deadline)
            except EquilibriumError:
                if seed is not None:
                    raise
                # The guide's own poses led the rod's Newton astray: the other guide's poses
                # turn the wrists differently; the same shapes are searched from them.
                other = refined(OTHER_GUIDE[guide])
                if other.trajectory is None:
                    raise
                state, search = self._search(rod, first, wanted, target,
                                             initial_poses(rod, other.trajectory), None,
                                             kept_directions, deadline)
            if state is None:
                return timed_out(compiled)
            fold, followed, reached, snap = self.check(rod, state, snap_start)
            if fold is not None and seed is None:
                # The guide's own shapes led the cable to a branch it leaves. The other
                # guide's poses turn the wrists differently at the start: search from them,
                # for the same shapes.
                other = refined(OTHER_GUIDE[guide])
                retry = None
                if other.trajectory is not None:
                    try:
                        retry, iterations = self._search(
                            rod, first, wanted, target, initial_poses(rod, other.trajectory),
                            None, kept_directions, deadline)
                    except EquilibriumError:
                        # Those poses lead the rod's Newton astray (a 60-node arch's did):
                        # the followed prefix below is the way left.
                        iterations = 0
                    else:
                        if retry is None:
                            return timed_out(compiled)
                    search += iterations
                if retry is not None:
                    retried = self.check(rod, retry, snap_start)
                    if retried.fold is None:
                        state, (fold, followed, reached, snap) = retry, retried
            if fold is not None:
                # Search again from the way the cable does go (to the fold, then holding
                # still), taking only poses along which it comes to the equilibria planned.
                poses = state.poses.copy()
                poses[reached:] = poses[reached - 1]
                followed[reached:] = followed[reached - 1]
                state, iterations = self._search(
                    rod, first, wanted, target, poses, followed, kept_directions, deadline,
                    admissible=lambda trial: self.check(rod, trial).fold is None)
                search += iterations
                if state is None:
                    return timed_out(compiled)
                fold, snap = self.check(rod, state).fold, None
        except EquilibriumError as error:
            return failed(Status.NOT_CONVERGED, f'no equilibrium path: {error}', compiled)
        if fold is not None:
            return failed(Status.NOT_CONVERGED, fold, compiled)
        margins = state.margins
        trajectory = np.array([rod.coarse(e.nodes) for e in state.equilibria])
        final_error = shapes.shape_error(trajectory[-1], target).mean
        tension = float(np.max(rod.stretch_stiffness * (
            np.linalg.norm(np.diff(state.nodes, axis=1), axis=-1) / rod.rest - 1.0)))
        reason, warning = self._reason(rod, margins, final_error, tension, snap)
        result = PlanResult(
            trajectory=trajectory, status=Status.CONVERGED, reason=reason, warning=warning,
            solve_time=time.perf_counter() - began, cable_length=cable_length,
            segment_length=cable_length / (len(start) - 1), solve_path='scope_physical',
            compiled=compiled, iterations=search, final_error=final_error,
            min_stability=float(margins.min()), max_tension=tension)
        self.last = Plan(result, state.poses, state.nodes, wanted,
                         directions(rod, state.poses) if kept_directions is None
                         else kept_directions)
        return result

    @staticmethod
    def scale(rod):
        """Return the unit (N/m) of the stability margin's threshold: the rod's own."""
        return rod.stability_unit

    def _search(self, rod, first, wanted, target, guess_poses, guess_nodes, kept_directions,
                deadline, admissible=None):
        """
        Return the searched PoseState (None past the deadline) and its iterations.

        ``admissible`` (a predicate on trial states), where given, is what every accepted step
        of the search must satisfy.
        """
        guess_poses = np.array(guess_poses, dtype=float)
        guess_poses[0] = first.poses
        if guess_nodes is None:
            # The first guess of every step's shape is where the cable goes when the grippers
            # take the first guess of the poses: the branch a real cable would be on.
            try:
                guess_nodes = rod.follow(first.nodes, guess_poses)
            except EquilibriumError as error:
                # No way along those poses beyond step error.index: each later step from its
                # reference shape, and the check after the search says whether that holds.
                guess_nodes = np.array([first.nodes] + [rod.refine(shape)
                                                        for shape in wanted[1:]])
                if error.index > 1:
                    guess_nodes[:error.index] = rod.follow(first.nodes,
                                                           guess_poses[:error.index])
                if rod.dimension == 3:
                    # A hanging cable's reference shape, which knows no weight, is a poor
                    # start for Newton (a soft cable's took 60 steps and stopped): past the
                    # fold the guess goes on from the cable where it landed, step by step.
                    for t in range(max(error.index, 1), len(guess_poses)):
                        try:
                            guess_nodes[t] = rod.equilibrium(guess_nodes[t - 1],
                                                             guess_poses[t]).nodes
                        except EquilibriumError:
                            break
        equilibria = [first] + rod.equilibria(guess_nodes[1:], guess_poses[1:])
        search = PoseSearch(rod, wanted, target, self.max_tension,
                            self.min_stability * self.scale(rod), kept_directions,
                            END_WEIGHT_IN_AIR if rod.dimension == 3 else END_WEIGHT,
                            hold=rod.dimension == 3)
        state = search.state(guess_poses, equilibria)
        state, iterations = search.search(
            state, lambda: deadline is not None and time.perf_counter() > deadline,
            admissible=admissible)
        if deadline is not None and time.perf_counter() > deadline:
            return None, iterations
        return state, iterations

    @staticmethod
    def check(rod, state, snap_start=False):
        """
        Return the :class:`Follow` of a plan: why the cable would not take its shapes, if not.

        The grippers move linearly from one step's poses to the next: the cable, moved so in
        small increments from the start (ClampedRod.follow), must come to every planned
        equilibrium (within BRANCH_MATCH). Where it finds no equilibrium to go on to, or snaps,
        a fold lies on its way (its nodes from there are the plan's); where it comes to
        another, the plan's is a second equilibrium of those poses it cannot reach. With
        ``snap_start``, a fold on the first move is allowed where the cable, landed past it
        (ClampedRod.snap), comes to the planned equilibria from there.
        """
        start = state.equilibria[0].nodes
        try:
            followed = rod.follow(start, state.poses)
            snap = None
        except EquilibriumError as error:
            if not (snap_start and error.index == 1):
                followed = state.nodes.copy()
                if error.index > 1:
                    followed[:error.index] = rod.follow(start, state.poses[:error.index])
                return Follow(f'the plan passes a fold of the rod: {error}', followed,
                              error.index)
            try:
                landed = rod.snap(start, state.poses[0], state.poses[1])
                followed = np.concatenate([start[None], rod.follow(landed.nodes,
                                                                   state.poses[1:])])
            except EquilibriumError as after:
                return Follow(f'the plan passes a fold of the rod: {error}; snapped there, '
                              f'the cable {after}', state.nodes.copy(), 1)
            snap = landed.fraction
        apart = np.abs(followed - state.nodes).max(axis=(1, 2))
        away = np.flatnonzero(apart > BRANCH_MATCH)
        if away.size:
            t = int(away[0])
            return Follow(f"the plan leaves the cable's branch between steps {t - 1} and {t}: "
                          f'moved there, the cable rests {1e3 * apart[t]:.1f} mm from the '
                          f'planned shape of step {t} (it could get there only by snapping)',
                          followed, len(followed))
        return Follow(None, followed, len(followed), snap)

    def _reason(self, rod, margins, final_error, tension, snap=None):
        """Return the plan's reason and its warning ('' when its margins are healthy, no snap)."""
        least = int(np.argmin(margins))
        relative = margins[least] / self.scale(rod)
        unit = rod.stability_unit_name
        reason = (f'every step a stable equilibrium of the rod (least margin '
                  f'{margins[least]:.2f} N/m at step {least}, {relative:.1f} {unit}; largest '
                  f'force {tension:.1f} N); the last {1e3 * final_error:.2f} mm (mean) from the '
                  'target')
        warning = ''
        if relative < self.min_stability:
            warning = (f'step {least} holds its shape with a stability margin of '
                       f'{relative:.1f} {unit}, below min_stability {self.min_stability:.1f}: '
                       'a small disturbance may make the cable snap there')
        if snap is not None:
            # Not a fault: a cable resting on another branch may have no other way onto the
            # plan. But it moves fast there, and the robot's operator should know.
            snapping = (f'the first move snaps the cable (at {100 * snap:.0f}% of it) out of '
                        'the shape it rests in, onto the plan')
            warning = f'{warning}; {snapping}' if warning else snapping
        return reason, warning

    def _seed(self, warm_start, num_steps, shape):
        """
        Return what a replan starts from: the last plan's last ``num_steps`` steps.

        Its reference, poses and nodes there, and the net directions of its poses.

        None unless ``warm_start`` is this planner's last plan, with more steps than that of
        this cable. A replan's step 0 is the slot the grippers are heading for; its last step
        the previous plan's last slot, so the steps line up from the end.
        """
        last = self.last
        if last is None or warm_start is None or warm_start is not last.result:
            return None
        if last.reference.shape[1:] != shape or len(last.reference) <= num_steps:
            return None
        return (last.reference[-num_steps:], last.poses[-num_steps:], last.nodes[-num_steps:],
                last.directions)
