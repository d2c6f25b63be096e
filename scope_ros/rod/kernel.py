r"""
The clamped rod's arithmetic, compiled: energy, gradient, banded Hessian, Newton, sensitivity.

These loops are the inner loop of every physical plan (a plan finds a few hundred equilibria):
written as numpy array expressions over the rod's 58 nodes they cost numpy's call overhead,
about 0.2 ms a Newton step, where the arithmetic itself is microseconds. numba compiles them
(cached on disk after the first run). The mathematics is :mod:`scope_ros.rod.clamped`'s
(docs/method.md, section 8):

.. math::

    E = \tfrac12 K_s \sum_j (|e_j| - l_r)^2 + \tfrac12 K_b \sum_i \theta_i^2

Layouts: nodes (M, 2); the node Hessian as blocks ``HN[p, k, a, b]``, the entry of node p's
coordinate a with node p + k's coordinate b (k = 0, 1, 2: nodes couple to two neighbours each
side); the free nodes' Hessian in lower band storage ``band[k, c]`` = H[c + k, c] over the
free nodes' coordinates (2 F of them, BAND sub-diagonals); its Cholesky factor in the same
storage.
"""

import numba
import numpy as np
from scope_ros.rod.banded import cholesky, free_band, shifted_cholesky, solve

BAND = 5
"""Sub-diagonals of the free nodes' Hessian in coordinates."""

CONVERGED, NOT_CONVERGED, NO_DESCENT, NOT_FINITE, SNAPPED = 0, 1, 2, 3, 4
"""How :func:`equilibrium` ended (its first return value)."""

SNAP = 10.0
"""A followed cable whose nodes move more than this many times as far as a rigidly carried one
would, in one small increment of the clamps, has snapped to another branch."""

RELAX = 0.1
"""A followed cable's Newton steps move no node more than this many rest lengths."""

LOOSE = 1e3
"""How much looser the force tolerance is at a followed cable's increments between two poses
than at the poses: a thousandth of EI / L^2 leaves a node within 0.1 mm of its branch's
equilibrium (a fraction of an increment), where the next increment starts."""

REFINE = 16
"""Finer increments an increment that moved the cable fast is followed again in."""

_JIT = {'cache': True, 'nogil': True, 'fastmath': False}


@numba.njit(**_JIT)
def energy(nodes, rest, k_s, k_b):
    """Return the rod's energy at the nodes (M, 2), in joules."""
    M = nodes.shape[0]
    total_s = 0.0
    total_b = 0.0
    for j in range(M - 1):
        ex = nodes[j + 1, 0] - nodes[j, 0]
        ey = nodes[j + 1, 1] - nodes[j, 1]
        excess = np.sqrt(ex * ex + ey * ey) - rest
        total_s += excess * excess
        if j < M - 2:
            fx = nodes[j + 2, 0] - nodes[j + 1, 0]
            fy = nodes[j + 2, 1] - nodes[j + 1, 1]
            theta = np.arctan2(ex * fy - ey * fx, ex * fx + ey * fy)
            total_b += theta * theta
    return 0.5 * (k_s * total_s + k_b * total_b)


@numba.njit(**_JIT)
def terms(nodes, rest, k_s, k_b, gradient, blocks):
    """
    Return the energy; write the gradient (M, 2) and the node Hessian's blocks (M, 3, 2, 2).

    The Hessian over the segments is block tridiagonal (stretch on the diagonal, bending on it
    and between neighbouring segments); each segment is the difference of its two nodes, which
    gives the node blocks.
    """
    M = nodes.shape[0]
    S = M - 1
    ex = np.empty(S)
    ey = np.empty(S)
    for j in range(S):
        ex[j] = nodes[j + 1, 0] - nodes[j, 0]
        ey[j] = nodes[j + 1, 1] - nodes[j, 1]
    square = ex * ex + ey * ey
    norm = np.sqrt(square)
    px = -ey / square                       # segment j's angle's gradient: (-e_y, e_x) / |e|^2
    py = ex / square
    kb_theta = np.zeros(S + 1)              # kb_theta[j + 1]: the turn between segments j, j + 1
    e_s = 0.0
    e_b = 0.0
    for j in range(S):
        excess = norm[j] - rest
        e_s += excess * excess
    for j in range(S - 1):
        theta = np.arctan2(ex[j] * ey[j + 1] - ey[j] * ex[j + 1],
                           ex[j] * ex[j + 1] + ey[j] * ey[j + 1])
        e_b += theta * theta
        kb_theta[j + 1] = k_b * theta
    dsx = np.empty(S)
    dsy = np.empty(S)
    for j in range(S):
        f = k_s * (norm[j] - rest) / norm[j]
        dsx[j] = f * ex[j]
        dsy[j] = f * ey[j]
    for j in range(S - 1):
        # d theta / d a = -a_perp / |a|^2, d theta / d b = b_perp / |b|^2.
        dsx[j] -= kb_theta[j + 1] * px[j]
        dsy[j] -= kb_theta[j + 1] * py[j]
        dsx[j + 1] += kb_theta[j + 1] * px[j + 1]
        dsy[j + 1] += kb_theta[j + 1] * py[j + 1]
    gradient[0, 0] = -dsx[0]
    gradient[0, 1] = -dsy[0]
    for p in range(1, M - 1):
        gradient[p, 0] = dsx[p - 1] - dsx[p]
        gradient[p, 1] = dsy[p - 1] - dsy[p]
    gradient[M - 1, 0] = dsx[S - 1]
    gradient[M - 1, 1] = dsy[S - 1]
    # The segments' Hessian: diagonal blocks d (xx, xy, yy) and j with j + 1 blocks u.
    dxx = np.zeros(S + 2)                   # index j + 1 holds segment j (zero padding)
    dxy = np.zeros(S + 2)
    dyy = np.zeros(S + 2)
    uxx = np.zeros(S + 1)                   # index j + 1 holds segments j, j + 1
    uxy = np.zeros(S + 1)
    uyx = np.zeros(S + 1)
    uyy = np.zeros(S + 1)
    for j in range(S):
        ratio = rest / norm[j]
        ux = ex[j] / norm[j]
        uy = ey[j] / norm[j]
        count = 1.0 if j == 0 or j == S - 1 else 2.0      # end segments bend at one node
        turn = kb_theta[j] - kb_theta[j + 1]
        fourth = square[j] * square[j]
        hxx = 2.0 * ex[j] * ey[j] / fourth
        hxy = (ey[j] * ey[j] - ex[j] * ex[j]) / fourth
        stretch = k_s * (1.0 - ratio)
        dxx[j + 1] = stretch + k_s * ratio * ux * ux + k_b * count * px[j] * px[j] + turn * hxx
        dxy[j + 1] = k_s * ratio * ux * uy + k_b * count * px[j] * py[j] + turn * hxy
        dyy[j + 1] = stretch + k_s * ratio * uy * uy + k_b * count * py[j] * py[j] - turn * hxx
    for j in range(S - 1):
        uxx[j + 1] = -k_b * px[j] * px[j + 1]
        uxy[j + 1] = -k_b * px[j] * py[j + 1]
        uyx[j + 1] = -k_b * py[j] * px[j + 1]
        uyy[j + 1] = -k_b * py[j] * py[j + 1]
    blocks[:] = 0.0
    for p in range(M):
        # HN[p, p] = HS[p-1, p-1] + HS[p, p] - HS[p-1, p] - HS[p, p-1].
        blocks[p, 0, 0, 0] = dxx[p] + dxx[p + 1] - 2.0 * uxx[p]
        blocks[p, 0, 0, 1] = dxy[p] + dxy[p + 1] - uxy[p] - uyx[p]
        blocks[p, 0, 1, 0] = blocks[p, 0, 0, 1]
        blocks[p, 0, 1, 1] = dyy[p] + dyy[p + 1] - 2.0 * uyy[p]
        if p < M - 1:
            # HN[p, p+1] = HS[p-1, p] - HS[p, p] + HS[p, p+1].
            blocks[p, 1, 0, 0] = uxx[p] - dxx[p + 1] + uxx[p + 1]
            blocks[p, 1, 0, 1] = uxy[p] - dxy[p + 1] + uxy[p + 1]
            blocks[p, 1, 1, 0] = uyx[p] - dxy[p + 1] + uyx[p + 1]
            blocks[p, 1, 1, 1] = uyy[p] - dyy[p + 1] + uyy[p + 1]
        if p < M - 2:
            # HN[p, p+2] = -HS[p, p+1].
            blocks[p, 2, 0, 0] = -uxx[p + 1]
            blocks[p, 2, 0, 1] = -uxy[p + 1]
            blocks[p, 2, 1, 0] = -uyx[p + 1]
            blocks[p, 2, 1, 1] = -uyy[p + 1]
    return 0.5 * (k_s * e_s + k_b * e_b)


@numba.njit(**_JIT)
def clamp(nodes, poses, s, rest):
    """Set both clamped end segments (s + 1 nodes each) of ``nodes`` from ``poses`` (6,)."""
    M = nodes.shape[0]
    cl, sl = np.cos(poses[2]), np.sin(poses[2])
    cr, sr = np.cos(poses[5]), np.sin(poses[5])
    for k in range(s + 1):
        nodes[k, 0] = poses[0] + rest * k * cl
        nodes[k, 1] = poses[1] + rest * k * sl
        nodes[M - 1 - k, 0] = poses[3] - rest * k * cr
        nodes[M - 1 - k, 1] = poses[4] - rest * k * sr


@numba.njit(**_JIT)
def equilibrium(nodes, poses, s, rest, k_s, k_b, tolerance, max_iterations, blocks, factor,
                max_move=0.0):
    """
    Find the equilibrium nearest ``nodes`` (M, 2, overwritten) with the clamps at ``poses``.

    Newton's method on the free nodes with a backtracking line search on the energy and, where
    the Hessian is not positive definite, a Levenberg shift. Returns ``(code, iterations,
    largest force on a free node, energy)``; at CONVERGED, ``blocks`` and ``factor`` hold the
    Hessian and the free nodes' Cholesky factor there (for the sensitivity and the margin).
    ``max_move`` (m, if positive) caps how far a step moves a node: the descent then stays in
    the basin it starts in, as a relaxing cable does, where a long Newton step along a soft
    mode could cross into a neighbouring one.
    """
    M = nodes.shape[0]
    f0, f1 = s + 1, M - s - 1
    n = 2 * (f1 - f0)
    clamp(nodes, poses, s, rest)
    gradient = np.empty((M, 2))
    band = np.empty((BAND + 1, n))
    step = np.empty(n)
    trial = nodes.copy()
    e = terms(nodes, rest, k_s, k_b, gradient, blocks)
    force = 0.0
    for iteration in range(max_iterations + 1):
        force = 0.0
        for p in range(f0, f1):
            force = max(force, abs(gradient[p, 0]), abs(gradient[p, 1]))
        if not np.isfinite(e) or not np.isfinite(force):
            return NOT_FINITE, iteration, force, e
        free_band(blocks, f0, f1, band)
        if shifted_cholesky(band, factor) == 0.0 and force <= tolerance:
            return CONVERGED, iteration, force, e
        if iteration == max_iterations:
            break
        slope = 0.0
        for p in range(f0, f1):
            for a in range(2):
                step[2 * (p - f0) + a] = -gradient[p, a]
        solve(factor, step)
        for p in range(f0, f1):
            for a in range(2):
                slope += gradient[p, a] * step[2 * (p - f0) + a]
        alpha = 1.0
        if max_move > 0.0:
            longest = 0.0
            for c in range(0, n, 2):
                longest = max(longest, np.hypot(step[c], step[c + 1]))
            alpha = min(1.0, max_move / longest) if longest > 0.0 else 1.0
        while True:
            for p in range(f0, f1):
                for a in range(2):
                    trial[p, a] = nodes[p, a] + alpha * step[2 * (p - f0) + a]
            e_trial = energy(trial, rest, k_s, k_b)
            # Near the minimum the energy's rounding hides the decrease: a full Newton step
            # that keeps it within rounding is taken.
            if (e_trial <= e + 1e-4 * alpha * slope
                    or (alpha == 1.0 and e_trial <= e * (1.0 + 1e-12))):
                break
            alpha *= 0.5
            if alpha < 1e-10:
                return NO_DESCENT, iteration, force, e
        nodes[:] = trial
        e = terms(nodes, rest, k_s, k_b, gradient, blocks)
    return NOT_CONVERGED, max_iterations, force, e


@numba.njit(**_JIT)
def equilibria(nodes, poses, s, rest, k_s, k_b, tolerance, max_iterations, blocks, factors,
               codes, iterations, forces, energies):
    """Run :func:`equilibrium` on a batch (B, ...) of rods; write each one's results."""
    for b in range(nodes.shape[0]):
        codes[b], iterations[b], forces[b], energies[b] = equilibrium(
            nodes[b], poses[b], s, rest, k_s, k_b, tolerance, max_iterations, blocks[b],
            factors[b])


@numba.njit(**_JIT)
def sensitivity(poses, blocks, factor, s, rest, moved):
    """
    Write d(nodes)/d(poses) (M, 2, 6) at an equilibrium into ``moved``.

    At an equilibrium the free nodes' gradient vanishes: H_ff dx_f = -H_fc dc, with dc the
    clamped nodes' motion for each pose coordinate (a translation, or a turn about the
    gripper); only the two free nodes beside each clamp couple to it.
    """
    M = blocks.shape[0]
    f0, f1 = s + 1, M - s - 1
    n = 2 * (f1 - f0)
    moved[:] = 0.0
    cl, sl = np.cos(poses[2]), np.sin(poses[2])
    cr, sr = np.cos(poses[5]), np.sin(poses[5])
    for k in range(s + 1):
        moved[k, 0, 0] = 1.0
        moved[k, 1, 1] = 1.0
        moved[k, 0, 2] = -rest * k * sl
        moved[k, 1, 2] = rest * k * cl
        q = M - 1 - k
        moved[q, 0, 3] = 1.0
        moved[q, 1, 4] = 1.0
        moved[q, 0, 5] = rest * k * sr
        moved[q, 1, 5] = -rest * k * cr
    rhs = np.zeros((n, 6))
    for p in (f0, f0 + 1, f1 - 2, f1 - 1):
        for q in range(max(p - 2, 0), min(p + 3, M)):
            if f0 <= q < f1:
                continue                     # only the clamped nodes move with the poses
            for a in range(2):
                for b in range(2):
                    # H[(p, a), (q, b)]: stored from the lower node.
                    h = blocks[q, p - q, b, a] if q < p else blocks[p, q - p, a, b]
                    for c in range(6):
                        rhs[2 * (p - f0) + a, c] -= h * moved[q, b, c]
    solve(factor, rhs)
    for p in range(f0, f1):
        for a in range(2):
            for c in range(6):
                moved[p, a, c] = rhs[2 * (p - f0) + a, c]


@numba.njit(**_JIT)
def positive_beyond(blocks, s, margin):
    """Tell whether every eigenvalue of the free nodes' Hessian exceeds ``margin``."""
    M = blocks.shape[0]
    f0, f1 = s + 1, M - s - 1
    band = np.empty((BAND + 1, 2 * (f1 - f0)))
    factor = np.empty_like(band)
    free_band(blocks, f0, f1, band)
    return cholesky(band, -margin, factor)


@numba.njit(**_JIT)
def sensitivities(poses, blocks, factors, s, rest, moved):
    """Run :func:`sensitivity` on a batch of equilibria: moved (B, M, 2, 6)."""
    for b in range(poses.shape[0]):
        sensitivity(poses[b], blocks[b], factors[b], s, rest, moved[b])


@numba.njit(**_JIT)
def carry(nodes, old, new):
    """
    Move the free nodes of ``nodes`` (M, 2) with the clamps from poses ``old`` to ``new`` (6,).

    Each node takes a blend of the two grippers' rigid motions, weighted by how far along the
    cable it is: the first guess of a followed cable, free of the strain that moving the clamps
    alone would put next to them, and with no push along any soft mode.
    """
    M = nodes.shape[0]
    for p in range(M):
        u = p / (M - 1)
        x, y = nodes[p, 0], nodes[p, 1]
        moved_x, moved_y = 0.0, 0.0
        for g, weight in ((0, 1.0 - u), (1, u)):
            turn = new[3 * g + 2] - old[3 * g + 2]
            c, s_ = np.cos(turn), np.sin(turn)
            dx, dy = x - old[3 * g], y - old[3 * g + 1]
            moved_x += weight * (new[3 * g] + c * dx - s_ * dy)
            moved_y += weight * (new[3 * g + 1] + s_ * dx + c * dy)
        nodes[p, 0], nodes[p, 1] = moved_x, moved_y


@numba.njit(**_JIT)
def predict(nodes, old, new, increment, blocks, factor, s, rest, limit, moved):
    """
    Move an equilibrium at poses ``old`` to its first-order prediction at ``new``.

    ``nodes`` is the equilibrium (``blocks`` and ``factor`` its Hessian), ``new`` is ``old``
    + ``increment``.

    The branch's tangent (the sensitivity) keeps the links' lengths to first order, so that
    Newton starts with little force to remove. Where it would move a node farther than
    ``limit``, the equilibrium is close to losing its stability and the tangent says little
    of where the cable goes: the nodes are carried with the clamps instead (:func:`carry`).
    """
    M = nodes.shape[0]
    sensitivity(old, blocks, factor, s, rest, moved)
    largest = 0.0
    for p in range(s + 1, M - s - 1):
        dx = 0.0
        dy = 0.0
        for c in range(6):
            dx += moved[p, 0, c] * increment[c]
            dy += moved[p, 1, c] * increment[c]
        largest = max(largest, np.hypot(dx, dy))
    if largest > limit:
        carry(nodes, old, new)
        return
    for p in range(s + 1, M - s - 1):
        for a in range(2):
            for c in range(6):
                nodes[p, a] += moved[p, a, c] * increment[c]


@numba.njit(**_JIT)
def _largest_move(x, y):
    """Return the largest distance between corresponding nodes of x and y (M, 2)."""
    largest = 0.0
    for p in range(x.shape[0]):
        largest = max(largest, np.hypot(x[p, 0] - y[p, 0], x[p, 1] - y[p, 1]))
    return largest


@numba.njit(**_JIT)
def follow(nodes, poses, substeps, s, rest, k_s, k_b, tolerance, max_iterations, out, codes):
    """
    Continue an equilibrium along a pose path, as a cable moved quasi-statically would go.

    ``nodes`` (M, 2) start near the equilibrium at ``poses[0]``; between consecutive poses
    (T, 6) the clamps move linearly (yaws the short way round), to pose t in ``substeps[t]``
    increments, each equilibrium found by Newton from the last one's first-order prediction
    (:func:`predict`). An increment that moves a node more than SNAP times as far as
    the clamps would carry it rigidly is followed again in REFINE parts; where one of those
    still does, the cable has snapped (SNAPPED). Writes each pose's equilibrium into ``out``
    (T, M, 2) and its code into ``codes`` (T,); stops at the first failure.
    """
    M = nodes.shape[0]
    n = 2 * (M - 2 * (s + 1))
    blocks = np.empty((M, 3, 2, 2))
    factor = np.empty((BAND + 1, n))
    x = nodes.copy()
    codes[:] = NOT_CONVERGED
    code, _, _, _ = equilibrium(x, poses[0], s, rest, k_s, k_b, tolerance, max_iterations,
                                blocks, factor)
    codes[0] = code
    out[0] = x
    if code != CONVERGED:
        return
    here = poses[0].copy()
    increment = np.empty(6)
    before = np.empty((M, 2))
    predicted = np.empty((M, 2))
    previous = np.empty((M, 2))
    last = np.empty(6)
    moved = np.empty((M, 2, 6))
    length = rest * (M - 1)
    for t in range(1, poses.shape[0]):
        for c in range(6):
            d = poses[t, c] - poses[t - 1, c]
            if c == 2 or c == 5:
                d = np.arctan2(np.sin(d), np.cos(d))
            increment[c] = d / substeps[t]
        # No node of a cable carried along rigidly would move more than this per increment.
        rigid = 0.0
        for g in range(2):
            rigid = max(rigid, np.hypot(increment[3 * g], increment[3 * g + 1])
                        + abs(increment[3 * g + 2]) * length)
        limit = max(SNAP * rigid, 1e-9 * length)
        for k_step in range(substeps[t]):
            # Between the poses the cable is only tracked on its branch: a looser tolerance.
            wanted = tolerance if k_step == substeps[t] - 1 else LOOSE * tolerance
            # Newton from the branch's tangent, its steps capped (RELAX): the descent stays in
            # the basin the cable is in, as a slowly moved cable relaxes.
            before[:] = x
            last[:] = here
            here += increment
            if k_step == substeps[t] - 1:
                # The last increment ends exactly at the pose, not at a sum of increments.
                here[:] = poses[t]
            predict(x, last, here, increment, blocks, factor, s, rest, limit, moved)
            predicted[:] = x
            code, _, _, _ = equilibrium(x, here, s, rest, k_s, k_b, wanted, max_iterations,
                                        blocks, factor, RELAX * rest)
            if code == CONVERGED and (_largest_move(x, before) > limit
                                      or _largest_move(x, predicted) > max(rigid, 1e-9 * length)):
                # Fast, or a snap? Again in finer increments: a cable passing a softly
                # broken symmetry moves fast but in proportion to them; a snap's jump to
                # another branch stays. A correction larger than any rigid motion of the
                # increment means the increment stepped over a bifurcation (a straight cable
                # compressed past its buckling load in one increment may buckle to either
                # side): finer increments follow the side its imperfection favours.
                x[:] = before
                for k in range(1, REFINE + 1):
                    fine = here - increment * (1.0 - k / REFINE)
                    previous[:] = x
                    carry(x, last, fine)
                    last[:] = fine
                    code, _, _, _ = equilibrium(x, fine, s, rest, k_s, k_b, wanted,
                                                max_iterations, blocks, factor, RELAX * rest)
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
