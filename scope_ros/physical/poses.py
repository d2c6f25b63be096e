r"""
The grippers' poses of a whole plan, chosen at once: equilibria that follow, poses that run.

Unknowns: the pose coordinates q_t of every step after the start (in the plane left x, y, yaw,
right x, y, yaw; in space each gripper's position and the direction it clamps, twelve). Each
step's shape is the rod's equilibrium x_t(q_t), continued from the one it had (the same
buckling branch). A Levenberg-Marquardt search minimises

.. math::

    \sum_{t<T-1} |C x_t - r_t|^2 + W_{end} |C x_{T-1} - P_e|^2
    + W_{acc} \sum_{t \ge 0} |\Lambda (q_{t+1} - 2 q_t + q_{t-1})|^2
    + W_{ten} \sum_{t, j} (|e_{t,j}| - l_r (1 + F_{max} / k_s))_+^2
    + W_{stab} \sum_t \left(\ell\,(1 - \lambda_t / \lambda_{min})\right)_+^2

over all of them together: the reference shapes r_t along the way, the target P_e at the end,
the poses' accelerations (a yaw counted as YAW_LENGTH L metres per radian), the stretch of any
link beyond what ``max_tension`` allows, and a stability margin lambda_t (the rod's Hessian's
smallest eigenvalue, clamps held) below lambda_min. The target's pull is spread over the last
steps by the acceleration term: there is no separate last step. Each iteration takes the
equilibria's sensitivities to the poses (implicit function theorem), the margins' by
differences of equilibria, and solves one linear system of 6 (T - 1) unknowns; every
equilibrium is then found again by Newton from its linear prediction, all steps at once
(docs/planning-methods.md). The rod (planar or hanging) says what its pose coordinates are:
their lengths (``pose_scale``), their moves, their normal form.
"""

import dataclasses

import numpy as np
from scipy.linalg import solveh_banded

from scope_ros.rod.clamped import EquilibriumError

END_WEIGHT = 10.0
"""Weight of the last step's distance to the target against a step's to its reference."""

END_WEIGHT_IN_AIR = 100.0
"""END_WEIGHT for a hanging cable. Its reference (SCOPE's shapes, which know no weight) is
centimetres from any hanging shape; at END_WEIGHT their pull over the steps held the last one
0.7-4.6 mm from resting targets the rod reaches to 0.6 mm, at this weight 0.3-0.7 mm."""

ACCELERATION_WEIGHT = 12.0
"""Weight of a pose's acceleration (per node of the shape residual)."""

MONOTONE_WEIGHT = 3.0
"""Weight of a pose coordinate's move against its net direction over the plan (per step)."""

TENSION_WEIGHT = 400.0
"""Weight of a link's force beyond ``max_tension``: a link at twice it weighs as a shape
STABILITY_LENGTH off (per node), times this."""

STABILITY_WEIGHT = 400.0
"""Weight of a margin's shortfall below its threshold, as ``STABILITY_LENGTH`` per node."""

STABILITY_LENGTH = 0.01
"""A margin at zero weighs as a shape 1 cm off (per node, times STABILITY_WEIGHT)."""

MARGIN_STEP = 1e-4
"""Pose change (m, or rad times YAW_LENGTH L) of the margins' difference quotients."""

MAX_ITERATIONS = 20
"""Levenberg-Marquardt iterations at the most."""

DECREASE = 1e-3
"""The search stops when an iteration lowers the objective by less than this fraction."""

DIRECT_NEWTON = 8
"""Newton steps an equilibrium may take from its linear prediction."""

STILL = 1e-3
"""A held coordinate whose net move over the plan is less than this (m) is held still: a move
either way is a reversal (a gripper drifted off and brought back to where it started)."""

STILL_WEIGHT = 100.0
"""A held-still coordinate's move weighs this many times a reversal's: a gripper that need not
move is not moved to bring the shapes closer to a reference of another model."""

BRANCH_JUMP = 5e-4
"""A departure (m) from the linear response below which no branch jump is suspected."""


def directions(rod, poses):
    """Return each pose coordinate's net direction over ``poses`` (T, C): +1, -1 or 0."""
    return np.sign(rod.moves(poses).sum(axis=0))


@dataclasses.dataclass
class PoseState:
    """
    A plan's poses and equilibria, with what the search needs of them.

    Attributes
    ----------
    poses : numpy.ndarray, shape (T, C)
        The clamps of every step (step 0: the start's, fixed).
    equilibria : list of scope_ros.rod.clamped.Equilibrium
        Every step's equilibrium.
    margins : numpy.ndarray, shape (T,)
        Every step's stability margin (N/m).
    vectors : numpy.ndarray, shape (T, d F)
        Each one's softest motion (the margin's eigenvector), a start for the next estimate.
    sensitivities : numpy.ndarray, shape (T, M, d, C)
        d(nodes)/d(poses) of each (none computed until the state is searched from).
    cost : float
        The objective there.

    """

    poses: np.ndarray
    equilibria: list
    margins: np.ndarray
    vectors: np.ndarray
    cost: float
    sensitivities: np.ndarray = None

    @property
    def nodes(self):
        """Return every step's rod nodes, (T, M, d)."""
        return np.array([e.nodes for e in self.equilibria])


class PoseSearch:
    """
    The objective of one plan, and its Levenberg-Marquardt search.

    Parameters
    ----------
    rod : scope_ros.rod.clamped.ClampedRod
        The planner's rod (or a :class:`scope_ros.rod.hanging.HangingRod`).
    reference : numpy.ndarray, shape (T, N, d)
        The shapes to follow (the refined SCOPE plan); its last is replaced by ``target``.
    target : numpy.ndarray, shape (N, d)
        The shape wanted at the end.
    max_tension : float
        Largest axial force (N) of any link.
    min_margin : float
        The stability margin (N/m) below which a step is pushed back.
    directions : numpy.ndarray, shape (C,), optional
        A replan's: the net direction (+1, -1 or 0) of each pose coordinate over the plan it
        continues, against which a move counts as a reversal; by default this plan's own.
    end_weight : float
        The target's weight against a step's reference (END_WEIGHT).
    hold : bool
        Hold still the coordinates the rod says hardly move over the plan (its ``still``: by
        less than STILL). A hanging cable's reference, which knows no weight, pulls a gripper
        that need not move a few millimetres off and back.

    """

    def __init__(self, rod, reference, target, max_tension, min_margin, directions=None,
                 end_weight=END_WEIGHT, hold=False):
        self.rod = rod
        self.wanted = np.array(reference, dtype=float)
        self.wanted[-1] = target
        T, N = self.wanted.shape[:2]
        self.weights = np.ones(T)
        self.weights[-1] = end_weight
        self.weights[0] = 0.0                      # the start is where the cable is
        self.scale = rod.pose_scale
        self.coordinates = rod.coordinates
        self.acceleration = ACCELERATION_WEIGHT * N
        self.stability = STABILITY_WEIGHT * N
        self.longest = rod.rest * (1.0 + max_tension / rod.stretch_stiffness)
        # A link's excess length, as the excess of its force over max_tension, as a length.
        self.tension = (np.sqrt(TENSION_WEIGHT) * STABILITY_LENGTH * rod.stretch_stiffness
                        / (rod.rest * max(max_tension, 1e-3)))
        self.min_margin = float(min_margin)
        self.directions = None if directions is None else np.asarray(directions, dtype=float)
        self.hold = bool(hold)
        self._acceleration = self._acceleration_operator(T)
        self._acceleration_blocks = self._acceleration_lower_blocks(T)

    # --- the objective -------------------------------------------------------------------------

    def residuals(self, poses, nodes, margins):
        """Return the terms of the objective as one vector (shape, accelerations, ...)."""
        s = self.rod.subdivisions
        shape = (np.sqrt(self.weights)[:, None, None] * (nodes[:, ::s] - self.wanted))
        accelerations = self._accelerations(poses)
        stretch = self.tension * np.maximum(
            np.linalg.norm(np.diff(nodes, axis=1), axis=-1) - self.longest, 0.0)
        return np.concatenate([shape.ravel(), accelerations, stretch.ravel(),
                               self._shortfall(margins), self._reversals(poses)[0].ravel()])

    def _reversals(self, poses):
        """
        Return the residuals of moves against each pose coordinate's net direction (T - 1, C).

        And the directions (T - 1, C) each move is held to, and each coordinate's weight: the
        residual of move t (from step t to t + 1) is its part against its direction, times its
        weight; zero where a move goes along. A held coordinate that is still over the plan
        is held to no move: each of its moves goes against (its direction is against it).
        """
        T = len(poses)
        moves = self.rod.moves(poses)
        net = self.directions if self.directions is not None else directions(self.rod, poses)
        net = np.broadcast_to(net, moves.shape)
        weight = np.sqrt(MONOTONE_WEIGHT * T) * self.scale
        if self.hold and (still := self.rod.still(poses, STILL)).any():
            net = np.where(still, -np.sign(moves), net) * np.where(
                still, np.sqrt(STILL_WEIGHT), 1.0)
        return np.maximum(-net * moves, 0.0) * weight, net, weight

    def _shortfall(self, margins):
        """Return the margins' residuals: the shortfall below the threshold, as a length."""
        if self.min_margin <= 0.0:
            return np.zeros(len(margins))
        return np.sqrt(self.stability) * STABILITY_LENGTH * np.maximum(
            1.0 - margins / self.min_margin, 0.0)

    def cost(self, poses, nodes, margins):
        """Return the objective (the residuals' squared norm)."""
        r = self.residuals(poses, nodes, margins)
        return float(r @ r)

    @staticmethod
    def _second_differences(T):
        """Return A (T - 2, T): row k the second difference about step k + 1."""
        A = np.zeros((max(T - 2, 0), T))                  # columns: q_0, ..., q_{T-1}
        for k in range(T - 2):
            A[k, k:k + 3] = (1.0, -2.0, 1.0)
        return A

    def _acceleration_operator(self, T):
        """
        Return D and d0: the accelerations are D q + d0 q_0 (q: the poses of steps 1..T-1).

        Row k is the second difference about step k + 1, q_{k+2} - 2 q_{k+1} + q_k. A plan
        (and a replan, from the shape the cable has) starts at the speed its first step needs.
        """
        A = self._second_differences(T)
        weight = np.sqrt(self.acceleration)
        return weight * np.kron(A[:, 1:], np.diag(self.scale)), weight * A[:, 0]

    def _acceleration_lower_blocks(self, T):
        """Return D'D's lower blocks (T - 1, 3, C, C): rows t + k, columns t, k = 0, 1, 2."""
        A = self._second_differences(T)[:, 1:]
        AtA = self.acceleration * (A.T @ A)                # pentadiagonal, (T - 1, T - 1)
        lower = np.zeros((T - 1, 3, self.coordinates, self.coordinates))
        for t in range(T - 1):
            for k in range(min(3, T - 1 - t)):
                lower[t, k] = AtA[t + k, t] * np.diag(self.scale ** 2)
        return lower

    def _accelerations(self, poses):
        """Return the acceleration residuals of ``poses`` (T, C), as one vector."""
        D, first = self._acceleration
        return D @ poses[1:].ravel() + np.kron(first, self.scale * poses[0])

    def normal_equations(self, state):
        """
        Return J'J, in lower band storage, and J'r of the residuals in the poses of steps 1..T-1.

        The shape, stretch and margin residuals of step t depend on q_t alone: C x C blocks on
        the diagonal; an acceleration couples steps two apart, a reversal neighbouring ones:
        J'J is block pentadiagonal, 3 C - 1 sub-diagonals of C (T - 1) rows, and solved as a
        band (milliseconds, where the dense system of 12 (T - 1) unknowns in space took tens).
        """
        s, C = self.rod.subdivisions, self.coordinates
        T = len(state.poses)
        S = state.sensitivities[1:]                                       # (T-1, M, d, C)
        nodes = state.nodes[1:]
        w = self.weights[1:, None, None]
        J = S[:, ::s].reshape(T - 1, -1, C)
        r = (nodes[:, ::s] - self.wanted[1:]).reshape(T - 1, -1)
        blocks = np.einsum('tij,tik->tjk', w * J, J)
        gradient = np.einsum('tij,ti->tj', w * J, r)
        e = np.diff(nodes, axis=1)
        length = np.linalg.norm(e, axis=-1)
        over = length > self.longest
        if over.any():
            t, j = np.nonzero(over)
            u = e[t, j] / length[t, j, None]
            Js = self.tension * np.einsum('ka,kam->km', u, S[t, j + 1] - S[t, j])
            rs = self.tension * (length[t, j] - self.longest)
            np.add.at(blocks, t, Js[:, :, None] * Js[:, None, :])
            np.add.at(gradient, t, Js * rs[:, None])
        short = self._shortfall(state.margins)[1:]
        for t in np.flatnonzero(short > 0.0):
            try:
                slope = self._margin_gradient(state, t + 1)
            except EquilibriumError:
                # A step near a fold, where the poses moved by MARGIN_STEP find no equilibrium
                # in DIRECT_NEWTON steps (a soft hanging cable's swing): its margin's pull
                # waits for the next iteration, rather than ending the search.
                continue
            Jm = -np.sqrt(self.stability) * STABILITY_LENGTH / self.min_margin * slope
            blocks[t] += np.outer(Jm, Jm)
            gradient[t] += Jm * short[t]
        # The lower blocks (t + k, t), k = 0, 1, 2, of J'J: the steps' own, then the constant
        # accelerations' D'D (Kronecker: A'A of the second differences, times the scales).
        lower = np.zeros((T - 1, 3, C, C))
        lower[:, 0] = blocks
        lower += self._acceleration_blocks
        D = self._acceleration[0]
        gradient = gradient.ravel() + D.T @ self._accelerations(state.poses)
        # A reversal of move t (steps t to t + 1, columns t - 1 and t of q_1..q_{T-1}) has the
        # Jacobian -net w at q_{t+1} and +net w at q_t: its own blocks are diagonal.
        against, net, weight = self._reversals(state.poses)
        gradient = gradient.reshape(T - 1, C)
        for t, c in zip(*np.nonzero(against > 0.0)):
            jw = net[t, c] * weight[c]
            lower[t, 0, c, c] += jw * jw
            gradient[t, c] -= jw * against[t, c]
            if t > 0:
                lower[t - 1, 0, c, c] += jw * jw
                lower[t - 1, 1, c, c] -= jw * jw
                gradient[t - 1, c] += jw * against[t, c]
        return _band(lower), gradient.ravel()

    def _margin_gradient(self, state, t):
        """Return d(margin)/d(q_t) (C,) of step t by differences of equilibria (each side)."""
        rod = self.rod
        steps = np.diag(MARGIN_STEP / self.scale)
        nodes = state.equilibria[t].nodes + np.einsum('mak,jk->jma', state.sensitivities[t],
                                                      steps)
        shifted = rod.equilibria(nodes, rod.normalized(state.poses[t] + steps),
                                 max_iterations=DIRECT_NEWTON)
        values = np.array([rod.stability(e, state.vectors[t]).margin for e in shifted])
        return (values - state.margins[t]) / np.diag(steps)

    # --- equilibria ----------------------------------------------------------------------------

    def state(self, poses, equilibria, vectors=None):
        """Return the PoseState of these poses and equilibria (margins from ``vectors``)."""
        margins, found = self.rod.stabilities(equilibria, vectors)
        nodes = np.array([e.nodes for e in equilibria])
        return PoseState(np.array(poses), list(equilibria), margins, found,
                         self.cost(poses, nodes, margins))

    def with_sensitivities(self, state):
        """Return ``state`` with its equilibria's sensitivities (the search's linearisation)."""
        if state.sensitivities is None:
            rod = self.rod
            state.sensitivities = np.concatenate([
                np.zeros((1, rod.size, rod.dimension, rod.coordinates)),
                rod.sensitivities(state.equilibria[1:])])
        return state

    def moved(self, state, step):
        """
        Return the state of the poses moved by ``step`` (T - 1, C), continued, or None.

        Newton starts from each equilibrium moved to first order (its sensitivity), all
        steps at once. None where one does not converge, or departs from its prediction by
        more than half the move (and BRANCH_JUMP): it may have left its branch.
        """
        rod = self.rod
        linear = np.einsum('tmak,tk->tma', state.sensitivities[1:], step)
        start = state.nodes[1:] + linear
        poses = np.vstack([state.poses[:1], rod.normalized(state.poses[1:] + step)])
        try:
            found = rod.equilibria(start, poses[1:], max_iterations=DIRECT_NEWTON)
        except EquilibriumError:
            return None
        departure = np.array([np.abs(e.nodes - x).max() for e, x in zip(found, start)])
        allowed = np.maximum(0.5 * np.abs(linear).max(axis=(1, 2)), BRANCH_JUMP)
        if np.any(departure > allowed):
            return None
        return self.state(poses, [state.equilibria[0]] + found, state.vectors)

    def search(self, state, deadline_passed=lambda: False, max_iterations=MAX_ITERATIONS,
               admissible=None):
        """
        Return the state the Levenberg-Marquardt search ends at, and its iterations.

        A trial is taken when it lowers the objective and, where ``admissible`` is given,
        satisfies it.
        """
        damping = 1e-3
        iterations = 0
        for iterations in range(1, max_iterations + 1):
            if deadline_passed():
                break
            state = self.with_sensitivities(state)
            JtJ, Jtr = self.normal_equations(state)
            improved = False
            while damping < 1e8:
                damped = JtJ.copy()
                damped[0] += damping * (JtJ[0] + 1e-12)
                step = solveh_banded(damped, -Jtr, lower=True,
                                     check_finite=False).reshape(-1, self.coordinates)
                trial = self.moved(state, step)
                if (trial is not None and trial.cost < state.cost
                        and (admissible is None or admissible(trial))):
                    decrease = (state.cost - trial.cost) / state.cost
                    state = trial
                    damping = max(damping / 10.0, 1e-9)
                    improved = True
                    break
                damping *= 10.0
            if not improved or decrease < DECREASE:
                break
        return self.with_sensitivities(state), iterations


def _band(lower):
    """
    Return a block pentadiagonal matrix's lower band storage from its blocks (B, 3, C, C).

    ``lower[t, k]`` is the block of rows t + k and columns t; the band has 3 C rows:
    ``band[i - j, j]`` = H[i, j] for 0 <= i - j < 3 C.
    """
    B, _, C, _ = lower.shape
    n = B * C
    band = np.zeros((3 * C, n))
    rows, cols = np.meshgrid(np.arange(C), np.arange(C), indexing='ij')   # within a block
    for k in range(3):
        for t in range(B - k):
            i = (t + k) * C + rows
            j = t * C + cols
            keep = i >= j
            band[(i - j)[keep], j[keep]] = lower[t, k][keep]
    return band


def initial_poses(rod, reference):
    """Return the poses (T, C) that hold each reference shape as it is (its ends' poses)."""
    return np.array([rod.poses_of(shape) for shape in reference])


def rigid_poses(rod, start, target, num_steps):
    """
    Return poses (T, 12) in space from the start's ends to the target's: moved rigidly, reshaped.

    The rigid motion that best takes the start onto the target (Kabsch: rotation R about the
    centroids) is interpolated (R by its rotation angle, the centroid linearly), and in its
    moving frame each end goes linearly from the start's to the target's, brought back by R
    (a clamped direction along its great circle). A swing of the whole cable is then a swing,
    where the ends' own poses, moved in a straight line, cut across it and bring the grippers
    closer halfway; a change of shape in place is the straight line again.
    """
    from scipy.spatial.transform import Rotation, Slerp
    from scope_ros.core.poses import slerp_vectors
    start, target = np.asarray(start, dtype=float), np.asarray(target, dtype=float)
    centre, centre_target = start.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((start - centre).T @ (target - centre_target))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    turn = vt.T @ flip @ u.T
    turning = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([np.eye(3), turn])))
    first, last = (rod.poses_of(shape).reshape(2, 6) for shape in (start, target))
    # The target's ends in the start's frame: what the change of shape alone asks.
    back = np.concatenate([(last[:, :3] - centre_target) @ turn, last[:, 3:] @ turn], axis=1)
    fractions = np.linspace(0.0, 1.0, num_steps)
    rotations = turning(fractions).as_matrix()                         # (T, 3, 3)
    out = np.empty((num_steps, 2, 6))
    for t, (f, rotation) in enumerate(zip(fractions, rotations)):
        offset = (1.0 - f) * (first[:, :3] - centre) + f * back[:, :3]
        out[t, :, :3] = offset @ rotation.T + (1.0 - f) * centre + f * centre_target
        out[t, :, 3:] = slerp_vectors(first[:, 3:], back[:, 3:], f) @ rotation.T
    return out.reshape(num_steps, 12)
