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
    hessian : tuple
        The Hessian's node-block components there (for the sensitivity).
    factor : numpy.ndarray
        The banded Cholesky factor of the free nodes' Hessian there.

    """

    nodes: np.ndarray
    poses: np.ndarray
    force: float
    iterations: int
    energy: float
    hessian: tuple = dataclasses.field(default=None, repr=False)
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
        self.tolerance = FORCE_TOLERANCE * self.stretch_stiffness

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
        """Return the energy, the gradient on the nodes (M, 2) and the Hessian's components."""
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
        # on it and coupling each pair of neighbouring segments (docs/method.md, section 8).
        # It is kept as components (xx, xy, yy, ...) of length M - 1: small numpy arrays are
        # cheapest touched a few times each.
        k_s, k_b = self.k_s, self.k_b
        ratio = self.rest / norm
        ux, uy = ex / norm, ey / norm
        px, py = perp[:, 0], perp[:, 1]                                 # grad of e's angle
        count = np.full(len(e), 2.0)
        count[[0, -1]] = 1.0                         # end segments bend at one node only
        padded = np.concatenate([[0.0], kb_theta, [0.0]])
        turn = padded[:-1] - padded[1:]              # theta at the segment's start node minus end
        fourth = square * square
        hxx, hxy = 2.0 * ex * ey / fourth, (ey * ey - ex * ex) / fourth
        stretch = k_s * (1.0 - ratio)
        dxx = stretch + k_s * ratio * ux * ux + k_b * count * px * px + turn * hxx
        dxy = k_s * ratio * ux * uy + k_b * count * px * py + turn * hxy
        dyy = stretch + k_s * ratio * uy * uy + k_b * count * py * py - turn * hxx
        u = (-k_b * px[:-1] * px[1:], -k_b * px[:-1] * py[1:],
             -k_b * py[:-1] * px[1:], -k_b * py[:-1] * py[1:])   # (xx, xy, yx, yy), j with j+1
        return energy, gradient, _node_hessian((dxx, dxy, dyy), u)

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
        energy, gradient, hessian = self._terms(x)
        for iteration in range(max_iterations + 1):
            g = gradient[free].ravel()
            force = float(np.abs(g).max())
            factor, shift = self._factorise(hessian)
            if force <= self.tolerance and shift == 0.0:
                # The factor at the equilibrium serves its sensitivity too.
                return Equilibrium(x, poses, force, iteration, energy, hessian, factor)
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
                        or (alpha == 1.0 and trial_energy <= energy * (1.0 + 1e-12))):
                    break
                alpha *= 0.5
                if alpha < 1e-10:
                    raise EquilibriumError('the line search found no step that lowers the '
                                           f'energy (a free node feels {force:.2e} N)')
            x = trial
            energy, gradient, hessian = self._terms(trial)
        raise EquilibriumError(
            f'no equilibrium after {max_iterations} Newton steps: a free node still feels '
            f'{force:.2e} N')

    def _factorise(self, hessian):
        """Return the banded Cholesky factor of the free nodes' Hessian (shifted if needed)."""
        band = self._band(hessian)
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
            shift = max(4.0 * shift, 1e-8 * float(np.abs(diagonal).max()), 1e-12)

    def _band(self, hessian):
        """Return the free nodes' Hessian in LAPACK's upper band storage (BAND + 1, 2 F)."""
        same, next_, after = hessian
        f0, f1 = self.free.start, self.free.stop
        band = np.zeros((BAND + 1, 2 * (f1 - f0)))
        # Scalar row 2p + a, column 2q + b sits at band[BAND + (2p + a) - (2q + b), 2q + b].
        band[BAND, 0::2], band[BAND - 1, 1::2], band[BAND, 1::2] = (v[f0:f1] for v in same)
        xx, xy, yx, yy = (v[f0:f1 - 1] for v in next_)
        band[BAND - 2, 2::2], band[BAND - 3, 3::2] = xx, xy
        band[BAND - 1, 2::2], band[BAND - 2, 3::2] = yx, yy
        xx, xy, yx, yy = (v[f0:f1 - 2] for v in after)
        band[BAND - 4, 4::2], band[BAND - 5, 5::2] = xx, xy
        band[BAND - 3, 4::2], band[BAND - 4, 5::2] = yx, yy
        return band

    def sensitivity(self, equilibrium):
        """
        Return d(nodes)/d(poses), (M, 2, 6), at an equilibrium (implicit function theorem).

        At an equilibrium the free nodes' gradient vanishes: H_ff dx_f = -H_fc dc, with dc the
        clamped nodes' motion for each pose coordinate (a translation, or a turn about the
        gripper). One banded solve with six right-hand sides, on the factor of the last step.
        """
        poses, blocks = equilibrium.poses, _node_blocks(equilibrium.hessian)
        s, l_r, M = self.subdivisions, self.rest, self.size
        moved = np.zeros((M, 2, 6))
        k = np.arange(s + 1)
        left = np.array([-np.sin(poses[2]), np.cos(poses[2])])
        right = np.array([-np.sin(poses[5]), np.cos(poses[5])])
        moved[:s + 1, 0, 0] = moved[:s + 1, 1, 1] = 1.0
        moved[:s + 1, :, 2] = (l_r * k)[:, None] * left
        moved[M - 1 - s:, 0, 3] = moved[M - 1 - s:, 1, 4] = 1.0
        moved[M - 1 - s:, :, 5] = -(l_r * k[::-1])[:, None] * right
        # Only the free nodes within two of a clamp couple to it: H_fc dc lives on those four.
        f0, f1 = self.free.start, self.free.stop
        rhs = np.zeros((f1 - f0, 2, 6))
        rhs[:2] = -_block_matvec(blocks[f0 - 2:f0 + 4], moved[f0 - 2:f0 + 4])[2:4]
        rhs[-2:] = -_block_matvec(blocks[f1 - 4:f1 + 2], moved[f1 - 4:f1 + 2])[2:4]
        rhs = rhs.reshape(-1, 6)
        moved[self.free] = _solve(equilibrium.factor, rhs).reshape(-1, 2, 6)
        return moved


def _solve(factor, rhs):
    """Solve with a banded Cholesky factor (LAPACK dpbtrs; the factor is known to be finite)."""
    solution, info = lapack.dpbtrs(factor, rhs, lower=0)
    if info != 0:
        raise EquilibriumError(f'the banded solve failed (LAPACK info {info})')
    return solution


def _node_hessian(diagonal, upper):
    """
    Return the node Hessian's blocks as components: node p with p, p+1 and p+2.

    The segments' Hessian is block tridiagonal: ``diagonal`` (xx, xy, yy), each (M-1,), and
    ``upper`` (xx, xy, yx, yy), each (M-2,), segment j with j+1. Each segment is the difference
    of its two nodes, so ``HN[p, p] = HS[p-1, p-1] + HS[p, p] - HS[p-1, p] - HS[p, p-1]``,
    ``HN[p, p+1] = HS[p-1, p] - HS[p, p] + HS[p, p+1]`` and ``HN[p, p+2] = -HS[p, p+1]``.

    Returns
    -------
    tuple
        ``(same, next_, after)``: node p with itself (xx, xy, yy), each (M,); with p + 1
        (xx, xy, yx, yy), each (M-1,); with p + 2 (xx, xy, yx, yy), each (M-2,).

    """
    def padded(values):
        return np.concatenate([[0.0], values, [0.0]])

    dxx, dxy, dyy = (padded(v) for v in diagonal)                  # (M+1,): HS[p-1, p-1]
    uxx, uxy, uyx, uyy = (padded(v) for v in upper)                # (M,): HS[p-1, p]
    same = (dxx[:-1] + dxx[1:] - 2.0 * uxx, dxy[:-1] + dxy[1:] - uxy - uyx,
            dyy[:-1] + dyy[1:] - 2.0 * uyy)
    next_ = tuple(up[:-1] - d[1:-1] + up[1:] for up, d in
                  ((uxx, dxx), (uxy, dxy), (uyx, dxy), (uyy, dyy)))
    after = tuple(-v for v in upper)
    return same, next_, after


def _node_blocks(hessian):
    """Return the node Hessian as blocks (M, 3, 2, 2): node p with p, p+1 and p+2."""
    same, next_, after = hessian
    size = len(same[0])
    blocks = np.zeros((size, 3, 2, 2))
    blocks[:, 0, 0, 0], blocks[:, 0, 0, 1], blocks[:, 0, 1, 1] = same
    blocks[:, 0, 1, 0] = same[1]
    for k, block in ((1, next_), (2, after)):
        for (a, b), values in zip(((0, 0), (0, 1), (1, 0), (1, 1)), block):
            blocks[:size - k, k, a, b] = values
    return blocks


def _block_matvec(blocks, v):
    """Return H v for the symmetric node-block Hessian and v of shape (M, 2, m)."""
    out = np.einsum('pab,pbm->pam', blocks[:, 0], v)
    for k in (1, 2):
        out[:-k] += np.einsum('pab,pbm->pam', blocks[:-k, k], v[k:])
        out[k:] += np.einsum('pba,pbm->pam', blocks[:-k, k], v[:-k])
    return out
