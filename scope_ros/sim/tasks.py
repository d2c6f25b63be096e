"""
The benchmark shapes and tasks of the paper, as the energy-based baseline's authors define them.

Each named shape is a dense planar curve resampled to N nodes by the baseline's rule (walk along
the dense samples; the next node is the first sample within 0.5 mm of the segment length from
the previous node). In a task the start shape is mirrored in y and the target shifted by +0.1 m
in x. See docs/method.md, section 10.
"""

import functools

import numpy as np

CABLE_LENGTH = 0.7
"""Nominal cable length L (m) of the benchmark."""

RESAMPLE_TOLERANCE = 0.5e-3
"""The baseline's resampling tolerance (m) on each segment's length."""

TARGET_SHIFT_X = 0.1
"""Shift (m) in x of a task's target shape."""

TASKS = {
    'QSW->HSW': ('QSW', 'HSW'),
    'I->S': ('I', 'S'),
    'U->QSW': ('U', 'QSW'),
    'QSW->L': ('QSW', 'L'),
}
"""The paper's four tasks: name -> (start shape name, target shape name)."""

_DENSE_SAMPLES = 1_000_001
_L_PIECE_SAMPLES = 5_000


def _rotate(points, degrees):
    a = np.deg2rad(degrees)
    rotation = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return points @ rotation.T


def _sine(l0, extra, periods, amplitude, frequency, cable_length):
    r = cable_length / l0 + extra
    x = np.linspace(0.0, np.pi * r / periods, _DENSE_SAMPLES)
    return np.column_stack([x, amplitude * r * np.sin(frequency * x / r)])


def _dense_l(cable_length):
    r = cable_length / (9.5708 - 0.5)
    n = _L_PIECE_SAMPLES
    down = np.column_stack([np.full(n, -1.0), np.linspace(4.0, 0.0, n)])
    angle = np.linspace(np.pi, 1.5 * np.pi, n)
    corner = np.column_stack([np.cos(angle), np.sin(angle)])
    along = np.column_stack([np.linspace(0.0, 4.0, n), np.full(n, -1.0)])
    return _rotate(r * np.vstack([down, corner, along]), 10.0)


def dense_curve(name, cable_length=CABLE_LENGTH):
    """
    Return the dense planar curve of a benchmark shape.

    Parameters
    ----------
    name : str
        One of ``SHAPE_NAMES``: ``'I'``, ``'S'``, ``'U'``, ``'HSW'``, ``'QSW'``, ``'L'``.
    cable_length : float
        L (m), which scales the curves.

    Returns
    -------
    numpy.ndarray, shape (M, 2)

    """
    L = cable_length
    if name == 'I':
        x = np.linspace(0.0, 1.0, _DENSE_SAMPLES)
        return np.column_stack([x, np.zeros_like(x)])
    if name == 'S':
        return _rotate(_sine(1.2347, 0.05, 3, -0.15, 6, L), 60.0)
    if name == 'U':
        return _sine(0.7054, 0.05, 7, -0.256, 7, L)
    if name == 'HSW':
        return _sine(1.0704, 0.0, 3, 0.1, 3, L)
    if name == 'QSW':
        return _sine(1.0704, 0.0, 3, 0.2, 1.5, L)
    if name == 'L':
        return _dense_l(L)
    raise ValueError(f'unknown benchmark shape {name!r}; known: {", ".join(SHAPE_NAMES)}')


SHAPE_NAMES = ('I', 'S', 'U', 'HSW', 'QSW', 'L')


def resample_baseline(curve, num_points, segment_length, tolerance=RESAMPLE_TOLERANCE):
    """
    Resample a dense curve by the baseline's walk.

    Node 0 is the curve's first point; each next node is the first later sample whose
    straight-line distance to the previous node is within ``tolerance`` of ``segment_length``.

    Parameters
    ----------
    curve : array_like, shape (M, d)
        The dense curve.
    num_points : int
        N.
    segment_length : float
        l_s (m).
    tolerance : float
        How close (m) each segment must come to ``segment_length``.

    Returns
    -------
    numpy.ndarray, shape (num_points, d)

    Raises
    ------
    ValueError
        If the curve ends before ``num_points`` nodes are found.

    """
    curve = np.asarray(curve, dtype=float)
    index = 0
    nodes = [curve[0]]
    # The first hit is searched for in windows of samples ahead, twice as wide as the last
    # segment took: the same first hit as a search of the whole rest of the curve, at a
    # fraction of its cost (a million samples, N times).
    window = 1024
    while len(nodes) < num_points:
        offset = index + 1
        while True:
            rest = curve[offset:offset + window]
            distance = np.linalg.norm(rest - curve[index], axis=1)
            hits = np.flatnonzero(np.abs(distance - segment_length) <= tolerance)
            if hits.size or offset + window >= len(curve):
                break
            offset += window
            window *= 2
        if hits.size == 0:
            raise ValueError(
                f'the curve ends after {len(nodes)} of {num_points} nodes '
                f'(segment length {segment_length:.5f} m)')
        found = offset + int(hits[0])
        window = max(1024, 2 * (found - index))
        index = found
        nodes.append(curve[index])
    return np.array(nodes)


@functools.lru_cache(maxsize=64)
def _benchmark_shape(name, num_points, cable_length):
    segment_length = cable_length / (num_points - 1)
    shape = resample_baseline(dense_curve(name, cable_length), num_points, segment_length)
    shape.setflags(write=False)
    return shape


def benchmark_shape(name, num_points=20, placement='none', cable_length=CABLE_LENGTH):
    """
    Return a benchmark shape resampled to ``num_points`` nodes and placed as in a task.

    Parameters
    ----------
    name : str
        One of ``SHAPE_NAMES``.
    num_points : int
        N (at least 3).
    placement : {'none', 'start', 'target'}
        ``'start'`` mirrors the shape in y, ``'target'`` shifts it by +0.1 m in x.
    cable_length : float
        L (m).

    Returns
    -------
    numpy.ndarray, shape (num_points, 2)

    """
    if name not in SHAPE_NAMES:
        raise ValueError(f'unknown benchmark shape {name!r}; known: {", ".join(SHAPE_NAMES)}')
    if num_points < 3:
        raise ValueError(f'num_points must be at least 3, got {num_points}')
    shape = np.array(_benchmark_shape(name, int(num_points), float(cable_length)))
    if placement == 'start':
        shape[:, 1] = -shape[:, 1]
    elif placement == 'target':
        shape[:, 0] += TARGET_SHIFT_X
    elif placement != 'none':
        raise ValueError(f"placement must be 'none', 'start' or 'target', got {placement!r}")
    return shape


TASKS_3D = {'QSW->HSW tilted': ('QSW', 'HSW', 60.0)}
"""A 3D task: the target shape turned out of the start's plane about x (degrees)."""


def task_3d(name, num_points=20):
    """
    Return a 3D task's start and target shapes, each (num_points, 3).

    The start lies in z = 0 as in the planar task; the target is the planar target turned about
    the x axis through its first node, out of the start's plane.
    """
    start_name, target_name, tilt = TASKS_3D[name]
    start = np.column_stack([benchmark_shape(start_name, num_points, 'start'),
                             np.zeros(num_points)])
    flat = benchmark_shape(target_name, num_points, 'target')
    a = np.deg2rad(tilt)
    y = flat[:, 1] - flat[0, 1]
    target = np.column_stack([flat[:, 0], flat[0, 1] + np.cos(a) * y, np.sin(a) * y])
    return start, target


def task(name, num_points=20):
    """
    Return a benchmark task's start and target shapes.

    Parameters
    ----------
    name : str
        One of ``TASKS`` (``'QSW->HSW'``, ``'I->S'``, ``'U->QSW'``, ``'QSW->L'``).
    num_points : int
        N.

    Returns
    -------
    tuple of numpy.ndarray, each of shape (num_points, 2)
        ``(start, target)``.

    """
    if name not in TASKS:
        raise ValueError(f'unknown task {name!r}; known: {", ".join(TASKS)}')
    start_name, target_name = TASKS[name]
    return (benchmark_shape(start_name, num_points, 'start'),
            benchmark_shape(target_name, num_points, 'target'))


RANDOM_STARTS = ('QSW', 'U', 'I')
"""The benchmark starts the random tasks take in turn."""


def random_task(seed, num_points=20):
    """
    Return a held-out task: a benchmark start and a random smooth target of the same length.

    The target's curvature is a sum of three sine modes along the cable (amplitudes up to
    6 / L each, random phases), its nodes L / (N - 1) apart (the start's mean segment), turned
    by up to 30 degrees and placed with its centroid 0.1 m beyond the start's in x: an arch,
    an S or a hook, smooth, and different from every benchmark target.

    Parameters
    ----------
    seed : int
        Chooses the task (the start is ``RANDOM_STARTS[seed % 3]``).
    num_points : int
        N.

    Returns
    -------
    tuple of numpy.ndarray, each of shape (num_points, 2)
        ``(start, target)``.

    """
    rng = np.random.default_rng(seed)
    start = benchmark_shape(RANDOM_STARTS[seed % len(RANDOM_STARTS)], num_points, 'start')
    length = float(np.linalg.norm(np.diff(start, axis=0), axis=1).sum())
    s = np.linspace(0.0, 1.0, 4 * (num_points - 1) + 1)
    amplitude = rng.uniform(-6.0, 6.0, 3) / length
    phase = rng.uniform(0.0, 2.0 * np.pi, 3)
    curvature = sum(a * np.sin((k + 1) * np.pi * s + p)
                    for k, (a, p) in enumerate(zip(amplitude, phase)))
    ds = length / (len(s) - 1)
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (curvature[1:] + curvature[:-1]) * ds)])
    angle += rng.uniform(-np.pi / 6.0, np.pi / 6.0) - angle.mean()
    dense = np.concatenate([[[0.0, 0.0]], np.cumsum(
        ds * np.column_stack([np.cos(angle[1:]), np.sin(angle[1:])]), axis=0)])
    nodes = dense[::4]
    # Nodes of the same chord spacing as the start's: rescaled along the polyline.
    nodes *= (length / (num_points - 1)) / np.linalg.norm(np.diff(nodes, axis=0), axis=1).mean()
    target = nodes - nodes.mean(axis=0) + start.mean(axis=0) + [TARGET_SHIFT_X, 0.0]
    return start, target
