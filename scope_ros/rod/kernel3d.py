r"""
The hanging rod's arithmetic, compiled: energy, gradient, banded Hessian, Newton, sensitivity.

The rod of :mod:`scope_ros.rod.hanging` in space, under gravity (docs/method.md, section 10):

.. math::

    E = \tfrac12 K_s \sum_j (|e_j| - l_r)^2 + K_b \sum_i (1 - t_i \cdot t_{i+1})
        - \sum_p m_p\, g \cdot x_p

with t_j = e_j / |e_j| the links' unit tangents: 2 (1 - cos theta) = theta^2 (1 - theta^2 / 12
+ ...), the planar rod's theta^2 to fourth order in the turning angle, smooth at a straight
rod (where theta's own gradient is not). As :mod:`scope_ros.rod.kernel`, compiled by numba:
a physical plan in space finds some hundreds of equilibria of 58 nodes.

Layouts: nodes (M, 3); the node Hessian as blocks ``HN[p, k, a, b]``, node p's coordinate a
with node p + k's coordinate b (k = 0, 1, 2); the free nodes' Hessian in lower band storage
``band[k, c]`` = H[c + k, c] over their 3 F coordinates (BAND sub-diagonals). Poses are twelve
numbers: the left gripper's position (3) and the direction of the end it clamps (3, any
length: only its direction counts, so no angle has a pole), then the right gripper's.
"""

import numba
import numpy as np
from scope_ros.rod.banded import cholesky, free_band, shifted_cholesky, solve
# How an equilibrium or a follow ends, and the follow's rules: the planar kernel's, shared.
from scope_ros.rod.kernel import (CONVERGED, LOOSE, NO_DESCENT, NOT_CONVERGED, NOT_FINITE,
                                  REFINE, RELAX, SNAP, SNAPPED)

BAND = 8
"""Sub-diagonals of the free nodes' Hessian in coordinates (3 per node, two neighbours)."""

COORDINATES = 12
"""Pose coordinates: each gripper's position (3) and clamped direction (3)."""

_JIT = {'cache': True, 'nogil': True, 'fastmath': False}


@numba.njit(**_JIT)
def energy(nodes, rest, k_s, k_b, masses, gravity):
    """Return the rod's energy at the nodes (M, 3), in joules: elastic and gravitational."""
    M = nodes.shape[0]
    total_s = 0.0
    total_b = 0.0
    total_g = 0.0
    px, py, pz = 0.0, 0.0, 0.0
    for j in range(M - 1):
        ex = nodes[j + 1, 0] - nodes[j, 0]
        ey = nodes[j + 1, 1] - nodes[j, 1]
        ez = nodes[j + 1, 2] - nodes[j, 2]
        norm = np.sqrt(ex * ex + ey * ey + ez * ez)
        excess = norm - rest
        total_s += excess * excess
        tx, ty, tz = ex / norm, ey / norm, ez / norm
        if j > 0:
            total_b += 1.0 - (px * tx + py * ty + pz * tz)
        px, py, pz = tx, ty, tz
    for p in range(M):
        total_g -= masses[p] * (gravity[0] * nodes[p, 0] + gravity[1] * nodes[p, 1]
                                + gravity[2] * nodes[p, 2])
    return 0.5 * k_s * total_s + k_b * total_b + total_g


@numba.njit(**_JIT)
def _bend_block(t, w, n, k_b, out):
    """
    Add the Hessian of -k_b (t . w) in the link a = n t (w fixed) into ``out`` (3, 3).

    d2 (a . w / |a|) / da2 = (-(w t' + t w') - (t . w) I + 3 (t . w) t t') / |a|^2.
    """
    c = t[0] * w[0] + t[1] * w[1] + t[2] * w[2]
    scale = -k_b / (n * n)
    for a in range(3):
        for b in range(3):
            h = -(w[a] * t[b] + t[a] * w[b]) + 3.0 * c * t[a] * t[b]
            if a == b:
                h -= c
            out[a, b] += scale * h


@numba.njit(**_JIT)
def terms(nodes, rest, k_s, k_b, masses, gravity, gradient, blocks, convex_stretch=False):
    """
    Return the energy; write the gradient (M, 3) and the node Hessian's blocks (M, 3, 3, 3).

    The Hessian over the links is block tridiagonal (stretch and bending on the diagonal,
    bending between neighbouring links); each link is the difference of its two nodes, which
    gives the node blocks. Gravity is linear: it adds to the gradient only. With
    ``convex_stretch`` a compressed link's transverse stiffness, k_s (1 - l_r / |e|) < 0, is
    left out: the stretch Hessian is then positive semidefinite (Newton's model where the
    exact Hessian is not positive definite).
    """
    M = nodes.shape[0]
    S = M - 1
    e = np.empty((S, 3))
    t = np.empty((S, 3))
    n = np.empty(S)
    for j in range(S):
        for a in range(3):
            e[j, a] = nodes[j + 1, a] - nodes[j, a]
        n[j] = np.sqrt(e[j, 0] ** 2 + e[j, 1] ** 2 + e[j, 2] ** 2)
        for a in range(3):
            t[j, a] = e[j, a] / n[j]
    # Link gradients and the link Hessian: D[j + 1] the diagonal block of link j, U[j + 1]
    # the block of links j (rows) and j + 1 (columns); zero padding at both ends.
    g_link = np.zeros((S, 3))
    D = np.zeros((S + 2, 3, 3))
    U = np.zeros((S + 1, 3, 3))
    e_s = 0.0
    e_b = 0.0
    for j in range(S):
        excess = n[j] - rest
        e_s += excess * excess
        f = k_s * excess
        ratio = 1.0 - rest / n[j]
        if convex_stretch and ratio < 0.0:
            ratio = 0.0
        for a in range(3):
            g_link[j, a] += f * t[j, a]
            for b in range(3):
                tt = t[j, a] * t[j, b]
                D[j + 1, a, b] += k_s * (tt + ratio * ((1.0 if a == b else 0.0) - tt))
    for i in range(S - 1):
        c = t[i, 0] * t[i + 1, 0] + t[i, 1] * t[i + 1, 1] + t[i, 2] * t[i + 1, 2]
        e_b += 1.0 - c
        for a in range(3):
            # d(-k_b t_i . t_j)/d e_i = -k_b (t_j - c t_i) / |e_i|.
            g_link[i, a] -= k_b * (t[i + 1, a] - c * t[i, a]) / n[i]
            g_link[i + 1, a] -= k_b * (t[i, a] - c * t[i + 1, a]) / n[i + 1]
        _bend_block(t[i], t[i + 1], n[i], k_b, D[i + 1])
        _bend_block(t[i + 1], t[i], n[i + 1], k_b, D[i + 2])
        # d2(-k_b t_i . t_j)/(d e_i d e_j) = -k_b P_i P_j / (|e_i| |e_j|).
        for a in range(3):
            for b in range(3):
                h = 0.0
                for k in range(3):
                    pik = (1.0 if a == k else 0.0) - t[i, a] * t[i, k]
                    pkj = (1.0 if k == b else 0.0) - t[i + 1, k] * t[i + 1, b]
                    h += pik * pkj
                U[i + 1, a, b] = -k_b * h / (n[i] * n[i + 1])
    e_g = 0.0
    for p in range(M):
        for a in range(3):
            before = g_link[p - 1, a] if p > 0 else 0.0
            after = g_link[p, a] if p < S else 0.0
            gradient[p, a] = before - after - masses[p] * gravity[a]
            e_g -= masses[p] * gravity[a] * nodes[p, a]
    blocks[:] = 0.0
    for p in range(M):
        for a in range(3):
            for b in range(3):
                # HN[p, p] = D[p-1] + D[p] - U[p-1] - U[p-1]' (links p - 1 and p).
                blocks[p, 0, a, b] = D[p, a, b] + D[p + 1, a, b] - U[p, a, b] - U[p, b, a]
                if p < M - 1:
                    # HN[p, p+1] = U[p-1] - D[p] + U[p].
                    blocks[p, 1, a, b] = U[p, a, b] - D[p + 1, a, b] + U[p + 1, a, b]
                if p < M - 2:
                    # HN[p, p+2] = -U[p].
                    blocks[p, 2, a, b] = -U[p + 1, a, b]
    return 0.5 * k_s * e_s + k_b * e_b + e_g


@numba.njit(**_JIT)
def _unit(poses, offset):
    """Return the unit vector of the direction at ``poses[offset:offset + 3]``, and its norm."""
    x, y, z = poses[offset], poses[offset + 1], poses[offset + 2]
    norm = np.sqrt(x * x + y * y + z * z)
    return np.array([x / norm, y / norm, z / norm]), norm


@numba.njit(**_JIT)
def clamp(nodes, poses, s, rest):
    """Set both clamped end segments (s + 1 nodes each) of ``nodes`` from ``poses`` (12,)."""
    M = nodes.shape[0]
    left, _ = _unit(poses, 3)
    right, _ = _unit(poses, 9)
    for k in range(s + 1):
        for a in range(3):
            nodes[k, a] = poses[a] + rest * k * left[a]
            nodes[M - 1 - k, a] = poses[6 + a] - rest * k * right[a]


@numba.njit(**_JIT)
def equilibrium(nodes, poses, s, rest, k_s, k_b, masses, gravity, tolerance, max_iterations,
                blocks, factor, max_move=0.0):
    """
    Find the equilibrium nearest ``nodes`` (M, 3, overwritten) with the clamps at ``poses``.

    Newton's method on the free nodes with a backtracking line search on the energy; where
    the Hessian is not positive definite, on the Hessian without the compressed links'
    transverse part, shifted (Levenberg) only if that is not positive definite either. Only
    a point whose exact Hessian is positive definite is an equilibrium. Returns ``(code,
    iterations, largest force on a free node, energy)``; at CONVERGED, ``blocks`` and
    ``factor`` hold the Hessian and the free nodes' Cholesky factor there. ``max_move`` (m, if
    positive) caps how far a step moves a node, so that the descent stays in its basin.
    """
    M = nodes.shape[0]
    f0, f1 = s + 1, M - s - 1
    n = 3 * (f1 - f0)
    clamp(nodes, poses, s, rest)
    gradient = np.empty((M, 3))
    band = np.empty((BAND + 1, n))
    step = np.empty(n)
    trial = nodes.copy()
    model = np.empty_like(blocks)
    e = terms(nodes, rest, k_s, k_b, masses, gravity, gradient, blocks)
    force = 0.0
    for iteration in range(max_iterations + 1):
        force = 0.0
        for p in range(f0, f1):
            for a in range(3):
                force = max(force, abs(gradient[p, a]))
        if not np.isfinite(e) or not np.isfinite(force):
            return NOT_FINITE, iteration, force, e
        free_band(blocks, f0, f1, band)
        if cholesky(band, 0.0, factor):
            if force <= tolerance:
                return CONVERGED, iteration, force, e
        else:
            # Far from an equilibrium, compressed links make the Hessian indefinite, by their
            # axial force over their length: a Levenberg shift that large stalls the soft
            # modes (a hanging cable's swing). Newton's model leaves that part out first; a
            # shift only where it is not enough.
            terms(nodes, rest, k_s, k_b, masses, gravity, gradient, model, True)
            free_band(model, f0, f1, band)
            shifted_cholesky(band, factor)
        if iteration == max_iterations:
            break
        slope = 0.0
        for p in range(f0, f1):
            for a in range(3):
                step[3 * (p - f0) + a] = -gradient[p, a]
        solve(factor, step)
        for p in range(f0, f1):
            for a in range(3):
                slope += gradient[p, a] * step[3 * (p - f0) + a]
        alpha = 1.0
        if max_move > 0.0:
            longest = 0.0
            for c in range(0, n, 3):
                longest = max(longest, np.sqrt(step[c] ** 2 + step[c + 1] ** 2
                                               + step[c + 2] ** 2))
            alpha = min(1.0, max_move / longest) if longest > 0.0 else 1.0
        while True:
            for p in range(f0, f1):
                for a in range(3):
                    trial[p, a] = nodes[p, a] + alpha * step[3 * (p - f0) + a]
            e_trial = energy(trial, rest, k_s, k_b, masses, gravity)
            # Near the minimum the energy's rounding hides the decrease (its weight's part is
            # large, its change a square of small forces): a full Newton step that keeps it
            # within rounding is taken, as is one whose predicted decrease is below it.
            if (e_trial <= e + 1e-4 * alpha * slope
                    or (alpha == 1.0 and (e_trial <= e + 1e-12 * abs(e)
                                          or -slope <= 1e-11 * abs(e)))):
                break
            alpha *= 0.5
            if alpha < 1e-10:
                return NO_DESCENT, iteration, force, e
        nodes[:] = trial
        e = terms(nodes, rest, k_s, k_b, masses, gravity, gradient, blocks)
    return NOT_CONVERGED, max_iterations, force, e


@numba.njit(**_JIT)
def equilibria(nodes, poses, s, rest, k_s, k_b, masses, gravity, tolerance, max_iterations,
               blocks, factors, codes, iterations, forces, energies):
    """Run :func:`equilibrium` on a batch (B, ...) of rods; write each one's results."""
    for b in range(nodes.shape[0]):
        codes[b], iterations[b], forces[b], energies[b] = equilibrium(
            nodes[b], poses[b], s, rest, k_s, k_b, masses, gravity, tolerance, max_iterations,
            blocks[b], factors[b])


@numba.njit(**_JIT)
def clamp_motion(poses, s, rest, M, moved):
    """Write the clamped nodes' d(nodes)/d(poses) (M, 3, 12) into ``moved`` (others zero)."""
    moved[:] = 0.0
    for g in range(2):
        unit, norm = _unit(poses, 6 * g + 3)
        for k in range(s + 1):
            node = k if g == 0 else M - 1 - k
            sign = 1.0 if g == 0 else -1.0
            for a in range(3):
                moved[node, a, 6 * g + a] = 1.0
                for b in range(3):
                    # d(unit)/d(direction) = (I - u u') / |direction|.
                    project = (1.0 if a == b else 0.0) - unit[a] * unit[b]
                    moved[node, a, 6 * g + 3 + b] = sign * rest * k * project / norm


@numba.njit(**_JIT)
def sensitivity(poses, blocks, factor, s, rest, moved):
    """
    Write d(nodes)/d(poses) (M, 3, 12) at an equilibrium into ``moved``.

    At an equilibrium the free nodes' gradient vanishes (gravity is constant): H_ff dx_f =
    -H_fc dc, with dc the clamped nodes' motion for each pose coordinate; only the two free
    nodes beside each clamp couple to it.
    """
    M = blocks.shape[0]
    f0, f1 = s + 1, M - s - 1
    n = 3 * (f1 - f0)
    clamp_motion(poses, s, rest, M, moved)
    rhs = np.zeros((n, COORDINATES))
    for p in (f0, f0 + 1, f1 - 2, f1 - 1):
        for q in range(max(p - 2, 0), min(p + 3, M)):
            if f0 <= q < f1:
                continue                     # only the clamped nodes move with the poses
            for a in range(3):
                for b in range(3):
                    # H[(p, a), (q, b)]: stored from the lower node.
                    h = blocks[q, p - q, b, a] if q < p else blocks[p, q - p, a, b]
                    for c in range(COORDINATES):
                        rhs[3 * (p - f0) + a, c] -= h * moved[q, b, c]
    solve(factor, rhs)
    for p in range(f0, f1):
        for a in range(3):
            for c in range(COORDINATES):
                moved[p, a, c] = rhs[3 * (p - f0) + a, c]


@numba.njit(**_JIT)
def sensitivities(poses, blocks, factors, s, rest, moved):
    """Run :func:`sensitivity` on a batch of equilibria: moved (B, M, 3, 12)."""
    for b in range(poses.shape[0]):
        sensitivity(poses[b], blocks[b], factors[b], s, rest, moved[b])


@numba.njit(**_JIT)
def positive_beyond(blocks, s, margin):
    """Tell whether every eigenvalue of the free nodes' Hessian exceeds ``margin``."""
    M = blocks.shape[0]
    f0, f1 = s + 1, M - s - 1
    band = np.empty((BAND + 1, 3 * (f1 - f0)))
    factor = np.empty_like(band)
    free_band(blocks, f0, f1, band)
    return cholesky(band, -margin, factor)


@numba.njit(**_JIT)
def _turn(before, after):
    """Return the rotation (3, 3) taking unit ``before`` to unit ``after`` the short way."""
    axis = np.array([before[1] * after[2] - before[2] * after[1],
                     before[2] * after[0] - before[0] * after[2],
                     before[0] * after[1] - before[1] * after[0]])
    c = before[0] * after[0] + before[1] * after[1] + before[2] * after[2]
    rotation = np.eye(3)
    if c <= -1.0 + 1e-12:
        return rotation                      # a half turn has no short way: carried as is
    # Rodrigues: R = I + [v]x + [v]x^2 / (1 + c), v = before x after.
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    return rotation + k + k @ k / (1.0 + c)


@numba.njit(**_JIT)
def carry(nodes, old, new):
    """
    Move the nodes (M, 3) with the clamps from poses ``old`` to ``new`` (12,).

    Each node takes a blend of the two grippers' rigid motions (a translation and the turn of
    its clamped direction), weighted by how far along the cable it is: the first guess of a
    followed cable, with no push along any soft mode.
    """
    M = nodes.shape[0]
    turns = np.empty((2, 3, 3))
    for g in range(2):
        before, _ = _unit(old, 6 * g + 3)
        after, _ = _unit(new, 6 * g + 3)
        turns[g] = _turn(before, after)
    for p in range(M):
        u = p / (M - 1)
        moved = np.zeros(3)
        for g in range(2):
            weight = 1.0 - u if g == 0 else u
            offset = nodes[p] - old[6 * g:6 * g + 3]
            moved += weight * (new[6 * g:6 * g + 3] + turns[g] @ offset)
        nodes[p] = moved


@numba.njit(**_JIT)
def _largest_move(x, y):
    """Return the largest distance between corresponding nodes of x and y (M, 3)."""
    largest = 0.0
    for p in range(x.shape[0]):
        d = (x[p, 0] - y[p, 0]) ** 2 + (x[p, 1] - y[p, 1]) ** 2 + (x[p, 2] - y[p, 2]) ** 2
        largest = max(largest, np.sqrt(d))
    return largest


@numba.njit(**_JIT)
def predict(nodes, old, new, increment, blocks, factor, s, rest, limit, moved):
    """
    Move an equilibrium at poses ``old`` to its first-order prediction at ``new``.

    Where the tangent would move a node farther than ``limit`` (near a loss of stability, it
    says little of where the cable goes), the nodes are carried with the clamps instead.
    """
    M = nodes.shape[0]
    sensitivity(old, blocks, factor, s, rest, moved)
    largest = 0.0
    change = np.zeros((M, 3))
    for p in range(s + 1, M - s - 1):
        for a in range(3):
            for c in range(COORDINATES):
                change[p, a] += moved[p, a, c] * increment[c]
        largest = max(largest, np.sqrt(change[p, 0] ** 2 + change[p, 1] ** 2
                                       + change[p, 2] ** 2))
    if largest > limit:
        carry(nodes, old, new)
        return
    for p in range(s + 1, M - s - 1):
        for a in range(3):
            nodes[p, a] += change[p, a]


@numba.njit(**_JIT)
def follow(nodes, poses, substeps, s, rest, k_s, k_b, masses, gravity, tolerance,
           max_iterations, out, codes):
    """
    Continue an equilibrium along a pose path, as a cable moved quasi-statically would go.

    As the planar kernel's: between consecutive poses (T, 12) the clamps move linearly (each
    direction along the great circle between its two), to pose t in ``substeps[t]`` increments,
    each equilibrium found by Newton from the last one's first-order prediction; an increment
    that moves a node more than SNAP times as far as a rigid carry would is followed again in
    REFINE parts, and where one still does, the cable has snapped (SNAPPED). Writes each
    pose's equilibrium into ``out`` (T, M, 3) and its code into ``codes`` (T,).
    """
    M = nodes.shape[0]
    n = 3 * (M - 2 * (s + 1))
    blocks = np.empty((M, 3, 3, 3))
    factor = np.empty((BAND + 1, n))
    x = nodes.copy()
    codes[:] = NOT_CONVERGED
    code, _, _, _ = equilibrium(x, poses[0], s, rest, k_s, k_b, masses, gravity, tolerance,
                                max_iterations, blocks, factor)
    codes[0] = code
    out[0] = x
    if code != CONVERGED:
        return
    before = np.empty((M, 3))
    predicted = np.empty((M, 3))
    previous = np.empty((M, 3))
    moved = np.empty((M, 3, COORDINATES))
    here = np.empty(COORDINATES)
    last = np.empty(COORDINATES)
    length = rest * (M - 1)
    for t in range(1, poses.shape[0]):
        start, end = poses[t - 1], poses[t]
        count = substeps[t]
        # No node of a cable carried along rigidly moves more than this per increment.
        rigid = 0.0
        for g in range(2):
            shift = np.sqrt(np.sum((end[6 * g:6 * g + 3] - start[6 * g:6 * g + 3]) ** 2))
            a, _ = _unit(start, 6 * g + 3)
            b, _ = _unit(end, 6 * g + 3)
            angle = np.arccos(min(1.0, max(-1.0, a[0] * b[0] + a[1] * b[1] + a[2] * b[2])))
            rigid = max(rigid, (shift + angle * length) / count)
        limit = max(SNAP * rigid, 1e-9 * length)
        here[:] = start
        for k_step in range(1, count + 1):
            wanted = tolerance if k_step == count else LOOSE * tolerance
            before[:] = x
            last[:] = here
            fraction = k_step / count
            for c in range(COORDINATES):
                here[c] = (1.0 - fraction) * start[c] + fraction * end[c]
            increment = here - last
            predict(x, last, here, increment, blocks, factor, s, rest, limit, moved)
            predicted[:] = x
            code, _, _, _ = equilibrium(x, here, s, rest, k_s, k_b, masses, gravity, wanted,
                                        max_iterations, blocks, factor, RELAX * rest)
            if code == CONVERGED and (_largest_move(x, before) > limit
                                      or _largest_move(x, predicted) > max(rigid,
                                                                           1e-9 * length)):
                # Fast, or a snap? Again in finer increments (as in the planar kernel), each
                # from its first-order prediction: a hanging cable's soft swing makes a carried
                # guess millimetres off, and its Newton long.
                x[:] = before
                equilibrium(x, last, s, rest, k_s, k_b, masses, gravity, LOOSE * tolerance,
                            max_iterations, blocks, factor)     # the factor there, again
                fine_increment = increment / REFINE
                for k in range(1, REFINE + 1):
                    fine = last + increment * (k / REFINE)
                    previous[:] = x
                    predict(x, fine - fine_increment, fine, fine_increment, blocks, factor, s,
                            rest, limit, moved)
                    code, _, _, _ = equilibrium(x, fine, s, rest, k_s, k_b, masses, gravity,
                                                wanted, max_iterations, blocks, factor,
                                                RELAX * rest)
                    if code != CONVERGED:
                        break
                    if _largest_move(x, previous) > limit:
                        code = SNAPPED
                        break
            if code != CONVERGED:
                codes[t] = code
                return
        codes[t] = CONVERGED
        out[t] = x
