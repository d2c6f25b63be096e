r"""
A planar elastic rod clamped by two grippers: energy, gradient, banded Hessian, equilibria.

The rod has ``subdivisions`` links per segment of the N-node cable (M = (N - 1) s + 1 nodes,
rest length l_r = L / (M - 1)), with the baseline's stiffnesses per unit length:

.. math::

    E = \tfrac12 K_s \sum_j (|e_j| - l_r)^2 + \tfrac12 K_b \sum_i \theta_i^2,
    \qquad K_s = k_s / l_r,\; K_b = k_b / l_r

(k_s = 4849.1 N, k_b = 0.0447 N m^2), theta_i the turning angle at node i, ``atan2(a x b, a . b)``
of its two segments (the baseline's ``atan`` below 90 degrees). Each gripper clamps one end
segment of the cable: the left one holds nodes 0..s on a straight line of rest spacing along its
yaw from its position, the right one nodes M-1-s..M-1 ending at its position. So node 1 of the
N-node cable is one segment length along the left gripper's yaw, as the mock and the planner's
waypoints have it (docs/method.md, section 8).

Each node couples to its two neighbours on each side, so the Hessian over the free nodes is
banded (five sub-diagonals): an equilibrium is a few Newton steps of O(M) each, and its
sensitivity to the six pose coordinates is six more banded solves (implicit function theorem).
The arithmetic is compiled (:mod:`scope_ros.rod.kernel`); this module holds the rod's
parameters and shapes and gives the kernel's answers their types.
"""

import dataclasses
import typing

import numpy as np

from scope_ros.core.motion import YAW_LENGTH
from scope_ros.rod import banded, kernel
from scope_ros.rod.energy import BEND_STIFFNESS, STRETCH_STIFFNESS

BAND = kernel.BAND
"""Sub-diagonals of the Hessian in coordinates: nodes couple to two neighbours each side."""

FORCE_TOLERANCE = 1e-7
"""An equilibrium's largest force on a free node, as a fraction of EI / L^2 (the force of the
cable's bending as a whole): 9e-9 N for the baseline's cable. A node is off by that over the
stiffness of the softest motion, down to EI / L^3 (0.13 N/m) for a cable about to buckle, so
within 0.1 micrometres; the forces' rounding is a thousand times smaller."""

ROUNDING = 1e-15
"""The forces' rounding, per unit of k_s (M - 1) = k_s L / l_r, the stiffness of a link times
the cable's length: the tolerance is never below it (it is 1e-9 N at k_s = 2e4 N)."""

MAX_NEWTON = 60
"""Newton steps at the most for one equilibrium."""

FOLLOW_INCREMENT = 3e-3
"""The largest move of a clamped node, as a fraction of the cable's length, between two
equilibria the cable is followed through: fine enough that the branch it comes to does not
change with a finer one (I->S of the benchmark takes the same branch at a hundredth of a step
as at this)."""

STABILITY_ITERATIONS = 6
"""Inverse iterations of a stability margin's estimate (from a neighbouring step's vector)."""


class EquilibriumError(RuntimeError):
    """
    No equilibrium was found (the Newton iteration did not converge).

    ``index`` names the rod of a batch that failed (None for a single rod).
    """

    def __init__(self, message, index=None):
        super().__init__(message)
        self.index = index


class Snap(typing.NamedTuple):
    """Where a cable lands that snapped on a move (:meth:`ClampedRod.snap`)."""

    nodes: np.ndarray
    """Its equilibrium at the move's end (M, d)."""
    fraction: float
    """How far along the move its branch ended (1.0: it did not, nothing snapped)."""


SNAP_BISECTIONS = 12
"""Halvings of a move that locate its fold (to 1/4096 of the move)."""

SNAP_NEWTON = 1000
"""Newton steps a snapping cable may take to come to rest: from just past a fold, where the
Hessian is all but singular, the line search crosses the energy landscape in many short
steps (an arch snapping through to the other side takes some 600)."""


class Stability(typing.NamedTuple):
    """An equilibrium's stability: its margin (N/m) and the softest mode (the free nodes')."""

    margin: object
    mode: object


@dataclasses.dataclass
class Equilibrium:
    """
    A solved equilibrium.

    Attributes
    ----------
    nodes : numpy.ndarray, shape (M, d)
        Every node of the rod.
    poses : numpy.ndarray, shape (C,)
        The clamps: in the plane left x, y, yaw, right x, y, yaw; in space
        (:mod:`scope_ros.rod.hanging`) each gripper's position and clamped direction.
    force : float
        The largest force (N) left on a free node.
    iterations : int
        Newton steps taken.
    energy : float
        The rod's energy there (J).
    blocks : numpy.ndarray, shape (M, 3, d, d)
        The node Hessian there (see :mod:`scope_ros.rod.kernel`).
    factor : numpy.ndarray, shape (BAND + 1, d F)
        The lower band Cholesky factor of the free nodes' Hessian there.

    """

    nodes: np.ndarray
    poses: np.ndarray
    force: float
    iterations: int
    energy: float
    blocks: np.ndarray = dataclasses.field(default=None, repr=False)
    factor: np.ndarray = dataclasses.field(default=None, repr=False)


_FAILURES = {
    kernel.NOT_CONVERGED: 'no equilibrium after {iterations} Newton steps: a free node still '
                          'feels {force:.2e} N',
    kernel.NO_DESCENT: 'the line search found no step that lowers the energy (a free node '
                       'feels {force:.2e} N)',
    kernel.NOT_FINITE: "the rod's energy is not finite: a segment has collapsed to a point",
}
"""The kernel's failures in words."""

_FOLLOW_FAILURES = {
    kernel.NOT_CONVERGED: 'the cable finds no equilibrium nearby to go on to (it would snap)',
    kernel.NO_DESCENT: 'the cable finds no equilibrium nearby to go on to (it would snap)',
    kernel.NOT_FINITE: 'a segment of the cable collapses to a point',
    kernel.SNAPPED: 'the cable snaps: the equilibrium it was on ends in a fold',
}
"""Why a followed cable stops, in words."""


class ClampedRod:
    """
    The rod of a cable of ``num_points`` nodes and length ``cable_length``.

    Parameters
    ----------
    num_points : int
        N, nodes of the cable as planned and published (at least 5 with s = 1).
    cable_length : float
        L (m).
    subdivisions : int
        s, links per cable segment (>= 1).
    stretch_stiffness, bend_stiffness : float
        k_s = K_s l_r (N) and k_b = K_b l_r (N m^2); the baseline's by default.

    """

    kernel = kernel
    """The compiled arithmetic (planar: :mod:`scope_ros.rod.kernel`)."""

    dimension = 2
    """d: coordinates per node."""

    coordinates = 6
    """C: pose coordinates (left x, y, yaw, right x, y, yaw)."""

    def __init__(self, num_points, cable_length, subdivisions=1,
                 stretch_stiffness=STRETCH_STIFFNESS, bend_stiffness=BEND_STIFFNESS):
        s = int(subdivisions)
        if s < 1:
            raise ValueError(f'subdivisions must be at least 1, got {subdivisions}')
        if not cable_length > 0.0:
            raise ValueError(f'cable_length must be positive, got {cable_length}')
        self.num_points, self.subdivisions = int(num_points), s
        self.size = (self.num_points - 1) * s + 1                        # M
        if self.size - 2 * (s + 1) < 2:
            raise ValueError(f'a rod of {num_points} nodes at {s} links per segment has fewer '
                             'than two free nodes between its clamps: more nodes are needed')
        self.cable_length = float(cable_length)
        self.rest = self.cable_length / (self.size - 1)                 # l_r
        self.stretch_stiffness = float(stretch_stiffness)
        self.bend_stiffness = float(bend_stiffness)
        self.k_s = self.stretch_stiffness / self.rest
        self.k_b = self.bend_stiffness / self.rest
        self.free = slice(s + 1, self.size - s - 1)
        self.tolerance = max(FORCE_TOLERANCE * self.bend_stiffness / self.cable_length ** 2,
                             ROUNDING * self.stretch_stiffness * (self.size - 1))

    @property
    def physics(self):
        """Return the kernel's physical arguments after the rest length: the stiffnesses."""
        return self.k_s, self.k_b

    @property
    def free_size(self):
        """Return d F: the free nodes' coordinates (the factor's columns)."""
        return self.dimension * (self.free.stop - self.free.start)

    # --- shapes -----------------------------------------------------------------------------

    def refine(self, shape):
        """Return the rod's nodes (M, 2) on a cable shape (N, 2): s links along each segment."""
        shape = np.asarray(shape, dtype=float)
        s = self.subdivisions
        fraction = np.arange(s)[:, None, None] / s                      # (s, 1, 1)
        links = shape[:-1][None] + fraction * np.diff(shape, axis=0)[None]   # (s, N-1, d)
        return np.concatenate([links.transpose(1, 0, 2).reshape(-1, shape.shape[-1]),
                               shape[-1:]])

    def coarse(self, nodes):
        """Return the cable's N nodes (N, 2) of the rod's nodes (M, 2)."""
        return np.asarray(nodes)[::self.subdivisions]

    @property
    def stability_unit(self):
        """
        Return EI / L^3 (N/m): the stiffness of the cable's softest mode as a whole.

        A stability margin (the free nodes' Hessian's smallest eigenvalue) is told in it.
        """
        return self.bend_stiffness / self.cable_length ** 3

    @property
    def stability_unit_name(self):
        """Return the stability unit's name, as a status says it."""
        return 'EI/L^3'

    @property
    def pose_scale(self):
        """Return each pose coordinate's length (C,): metres, a turn as YAW_LENGTH L per rad."""
        return np.array([1.0, 1.0, YAW_LENGTH * self.cable_length] * 2)

    @staticmethod
    def moves(poses):
        """Return the poses' moves from step to step (T - 1, 6), yaws the short way round."""
        moves = np.diff(np.asarray(poses, dtype=float), axis=0)
        moves[:, [2, 5]] = np.arctan2(np.sin(moves[:, [2, 5]]), np.cos(moves[:, [2, 5]]))
        return moves

    @staticmethod
    def normalized(poses):
        """Return poses (..., C) in their own form (yaws are any angle: as they are)."""
        return np.asarray(poses, dtype=float)

    @staticmethod
    def poses_of(shape):
        """Return the clamps (6,) that hold a cable shape (N, 2) as it is: ends and end yaws."""
        shape = np.asarray(shape, dtype=float)
        first, last = shape[1] - shape[0], shape[-1] - shape[-2]
        return np.array([shape[0, 0], shape[0, 1], np.arctan2(first[1], first[0]),
                         shape[-1, 0], shape[-1, 1], np.arctan2(last[1], last[0])])

    def clamp(self, nodes, poses):
        """Return a copy of the nodes (..., M, 2), both clamped end segments set by ``poses``."""
        nodes = np.array(nodes, dtype=float)
        poses = np.asarray(poses, dtype=float)
        s, l_r = self.subdivisions, self.rest
        steps = l_r * np.arange(s + 1)[:, None]                          # (s+1, 1)
        left = np.stack([np.cos(poses[..., 2]), np.sin(poses[..., 2])], axis=-1)[..., None, :]
        right = np.stack([np.cos(poses[..., 5]), np.sin(poses[..., 5])], axis=-1)[..., None, :]
        nodes[..., :s + 1, :] = poses[..., None, 0:2] + steps * left
        nodes[..., self.size - 1 - s:, :] = poses[..., None, 3:5] - steps[::-1] * right
        return nodes

    # --- energy ---------------------------------------------------------------------------------

    def energy(self, nodes):
        """Return the stored elastic energy in J, for the rod's nodes (M, 2)."""
        return self.kernel.energy(np.ascontiguousarray(nodes, dtype=float), self.rest,
                                  *self.physics)

    def gradient(self, nodes):
        """Return the energy's gradient on every node (M, 2), in N."""
        d = self.dimension
        gradient = np.empty((self.size, d))
        self.kernel.terms(np.ascontiguousarray(nodes, dtype=float), self.rest, *self.physics,
                          gradient, np.empty((self.size, 3, d, d)))
        return gradient

    # --- equilibria -----------------------------------------------------------------------------

    def equilibrium(self, nodes, poses, max_iterations=MAX_NEWTON):
        """
        Return the equilibrium nearest ``nodes`` with the clamps at ``poses``.

        Newton's method on the free nodes from the given nodes (the previous equilibrium, so
        that the rod stays on its buckling branch), with a backtracking line search on the
        energy and, where the Hessian is not positive definite, a Levenberg shift.

        Parameters
        ----------
        nodes : array_like, shape (M, 2)
            Where to start.
        poses : array_like, shape (6,)
            The clamps: left x, y, yaw, right x, y, yaw.
        max_iterations : int
            Newton steps at the most.

        Returns
        -------
        Equilibrium

        Raises
        ------
        EquilibriumError
            When no equilibrium is reached in ``max_iterations`` steps.

        """
        return self.equilibria(np.asarray(nodes, dtype=float)[None],
                               np.asarray(poses, dtype=float)[None], max_iterations)[0]

    def equilibria(self, nodes, poses, max_iterations=MAX_NEWTON):
        """
        Return the equilibria of B rods, each nearest its ``nodes``: a list of B.

        Parameters
        ----------
        nodes : array_like, shape (B, M, 2)
            Where each starts.
        poses : array_like, shape (B, 6)
            Each one's clamps.
        max_iterations : int
            Newton steps at the most.

        Raises
        ------
        EquilibriumError
            When one of them reaches no equilibrium; its index is ``error.index``.

        """
        x = np.array(nodes, dtype=float)
        poses = np.ascontiguousarray(poses, dtype=float)
        count, d = len(x), self.dimension
        blocks = np.empty((count, self.size, 3, d, d))
        factors = np.empty((count, self.kernel.BAND + 1, self.free_size))
        codes = np.empty(count, dtype=np.int64)
        iterations = np.empty(count, dtype=np.int64)
        forces, energies = np.empty(count), np.empty(count)
        self.kernel.equilibria(x, poses, self.subdivisions, self.rest, *self.physics,
                               self.tolerance, max_iterations, blocks, factors, codes,
                               iterations, forces, energies)
        failed = np.flatnonzero(codes != kernel.CONVERGED)
        if failed.size:
            b = int(failed[0])
            raise EquilibriumError(_FAILURES[int(codes[b])].format(
                iterations=int(iterations[b]), force=float(forces[b])), b)
        return [Equilibrium(x[b], poses[b], float(forces[b]), int(iterations[b]),
                            float(energies[b]), blocks[b], factors[b]) for b in range(count)]

    def follow(self, nodes, poses, increment=None, max_iterations=MAX_NEWTON):
        """
        Return the equilibria a quasi-statically moved cable goes through at ``poses`` (T, 6).

        It starts near ``nodes`` (M, 2) at ``poses[0]``; between consecutive poses the clamps
        move linearly (yaws the short way round) in increments that move no clamped node more
        than ``increment`` (m; FOLLOW_INCREMENT of the cable's length by default), each
        continued from the last: the branch a real cable follows. Returns the nodes (T, M, 2)
        at every pose; raises EquilibriumError (its ``index`` the step) where the cable has no
        equilibrium to go on to.
        """
        poses = np.ascontiguousarray(poses, dtype=float)
        increment = FOLLOW_INCREMENT * self.cable_length if increment is None else increment
        out = np.zeros((len(poses), self.size, self.dimension))
        codes = np.empty(len(poses), dtype=np.int64)
        self.kernel.follow(np.array(nodes, dtype=float), poses,
                           self.substeps(poses, increment), self.subdivisions, self.rest,
                           *self.physics, self.tolerance, max_iterations, out, codes)
        failed = np.flatnonzero(codes != kernel.CONVERGED)
        if failed.size:
            t = int(failed[0])
            raise EquilibriumError(f'on its way from step {t - 1} to step {t} '
                                   + _FOLLOW_FAILURES[int(codes[t])], t)
        return out

    def between(self, poses_from, poses_to, fraction):
        """Return the poses ``fraction`` of the way from one to the other (as :meth:`follow`)."""
        move = (np.asarray(poses_to, dtype=float) - poses_from).reshape(2, 3)
        move[:, 2] = np.arctan2(np.sin(move[:, 2]), np.cos(move[:, 2]))
        return poses_from + fraction * move.ravel()

    def snap(self, nodes, poses_from, poses_to):
        """
        Return where the cable lands, moved from ``poses_from`` to ``poses_to``, if it snaps.

        The cable starts near ``nodes`` (an equilibrium at ``poses_from``). Where its branch
        ends on the way, the fold is found by bisection on the move (followed to a fraction of
        it, the cable gets there or not); just past it, the cable comes to rest where its
        energy descends from its last shape (Newton's line search from there: the
        quasi-static end of a damped snap), and is followed from there to the end of the move.

        Returns
        -------
        Snap

        Raises
        ------
        EquilibriumError
            Where it finds no rest past the fold, or meets a second fold after landing.

        """
        nodes = np.asarray(nodes, dtype=float)
        poses_from = np.asarray(poses_from, dtype=float)
        try:
            return Snap(self.follow(nodes, np.array([poses_from, poses_to]))[-1], 1.0)
        except EquilibriumError:
            pass
        reached, beyond, last = 0.0, 1.0, nodes
        for _ in range(SNAP_BISECTIONS):
            middle = 0.5 * (reached + beyond)
            leg = [self.between(poses_from, poses_to, f) for f in (reached, middle)]
            try:
                last = self.follow(last, np.array(leg))[-1]
                reached = middle
            except EquilibriumError:
                beyond = middle
        past = self.between(poses_from, poses_to, beyond)
        landed = self.equilibrium(last, past, SNAP_NEWTON).nodes
        return Snap(self.follow(landed, np.array([past, poses_to]))[-1], reached)

    def substeps(self, poses, increment):
        """Return, per pose, the increments the move to it takes (none to the first)."""
        moves = np.diff(poses, axis=0).reshape(-1, 2, 3)
        turns = np.abs(np.arctan2(np.sin(moves[..., 2]), np.cos(moves[..., 2])))
        # The clamped node farthest from a gripper is s rest lengths along its yaw.
        farthest = np.linalg.norm(moves[..., :2], axis=-1) + turns * self.subdivisions * self.rest
        counts = np.ceil(farthest.max(axis=1) / increment).astype(np.int64)
        return np.concatenate([[0], np.maximum(counts, 1)])

    def sensitivity(self, equilibrium):
        """
        Return d(nodes)/d(poses), (M, 2, 6), at an equilibrium (implicit function theorem).

        At an equilibrium the free nodes' gradient vanishes: H_ff dx_f = -H_fc dc, with dc the
        clamped nodes' motion for each pose coordinate (a translation, or a turn about the
        gripper). One banded solve with six right-hand sides, on the equilibrium's factor.
        """
        moved = np.empty((self.size, self.dimension, self.coordinates))
        self.kernel.sensitivity(equilibrium.poses, equilibrium.blocks, equilibrium.factor,
                                self.subdivisions, self.rest, moved)
        return moved

    def sensitivities(self, equilibria):
        """Return d(nodes)/d(poses) of each equilibrium, (B, M, 2, 6): see :meth:`sensitivity`."""
        moved = np.empty((len(equilibria), self.size, self.dimension, self.coordinates))
        self.kernel.sensitivities(np.array([e.poses for e in equilibria]),
                                  np.array([e.blocks for e in equilibria]),
                                  np.array([e.factor for e in equilibria]), self.subdivisions,
                                  self.rest, moved)
        return moved

    def stabilities(self, equilibria, guesses=None, iterations=STABILITY_ITERATIONS):
        """
        Return :meth:`stability`'s estimates for many equilibria: margins (B,), modes (B, 2 F).

        ``guesses`` (B, 2 F), if given, start the iterations (a previous estimate's modes).
        """
        factors = np.array([e.factor for e in equilibria])
        vectors = (np.ones(factors.shape[::2]) if guesses is None
                   else np.array(guesses, dtype=float))
        values = np.empty(len(equilibria))
        banded.smallest_eigenvalues(factors, vectors, iterations, values)
        return Stability(values, vectors)

    def stability(self, equilibrium, guess=None, iterations=STABILITY_ITERATIONS):
        """
        Return an estimate of the free nodes' Hessian's smallest eigenvalue (N/m) and its mode.

        The equilibrium's stability margin: how stiffly it resists its softest motion with the
        clamps held (zero at a fold; an unstable one is not an equilibrium Newton accepts).
        Inverse iteration on the equilibrium's own factor from ``guess`` (a neighbouring
        step's vector converges in a few).
        """
        size = equilibrium.factor.shape[1]
        v = np.ones(size) if guess is None or len(guess) != size else np.array(guess)
        value = banded.smallest_eigenvalue(equilibrium.factor, v, iterations)
        return Stability(float(value), v)

    def stable_beyond(self, equilibrium, margin):
        """Tell whether every eigenvalue of the free nodes' Hessian exceeds ``margin`` (N/m)."""
        return bool(self.kernel.positive_beyond(equilibrium.blocks, self.subdivisions, margin))
