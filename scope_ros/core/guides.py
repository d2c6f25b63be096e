"""
Guide trajectories g (T, N, d) for SCOPE's guide term: linear or angle interpolation.

Both start at the start shape and end at the target shape exactly.
"""

import numpy as np

from scope_ros.core import shapes


# The linear guide is the linear interpolation of every node: g[t] = (1 - s) start + s target.
linear = shapes.linear_interpolation


def wrap_angle(angle):
    """Wrap angles (rad) into (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle), 2.0 * np.pi)


def angle(start, target, num_steps):
    """
    Return shapes that turn every segment's angle from start to target, shape (T, N, 2).

    At step t (s = t / (T - 1)) segment i points at ``a_i + s * wrap(b_i - a_i)`` (a, b: its
    angle in the start and in the target; the shorter way round) and is
    ``(1 - s) * |e_i(start)| + s * |e_i(target)|`` long, so every guide shape keeps each segment
    at its length, like the energy-based baseline's profiles. The shape is placed so that its
    centroid moves on the straight line between the two shapes' centroids; its end nodes (which
    the guide term leaves free) follow it, so the grippers' paths are consistent with the shapes.

    In space (d = 3) each segment's direction turns on the great circle from its start to its
    target direction, at the same constant rate.

    Parameters
    ----------
    start : array_like, shape (N, 2) or (N, 3)
        The shape at t = 0.
    target : array_like, shape (N, 2) or (N, 3)
        The shape at t = T - 1.
    num_steps : int
        T.

    """
    start = np.asarray(start, dtype=float)
    target = np.asarray(target, dtype=float)
    if start.shape[1] == 3:
        return _angle_3d(start, target, num_steps)
    seg_start, seg_target = shapes.segments(start), shapes.segments(target)
    angle_start = np.arctan2(seg_start[:, 1], seg_start[:, 0])
    turn = wrap_angle(np.arctan2(seg_target[:, 1], seg_target[:, 0]) - angle_start)
    len_start = np.linalg.norm(seg_start, axis=1)
    len_target = np.linalg.norm(seg_target, axis=1)
    s = np.linspace(0.0, 1.0, num_steps)[:, None]                     # (T, 1)
    angles = angle_start[None] + s * turn[None]                       # (T, N-1)
    lengths = (1.0 - s) * len_start[None] + s * len_target[None]
    steps = lengths[..., None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    chain = np.concatenate([np.zeros((num_steps, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    centroid = (1.0 - s) * start.mean(axis=0) + s * target.mean(axis=0)   # (T, 2)
    guide = chain - chain.mean(axis=1, keepdims=True) + centroid[:, None, :]
    guide[0], guide[-1] = start, target
    return guide


def _angle_3d(start, target, num_steps):
    """Do the angle guide in space: each segment turns on the great circle to its target."""
    seg_start, seg_target = shapes.segments(start), shapes.segments(target)
    len_start = np.linalg.norm(seg_start, axis=1)
    len_target = np.linalg.norm(seg_target, axis=1)
    a = seg_start / len_start[:, None]
    b = seg_target / len_target[:, None]
    cosine = np.clip(np.sum(a * b, axis=1), -1.0, 1.0)
    theta = np.arccos(cosine)                                           # (N-1,)
    # The unit vector orthogonal to a towards b; for (anti)parallel pairs any orthogonal one.
    towards = b - cosine[:, None] * a
    norm = np.linalg.norm(towards, axis=1)
    fallback = np.cross(a, [0.0, 0.0, 1.0])
    fallback[np.linalg.norm(fallback, axis=1) < 1e-9] = [1.0, 0.0, 0.0]
    towards = np.where(norm[:, None] > 1e-12, towards / np.maximum(norm, 1e-300)[:, None],
                       fallback / np.linalg.norm(fallback, axis=1, keepdims=True))
    s = np.linspace(0.0, 1.0, num_steps)[:, None]                      # (T, 1)
    angle_t = s * theta[None]                                          # (T, N-1)
    direction = (np.cos(angle_t)[..., None] * a[None]
                 + np.sin(angle_t)[..., None] * towards[None])         # (T, N-1, 3)
    lengths = (1.0 - s) * len_start[None] + s * len_target[None]
    chain = np.concatenate([np.zeros((num_steps, 1, 3)),
                            np.cumsum(lengths[..., None] * direction, axis=1)], axis=1)
    centroid = (1.0 - s) * start.mean(axis=0) + s * target.mean(axis=0)
    guide = chain - chain.mean(axis=1, keepdims=True) + centroid[:, None, :]
    guide[0], guide[-1] = start, target
    return guide


GUIDES = {'linear': linear, 'angle': angle}
"""Guides by their ``guide`` parameter name: ``name -> f(start, target, num_steps)``."""
