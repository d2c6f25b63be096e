"""Figures of planned shapes, in the colours of the paper's Figure 3 (no ROS)."""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)


def plot_plan(ax, trajectory, title='', executed=None, label='SCOPE', linestyle='-',
              ends=True, color='green'):
    """
    Draw a plan (T, N, 2): start red, target blue, intermediate shapes green.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    trajectory : numpy.ndarray, shape (T, N, 2)
        The planned shapes, start first.
    title : str
        The axes' title.
    executed : numpy.ndarray, shape (N, 2), optional
        A shape reached by execution, drawn dashed black.
    label : str
        Legend name of the intermediate shapes.
    linestyle : str
        Line style of the intermediate shapes (dashed for a second method).
    ends : bool
        Whether to draw the start and the target (once per axes).
    color : str
        Colour of the intermediate shapes.

    """
    for t, shape in enumerate(trajectory[1:-1]):
        ax.plot(shape[:, 0], shape[:, 1], color=color, linestyle=linestyle, linewidth=0.8,
                alpha=0.7, label=label if t == 0 else None)
    if ends:
        ax.plot(*trajectory[0].T, 'o-', color='red', markersize=2.5, linewidth=1.8,
                label='start')
        ax.plot(*trajectory[-1].T, 'o-', color='blue', markersize=2.5, linewidth=1.8,
                label='target')
    if executed is not None:
        ax.plot(*executed.T, '--', color='black', linewidth=1.2, label='executed (final)')
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.grid(True, linewidth=0.3)
    ax.set_title(title)
    ax.legend(fontsize=7, loc='best')


def save_plan_figure(path, trajectory, title='', executed=None):
    """Write a figure of one plan (T, N, 2) to ``path`` (PNG)."""
    fig, ax = plt.subplots(figsize=(8.0, 4.0), dpi=120)
    plot_plan(ax, trajectory, title, executed)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
