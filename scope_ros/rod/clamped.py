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
banded (five super-diagonals): an equilibrium is a few Newton steps of O(M) each, and its
sensitivity to the six pose coordinates is six more banded solves (implicit function theorem).
numpy and scipy only.
"""

import dataclasses

import numpy as np
from scipy.linalg import lapack

from scope_ros.rod.energy import BEND_STIFFNESS, STRETCH_STIFFNESS

BAND = 5
"""Super-diagonals of the Hessian in coordinates: nodes couple to two neighbours each side."""

FORCE_TOLERANCE = 1e-9
"""An equilibrium's largest force on a free node, as a fraction of k_s (N / N): 4.8e-6 N."""

MAX_NEWTON = 60
"""Newton steps at the most for one equilibrium."""


class EquilibriumError(RuntimeError):
    """No equilibrium was found (the Newton iteration did not converge)."""


@dataclasses.dataclass
class Equilibrium:
    """
    A solved equilibrium.

    Attributes
    ----------
    nodes : numpy.ndarray, shape (M, 2)
        Every node of the rod.
    poses : numpy.ndarray, shape (6,)
        The clamps: left x, y, yaw, right x, y, yaw.
    force : float
        The largest force (N) left on a free node.
    iterations : int
        Newton steps taken.
    energy : float
        The rod's energy there (J).

    """

    nodes: np.ndarray
    poses: np.ndarray
    force: float
    iterations: int
    energy: float
    blocks: np.ndarray = dataclasses.field(default=None, repr=False)
    factor: np.ndarray = dataclasses.field(default=None, repr=False)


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

    def __init__(self, num_points, cable_length, subdivisions=1,
                 stretch_stiffness=STRETCH_STIFFNESS, bend_stiffness=BEND_STIFFNESS):
        s = int(subdivisions)
        if s < 1:
            raise ValueError(f'subdivisions must be at least 1, got {subdivisions}')
        if not cable_length > 0.0:
            raise ValueError(f'cable_length must be positive, got {cable_length}')
        self.num_points, self.subdivisions = int(num_points), s
        self.size = (self.num_points - 1) * s + 1                        # M
        if self.size - 2 * (s + 1) < 1:
            raise ValueError(f'a rod of {num_points} nodes at {s} links per segment has no '
                             'free node between its clamps: at least 5 nodes are needed')
        self.cable_length = float(cable_length)
        self.rest = self.cable_length / (self.size - 1)                 # l_r
        self.stretch_stiffness = float(stretch_stiffness)
        self.bend_stiffness = float(bend_stiffness)
        self.k_s = self.stretch_stiffness / self.rest
        self.k_b = self.bend_stiffness / self.rest
        self.free = slice(s + 1, self.size - s - 1)
        self.tolerance = FORCE_TOLERANCE * self.stretch_stiffness
        self._band_index = _band_index(self.size, self.free)

    # --- shapes -----------------------------------------------------------------------------

    def refine(self, shape):
        """Return the rod's nodes (M, 2) on a cable shape (N, 2): s links along each segment."""
        shape = np.asarray(shape, dtype=float)
        s = self.subdivisions
        fraction = np.arange(s)[:, None, None] / s                      # (s, 1, 1)
        links = shape[:-1][None] + fraction * np.diff(shape, axis=0)[None]   # (s, N-1, 2)
        return np.concatenate([links.transpose(1, 0, 2).reshape(-1, 2), shape[-1:]])

    def coarse(self, nodes):
        """Return the cable's N nodes (N, 2) of the rod's nodes (M, 2)."""
        return np.asarray(nodes)[::self.subdivisions]

    @staticmethod
    def poses_of(shape):
        """Return the clamps (6,) that hold a cable shape (N, 2) as it is: ends and end yaws."""
        shape = np.asarray(shape, dtype=float)
        first, last = shape[1] - shape[0], shape[-1] - shape[-2]
        return np.array([shape[0, 0], shape[0, 1], np.arctan2(first[1], first[0]),
                         shape[-1, 0], shape[-1, 1], np.arctan2(last[1], last[0])])

    def clamp(self, nodes, poses):
        """Return a copy of the nodes (M, 2) with both clamped end segments set by ``poses``."""
        nodes = np.array(nodes, dtype=float)
        s, l_r = self.subdivisions, self.rest
        steps = l_r * np.arange(s + 1)[:, None]
        left = np.array([np.cos(poses[2]), np.sin(poses[2])])
        right = np.array([np.cos(poses[5]), np.sin(poses[5])])
        nodes[:s + 1] = poses[0:2] + steps * left
        nodes[self.size - 1 - s:] = poses[3:5] - steps[::-1] * right
        return nodes

    # --- energy ---------------------------------------------------------------------------------

    def energy(self, nodes):
        """Return the stored elastic energy in J, for the rod's nodes (M, 2)."""
        e = nodes[1:] - nodes[:-1]
        ex, ey = e[:, 0], e[:, 1]
        excess = np.sqrt(ex * ex + ey * ey) - self.rest
        theta = np.arctan2(ex[:-1] * ey[1:] - ey[:-1] * ex[1:],
                           ex[:-1] * ex[1:] + ey[:-1] * ey[1:])
        return 0.5 * (self.k_s * float(excess @ excess) + self.k_b * float(theta @ theta))

    def _terms(self, nodes, hessian=True):
        """Return the energy, the gradient on the nodes (M, 2) and the Hessian's node blocks."""
        e = nodes[1:] - nodes[:-1]                                      # (M-1, 2)
        ex, ey = e[:, 0], e[:, 1]
        square = ex * ex + ey * ey
        norm = np.sqrt(square)
        excess = norm - self.rest
        theta = np.arctan2(ex[:-1] * ey[1:] - ey[:-1] * ex[1:],
                           ex[:-1] * ex[1:] + ey[:-1] * ey[1:])
        energy = 0.5 * (self.k_s * float(excess @ excess) + self.k_b * float(theta @ theta))
        # d theta / d a = -a_perp / |a|^2 and d theta / d b = b_perp / |b|^2, a_perp = (-a_y, a_x).
        perp = np.stack([-ey, ex], axis=1) / square[:, None]
        g_a, g_b = -perp[:-1], perp[1:]
        kb_theta = self.k_b * theta
        d_seg = (self.k_s * excess / norm)[:, None] * e
        d_seg[:-1] += kb_theta[:, None] * g_a
        d_seg[1:] += kb_theta[:, None] * g_b
        gradient = np.empty_like(nodes)
        gradient[0] = -d_seg[0]
        gradient[1:-1] = d_seg[:-1] - d_seg[1:]
        gradient[-1] = d_seg[-1]
        if not hessian:
            return energy, gradient, None
        # The Hessian over the segments is block tridiagonal: stretch on the diagonal, bending
        # coupling each pair of neighbouring segments (docs/method.md, section 8).
        ratio = self.rest / norm
        outer = e[:, :, None] * e[:, None, :] / square[:, None, None]
        diagonal = (self.k_s * ratio)[:, None, None] * outer
        diagonal[:, 0, 0] += self.k_s * (1.0 - ratio)
        diagonal[:, 1, 1] += self.k_s * (1.0 - ratio)
        # The angle of v has the Hessian [[2xy, y^2 - x^2], [y^2 - x^2, -2xy]] / |v|^4.
        angle = np.empty_like(diagonal)
        angle[:, 0, 0] = 2.0 * ex * ey
        angle[:, 0, 1] = angle[:, 1, 0] = ey * ey - ex * ex
        angle[:, 1, 1] = -angle[:, 0, 0]
        angle /= (square * square)[:, None, None]
        diagonal[:-1] += (self.k_b * g_a[:, :, None] * g_a[:, None, :]
                          - kb_theta[:, None, None] * angle[:-1])
        diagonal[1:] += (self.k_b * g_b[:, :, None] * g_b[:, None, :]
                         + kb_theta[:, None, None] * angle[1:])
        upper = self.k_b * g_a[:, :, None] * g_b[:, None, :]              # segment j with j+1
        return energy, gradient, _node_blocks(diagonal, upper)

    def gradient(self, nodes):
        """Return the energy's gradient on every node (M, 2), in N."""
        return self._terms(nodes, hessian=False)[1]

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
        poses = np.asarray(poses, dtype=float)
        x = self.clamp(nodes, poses)
        free = self.free
        energy, gradient, blocks = self._terms(x)
        for iteration in range(max_iterations + 1):
            g = gradient[free].ravel()
            force = float(np.abs(g).max())
            factor, shift = self._factorise(blocks)
            if force <= self.tolerance and shift == 0.0:
                # The factor at the equilibrium serves its sensitivity too.
                return Equilibrium(x, poses, force, iteration, energy, blocks, factor)
            if iteration == max_iterations:
                break
            step = _solve(factor, -g)
            slope = float(g @ step)
            alpha = 1.0
            while True:
                trial = x.copy()
                trial[free] += alpha * step.reshape(-1, 2)
                trial_energy = self.energy(trial)
                # Near the minimum the energy's rounding hides the decrease: a full Newton
                # step that keeps it within rounding is taken.
                if (trial_energy <= energy + 1e-4 * alpha * slope
                        or (alpha == 1.0 and trial_energy <= energy * (1.0 + 1e-12))
                        or alpha < 1e-10):
                    break
                alpha *= 0.5
            x = trial
            energy, gradient, blocks = self._terms(trial)
        raise EquilibriumError(
            f'no equilibrium after {max_iterations} Newton steps: a free node still feels '
            f'{force:.2e} N')

    def _factorise(self, blocks):
        """Return the banded Cholesky factor of the free nodes' Hessian (shifted if needed)."""
        band = self._band(blocks)
        shift = 0.0
        diagonal = band[BAND].copy()
        while True:
            band[BAND] = diagonal + shift
            factor, info = lapack.dpbtrf(band, lower=0)
            if info == 0:
                return factor, shift
            if info < 0 or not np.all(np.isfinite(band)):
                raise EquilibriumError("the rod's Hessian is not finite: a segment has "
                                       'collapsed to a point')
            # Off equilibrium (a compressed or buckling rod) the Hessian can be indefinite: a
            # Levenberg shift turns the step towards steepest descent.
            shift = max(4.0 * shift, 1e-8 * float(np.abs(diagonal).max()))

    def _band(self, blocks):
        """Return the free nodes' Hessian in LAPACK's upper band storage (BAND + 1, 2 F)."""
        rows, cols, which = self._band_index
        band = np.zeros((BAND + 1, 2 * (self.free.stop - self.free.start)))
        band[rows, cols] = blocks.reshape(-1)[which]
        return band

    def sensitivity(self, equilibrium):
        """
        Return d(nodes)/d(poses), (M, 2, 6), at an equilibrium (implicit function theorem).

        At an equilibrium the free nodes' gradient vanishes: H_ff dx_f = -H_fc dc, with dc the
        clamped nodes' motion for each pose coordinate (a translation, or a turn about the
        gripper). One banded solve with six right-hand sides, on the factor of the last step.
        """
        poses, blocks = equilibrium.poses, equilibrium.blocks
        s, l_r, M = self.subdivisions, self.rest, self.size
        moved = np.zeros((M, 2, 6))
        k = np.arange(s + 1)
        left = np.array([-np.sin(poses[2]), np.cos(poses[2])])
        right = np.array([-np.sin(poses[5]), np.cos(poses[5])])
        moved[:s + 1, 0, 0] = moved[:s + 1, 1, 1] = 1.0
        moved[:s + 1, :, 2] = (l_r * k)[:, None] * left
        moved[M - 1 - s:, 0, 3] = moved[M - 1 - s:, 1, 4] = 1.0
        moved[M - 1 - s:, :, 5] = -(l_r * k[::-1])[:, None] * right
        coupling = _block_matvec(blocks, moved)                         # H dc, (M, 2, 6)
        rhs = -coupling[self.free].reshape(-1, 6)
        moved[self.free] = _solve(equilibrium.factor, rhs).reshape(-1, 2, 6)
        return moved


def _solve(factor, rhs):
    """Solve with a banded Cholesky factor (LAPACK dpbtrs; the factor is known to be finite)."""
    solution, info = lapack.dpbtrs(factor, rhs, lower=0)
    if info != 0:
        raise EquilibriumError(f'the banded solve failed (LAPACK info {info})')
    return solution


def _node_blocks(diagonal, upper):
    """
    Return the node Hessian's blocks (M, 3, 2, 2): node p with p, p+1 and p+2.

    The segments' Hessian is block tridiagonal (``diagonal`` (M-1, 2, 2), ``upper`` (M-2, 2, 2),
    segment j with j+1); each segment is the difference of its two nodes, so
    ``HN[p, p] = HS[p-1, p-1] + HS[p, p] - HS[p-1, p] - HS[p, p-1]``,
    ``HN[p, p+1] = HS[p-1, p] - HS[p, p] + HS[p, p+1]`` and ``HN[p, p+2] = -HS[p, p+1]``.
    """
    blocks = np.zeros((len(diagonal) + 1, 3, 2, 2))
    blocks[1:, 0] += diagonal
    blocks[:-1, 0] += diagonal
    blocks[1:-1, 0] -= upper + upper.transpose(0, 2, 1)
    blocks[:-1, 1] -= diagonal
    blocks[1:-1, 1] += upper
    blocks[:-2, 1] += upper
    blocks[:-2, 2] -= upper
    return blocks


def _band_index(size, free):
    """
    Return where the free nodes' block entries go in the upper band storage: rows, cols, which.

    Couplings with the clamped nodes are left out: they are the implicit function's H_fc.
    """
    rows, cols, which = [], [], []
    first = 2 * free.start
    for p in range(free.start, free.stop):
        for k in range(3):
            q = p + k
            if q >= free.stop:
                continue
            for alpha in range(2):
                for beta in range(2):
                    r, c = 2 * p + alpha, 2 * q + beta
                    if r > c:
                        continue                   # the upper triangle holds it all
                    rows.append(BAND + r - c)
                    cols.append(c - first)
                    which.append(((p * 3 + k) * 2 + alpha) * 2 + beta)
    return np.array(rows), np.array(cols), np.array(which)


def _block_matvec(blocks, v):
    """Return H v for the symmetric node-block Hessian and v of shape (M, 2, m)."""
    out = np.einsum('pab,pbm->pam', blocks[:, 0], v)
    for k in (1, 2):
        out[:-k] += np.einsum('pab,pbm->pam', blocks[:-k, k], v[k:])
        out[k:] += np.einsum('pba,pbm->pam', blocks[:-k, k], v[:-k])
    return out
