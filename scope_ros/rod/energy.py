"""
The elastic rod: stretching and bending energy of a planar chain of nodes, with its gradient.

The energy-based baseline's model (docs/method.md, section 8), used by the baseline, by the mock
gripper's cable and by open-loop execution. numpy only.
"""

import dataclasses

import numpy as np

STRETCH_STIFFNESS = 4.8491e3
"""K_s * l_s of the published model: K_s = 4.8491e3 / l_s."""

BEND_STIFFNESS = 0.0447
"""K_b * l_s of the published model: K_b = 0.0447 / l_s."""


def _nodes_gradient(d_seg, shape):
    """Return the gradient on the nodes (N, d) of a function of the segments, given d/d e_i."""
    grad = np.zeros_like(shape)
    grad[:-1] -= d_seg
    grad[1:] += d_seg
    return grad


def stretch_energy(shape, rest_length):
    """
    Return E_s = sum_i (|p[i+1] - p[i]| - l_s)^2 and its gradient (N, d).

    Parameters
    ----------
    shape : numpy.ndarray, shape (N, d)
        Node positions.
    rest_length : float
        l_s (m).

    """
    seg = np.diff(shape, axis=0)
    norm = np.linalg.norm(seg, axis=1)
    excess = norm - rest_length
    d_seg = (2.0 * excess / norm)[:, None] * seg
    return float(np.sum(excess ** 2)), _nodes_gradient(d_seg, shape)


def bend_energy(shape):
    """
    Return E_b = sum of squared turning angles at the interior nodes, and its gradient (N, 2).

    The turning angle at node i is ``atan(cross(e[i-1], e[i]) / dot(e[i-1], e[i]))`` as in the
    original (atan, not atan2: the same for turns below 90 degrees).

    Parameters
    ----------
    shape : numpy.ndarray, shape (N, 2)
        Node positions.

    """
    seg = np.diff(shape, axis=0)
    a, b = seg[:-1], seg[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = np.sum(a * b, axis=1)
    with np.errstate(divide='ignore', invalid='ignore'):
        theta = np.arctan(cross / dot)
    theta = np.where(np.isfinite(theta), theta, np.sign(cross) * np.pi / 2.0)
    # d atan(c / d) = (d dc - c dd) / (c^2 + d^2), the same as atan2's derivative.
    scale = (2.0 * theta / (cross ** 2 + dot ** 2))[:, None]
    d_a = scale * (dot[:, None] * np.column_stack([b[:, 1], -b[:, 0]]) - cross[:, None] * b)
    d_b = scale * (dot[:, None] * np.column_stack([-a[:, 1], a[:, 0]]) - cross[:, None] * a)
    d_seg = np.zeros_like(seg)
    d_seg[:-1] += d_a
    d_seg[1:] += d_b
    return float(np.sum(theta ** 2)), _nodes_gradient(d_seg, shape)


@dataclasses.dataclass(frozen=True)
class RodModel:
    """
    The baseline's rod: stiffnesses from the segment length, energy with its gradient.

    Attributes
    ----------
    rest_length : float
        l_s (m).
    stretch_stiffness : float
        K_s.
    bend_stiffness : float
        K_b.

    """

    rest_length: float
    stretch_stiffness: float
    bend_stiffness: float

    @classmethod
    def published(cls, rest_length, stretch=STRETCH_STIFFNESS, bend=BEND_STIFFNESS):
        """Return the model with K_s = stretch / l_s and K_b = bend / l_s."""
        return cls(float(rest_length), stretch / rest_length, bend / rest_length)

    def energy(self, shape):
        """Return 0.5 K_s E_s + 0.5 K_b E_b of a shape (N, 2), and its gradient (N, 2)."""
        e_s, g_s = stretch_energy(shape, self.rest_length)
        e_b, g_b = bend_energy(shape)
        return (0.5 * self.stretch_stiffness * e_s + 0.5 * self.bend_stiffness * e_b,
                0.5 * self.stretch_stiffness * g_s + 0.5 * self.bend_stiffness * g_b)
