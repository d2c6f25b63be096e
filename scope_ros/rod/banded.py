"""
Banded symmetric positive definite algebra, compiled: the rods' Newton steps and margins.

A matrix's lower band storage ``band[k, c]`` = H[c + k, c] (k = 0 .. w, w sub-diagonals, the
array's first dimension w + 1): the planar rod's free nodes' Hessian has w = 5, the hanging
rod's w = 8. Cholesky's factor is kept in the same storage. Shared by :mod:`scope_ros.rod.kernel`
and :mod:`scope_ros.rod.kernel3d`: the parts that do not depend on the dimension (the node
Hessian's blocks to the free nodes' band, a shifted factorisation, solves, eigenvalues).
"""

import numba
import numpy as np

_JIT = {'cache': True, 'nogil': True, 'fastmath': False}


@numba.njit(**_JIT)
def free_band(blocks, f0, f1, band):
    """
    Write the free nodes' (f0..f1-1) Hessian into lower band storage (w + 1, d F).

    ``blocks`` (M, 3, d, d) are the node Hessian's: node p's coordinate a with node p + k's
    coordinate b in ``blocks[p, k, a, b]``.
    """
    d = blocks.shape[2]
    band[:] = 0.0
    for q in range(f0, f1):
        for k in range(3):
            p = q + k                        # the column node q, the row node p >= q
            if p >= f1:
                break
            for b in range(d):
                c = d * (q - f0) + b
                for a in range(d):
                    r = d * (p - f0) + a
                    if r >= c:
                        # H[(p, a), (q, b)] = HN[q, p - q, b, a].
                        band[r - c, c] = blocks[q, k, b, a]


@numba.njit(**_JIT)
def shifted_cholesky(band, factor):
    """
    Factorise band + shift I with the least shift that makes it positive definite; return it.

    The shift grows by fours from 1e-8 of the largest diagonal entry (Levenberg): 0 where the
    band is positive definite itself.
    """
    largest = 0.0
    for c in range(band.shape[1]):
        largest = max(largest, abs(band[0, c]))
    shift = 0.0
    while not cholesky(band, shift, factor):
        shift = max(4.0 * shift, 1e-8 * largest, 1e-12)
    return shift


@numba.njit(**_JIT)
def cholesky(band, shift, factor):
    """Factorise the band + shift I (lower band Cholesky) into ``factor``; return success."""
    width = band.shape[0] - 1
    n = band.shape[1]
    for j in range(n):
        top = min(width, j)
        d = band[0, j] + shift
        for k in range(1, top + 1):
            d -= factor[k, j - k] * factor[k, j - k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        factor[0, j] = d
        for i in range(1, min(width, n - 1 - j) + 1):
            v = band[i, j]
            for k in range(1, min(width - i, j) + 1):
                v -= factor[i + k, j - k] * factor[k, j - k]
            factor[i, j] = v / d
    return True


@numba.njit(**_JIT)
def solve(factor, rhs):
    """Solve with a band Cholesky factor, in place over ``rhs`` (n,) or (n, m)."""
    width = factor.shape[0] - 1
    n = factor.shape[1]
    flat = rhs.reshape(n, -1)
    m = flat.shape[1]
    for c in range(m):
        for j in range(n):
            v = flat[j, c]
            for k in range(1, min(width, j) + 1):
                v -= factor[k, j - k] * flat[j - k, c]
            flat[j, c] = v / factor[0, j]
        for j in range(n - 1, -1, -1):
            v = flat[j, c]
            for k in range(1, min(width, n - 1 - j) + 1):
                v -= factor[k, j] * flat[j + k, c]
            flat[j, c] = v / factor[0, j]


@numba.njit(**_JIT)
def smallest_eigenvalue(factor, guess, iterations):
    """
    Return the matrix's smallest eigenvalue by inverse iteration on its Cholesky factor.

    ``guess`` (n,) is overwritten with the eigenvector's estimate; the Rayleigh quotient of
    the inverse after ``iterations`` solves.
    """
    v = guess / np.sqrt(np.sum(guess * guess))
    value = np.inf
    for _ in range(iterations):
        w = v.copy()
        solve(factor, w)
        value = 1.0 / np.sum(v * w)
        v = w / np.sqrt(np.sum(w * w))
    guess[:] = v
    return value


@numba.njit(**_JIT)
def smallest_eigenvalues(factors, guesses, iterations, values):
    """Run :func:`smallest_eigenvalue` on a batch of factors; guesses (B, n) overwritten."""
    for b in range(factors.shape[0]):
        values[b] = smallest_eigenvalue(factors[b], guesses[b], iterations)
