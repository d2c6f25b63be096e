r"""
The grippers' poses of a whole plan, chosen at once: equilibria that follow, poses that run.

Unknowns: the six pose coordinates q_t of every step after the start (left x, y, yaw, right x,
y, yaw). Each step's shape is the rod's equilibrium x_t(q_t), continued from the one it had
(the same buckling branch). A Levenberg-Marquardt search minimises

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
(docs/planning-methods.md).
"""

import dataclasses

import numpy as np

from scope_ros.core.motion import YAW_LENGTH
from scope_ros.rod.clamped import ClampedRod, EquilibriumError

END_WEIGHT = 10.0
"""Weight of the last step's distance to the target against a step's to its reference."""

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

BRANCH_JUMP = 5e-4
"""A departure (m) from the linear response below which no branch jump is suspected."""


def _moves(poses):
    """Return the poses' moves from step to step (T - 1, 6), yaws the short way round."""
    moves = np.diff(poses, axis=0)
    moves[:, [2, 5]] = np.arctan2(np.sin(moves[:, [2, 5]]), np.cos(moves[:, [2, 5]]))
    return moves


def directions(poses):
    """Return each pose coordinate's net direction over ``poses`` (T, 6): +1, -1 or 0."""
    return np.sign(_moves(poses).sum(axis=0))


@dataclasses.dataclass
class PoseState:
    """
    A plan's poses and equilibria, with what the search needs of them.

    Attributes
    ----------
    poses : numpy.ndarray, shape (T, 6)
        The clamps of every step (step 0: the start's, fixed).
    equilibria : list of scope_ros.rod.clamped.Equilibrium
        Every step's equilibrium.
    margins : numpy.ndarray, shape (T,)
        Every step's stability margin (N/m).
    vectors : numpy.ndarray, shape (T, 2 F)
        Each one's softest motion (the margin's eigenvector), a start for the next estimate.
    sensitivities : numpy.ndarray, shape (T, M, 2, 6)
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
        """Return every step's rod nodes, (T, M, 2)."""
        return np.array([e.nodes for e in self.equilibria])


class PoseSearch:
    """
    The objective of one plan, and its Levenberg-Marquardt search.

    Parameters
    ----------
    rod : scope_ros.rod.clamped.ClampedRod
        The planner's rod.
    reference : numpy.ndarray, shape (T, N, 2)
        The shapes to follow (the refined SCOPE plan); its last is replaced by ``target``.
    target : numpy.ndarray, shape (N, 2)
        The shape wanted at the end.
    max_tension : float
        Largest axial force (N) of any link.
    min_margin : float
        The stability margin (N/m) below which a step is pushed back.
    directions : numpy.ndarray, shape (6,), optional
        A replan's: the net direction (+1, -1 or 0) of each pose coordinate over the plan it
        continues, against which a move counts as a reversal; by default this plan's own.

    """

    def __init__(self, rod, reference, target, max_tension, min_margin, directions=None):
        self.rod = rod
        self.wanted = np.array(reference, dtype=float)
        self.wanted[-1] = target
        T, N = self.wanted.shape[:2]
        self.weights = np.ones(T)
        self.weights[-1] = END_WEIGHT
        self.weights[0] = 0.0                      # the start is where the cable is
        self.scale = np.array([1.0, 1.0, YAW_LENGTH * rod.cable_length] * 2)
        self.acceleration = ACCELERATION_WEIGHT * N
        self.stability = STABILITY_WEIGHT * N
        self.longest = rod.rest * (1.0 + max_tension / rod.stretch_stiffness)
        # A link's excess length, as the excess of its force over max_tension, as a length.
        self.tension = (np.sqrt(TENSION_WEIGHT) * STABILITY_LENGTH * rod.stretch_stiffness
                        / (rod.rest * max(max_tension, 1e-3)))
        self.min_margin = float(min_margin)
        self.directions = None if directions is None else np.asarray(directions, dtype=float)
        self._acceleration = self._acceleration_operator(T)

    # --- the objective -------------------------------------------------------------------------

    def residuals(self, poses, nodes, margins):
        """Return the terms of the objective as one vector (shape, accelerations, ...)."""
        s = self.rod.subdivisions
        shape = (np.sqrt(self.weights)[:, None, None] * (nodes[:, ::s] - self.wanted))
        accelerations = self._accelerations(poses)
        stretch = self.tension * np.maximum(
            np.linalg.norm(np.diff(nodes, axis=1), axis=-1) - self.longest, 0.0)
        return np.concatenate([shape.ravel(), accelerations, stretch.ravel(),
                               self._shortfall(margins), self._reversals(poses)[0]])

    def _reversals(self, poses):
        """
        Return the residuals of moves against each pose coordinate's net direction.

        And their Jacobian in the poses of steps 1..T-1 ((T - 1) 6 each; zero where a move
        goes along).
        """
        T = len(poses)
        moves = _moves(poses)
        net = self.directions if self.directions is not None else directions(poses)
        weight = np.sqrt(MONOTONE_WEIGHT * T) * self.scale
        against = np.maximum(-net * moves, 0.0) * weight                  # (T - 1, 6)
        J = np.zeros((T - 1, 6, T - 1, 6))
        active = against > 0.0
        for t, c in zip(*np.nonzero(active)):
            J[t, c, t, c] = -net[c] * weight[c]
            if t > 0:
                J[t, c, t - 1, c] = net[c] * weight[c]
        return against.ravel(), J.reshape(6 * (T - 1), 6 * (T - 1))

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

    def _acceleration_operator(self, T):
        """
        Return D and d0: the accelerations are D q + d0 q_0 (q: the poses of steps 1..T-1).

        Row k is the second difference about step k + 1, q_{k+2} - 2 q_{k+1} + q_k. A plan
        (and a replan, from the shape the cable has) starts at the speed its first step needs.
        """
        A = np.zeros((max(T - 2, 0), T))                  # columns: q_0, ..., q_{T-1}
        for k in range(T - 2):
            A[k, k:k + 3] = (1.0, -2.0, 1.0)
        weight = np.sqrt(self.acceleration)
        return weight * np.kron(A[:, 1:], np.diag(self.scale)), weight * A[:, 0]

    def _accelerations(self, poses):
        """Return the acceleration residuals of ``poses`` (T, 6), as one vector."""
        D, first = self._acceleration
        return D @ poses[1:].ravel() + np.kron(first, self.scale * poses[0])

    def normal_equations(self, state):
        """
        Return J'J and J'r of the residuals in the poses of steps 1..T-1 (6 (T - 1) each).

        The shape, stretch and margin residuals of step t depend on q_t alone: 6 x 6 blocks on
        the diagonal; the accelerations couple neighbouring steps: constant blocks.
        """
        s = self.rod.subdivisions
        T = len(state.poses)
        S = state.sensitivities[1:]                                       # (T-1, M, 2, 6)
        nodes = state.nodes[1:]
        w = self.weights[1:, None, None]
        J = S[:, ::s].reshape(T - 1, -1, 6)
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
            Jm = -np.sqrt(self.stability) * STABILITY_LENGTH / self.min_margin * (
                self._margin_gradient(state, t + 1))
            blocks[t] += np.outer(Jm, Jm)
            gradient[t] += Jm * short[t]
        n = 6 * (T - 1)
        JtJ = np.zeros((n, n))
        index = np.arange(T - 1)
        JtJ.reshape(T - 1, 6, T - 1, 6)[index, :, index, :] = blocks
        D = self._acceleration[0]
        r_rev, J_rev = self._reversals(state.poses)
        return (JtJ + D.T @ D + J_rev.T @ J_rev,
                gradient.ravel() + D.T @ self._accelerations(state.poses) + J_rev.T @ r_rev)

    def _margin_gradient(self, state, t):
        """Return d(margin)/d(q_t) (6,) of step t by differences of equilibria (each side)."""
        rod = self.rod
        steps = np.diag(MARGIN_STEP / self.scale)
        nodes = state.equilibria[t].nodes + np.einsum('mak,jk->jma', state.sensitivities[t],
                                                      steps)
        shifted = rod.equilibria(nodes, state.poses[t] + steps, max_iterations=DIRECT_NEWTON)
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
            state.sensitivities = np.concatenate([
                np.zeros((1, self.rod.size, 2, 6)),
                self.rod.sensitivities(state.equilibria[1:])])
        return state

    def moved(self, state, step):
        """
        Return the state of the poses moved by ``step`` (T - 1, 6), continued, or None.

        Newton starts from each equilibrium moved to first order (its sensitivity), all
        steps at once. None where one does not converge, or departs from its prediction by
        more than half the move (and BRANCH_JUMP): it may have left its branch.
        """
        rod = self.rod
        linear = np.einsum('tmak,tk->tma', state.sensitivities[1:], step)
        start = state.nodes[1:] + linear
        poses = np.vstack([state.poses[:1], state.poses[1:] + step])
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
                step = np.linalg.solve(JtJ + damping * np.diag(np.diag(JtJ) + 1e-12),
                                       -Jtr).reshape(-1, 6)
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


def initial_poses(reference):
    """Return the poses (T, 6) that hold each reference shape as it is (its ends and yaws)."""
    return np.array([ClampedRod.poses_of(shape) for shape in reference])
