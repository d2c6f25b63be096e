"""
``scope_physical`` executed on MuJoCo (``benchmark --physical``; part of the paper comparison).

Each plan (the paper's four tasks and three random smooth targets, both guides) is executed
open loop on MuJoCo's cable, planar and frictionless, as a careful robot would run it: each
step's poses reached linearly in ``MOVE_TIME`` s, then held until the cable is at rest. Beside
what MuJoCo did: how the grippers move (reversals, largest step against the median), the
stretch and tension of the planned shapes, the least stability margin, and the plan's time,
cold and warm (a replan of the last 15 steps from step 5 of the plan, as the node's closed
loop replans), against the energy-based baseline's in the same run.
"""

import time

import numpy as np

from scope_ros import baseline
from scope_ros.core import motion, Planner, shapes
from scope_ros.core.poses import GripperPoses
from scope_ros.physical import PhysicalPlanner
from scope_ros.sim import execution, tasks
from scope_ros.tools.bench.timing import timed
from scope_ros.tools.report import ms, progress

RANDOM_SEEDS = (0, 1, 2)
"""The random smooth targets (:func:`scope_ros.sim.tasks.random_task`)."""

GUIDES = ('angle', 'linear')
"""scope_physical's reference guides."""

MOVE_TIME, SETTLE_TIME = 1.0, 3.0
"""Seconds per step's move on MuJoCo, and at most to settle after it."""

REPLAN_FROM = 5
"""The step a warm replan starts from."""


def cases(num_points):
    """Return (name, start, target) of the paper's tasks and the random targets."""
    out = [(name, *tasks.task(name, num_points)) for name in tasks.TASKS]
    return out + [(f'random {seed}', *tasks.random_task(seed, num_points))
                  for seed in RANDOM_SEEDS]


def _cold_and_warm(planner, start, target, num_steps, guide, repeats):
    """
    Time a cold plan and its warm replan from step REPLAN_FROM, alternately.

    The first pair warms up. Returns the last cold plan's result and both lists of times.
    """
    cold, warm = [], []
    length = float(shapes.length(start))
    for _ in range(repeats + 1):
        began = time.perf_counter()
        result = planner.plan(start, target, num_steps, guide)
        cold.append(time.perf_counter() - began)
        if not result.success:
            return result, cold[1:] or cold, []
        began = time.perf_counter()
        planner.plan(result.trajectory[REPLAN_FROM], target, num_steps - REPLAN_FROM, guide,
                     warm_start=result, cable_length=length)
        warm.append(time.perf_counter() - began)
    return result, cold[1:], warm[1:]


def run(num_points=20, num_steps=20, repeats=10, energy_repeats=2):
    """Plan, time and execute every case with both guides; return (rows, figure data)."""
    rows, plans = [], {}
    for name, start, target in cases(num_points):
        progress(f'{name}: energy-based baseline')
        _, energy_times, _ = timed(lambda: baseline.solve(start, target), energy_repeats)
        energy = float(np.median(energy_times))
        length = float(shapes.length(start))
        for guide in GUIDES:
            progress(f'{name}: scope_physical ({guide} guide), planned and run on MuJoCo')
            planner = PhysicalPlanner(Planner())
            result, cold, warm = _cold_and_warm(planner, start, target, num_steps, guide,
                                                repeats)
            row = {'task': name, 'guide': guide, 'status': result.status.value,
                   'reason': result.reason, 'warning': result.warning,
                   'energy_median_s': energy, 'cold_median_s': float(np.median(cold)),
                   'warm_median_s': float(np.median(warm)) if warm else float('nan')}
            row['speedup_vs_energy'] = energy / row['cold_median_s']
            row['warm_over_cold'] = row['warm_median_s'] / row['cold_median_s']
            if result.success:
                row.update(_executed(result, start, target, length))
                plans[(name, guide)] = (result.trajectory, row.pop('executed'))
            rows.append(row)
    return rows, plans


def _executed(result, start, target, length):
    """Return the MuJoCo execution's and the poses' measures of a successful plan."""
    run = execution.on_mujoco(result.trajectory, start, target, move_time=MOVE_TIME,
                              settle_time=SETTLE_TIME)
    left, right = motion.gripper_motions(result.trajectory)
    yaws = GripperPoses.of(result.trajectory).yaws
    turns = np.abs(np.degrees(np.diff(np.unwrap(yaws, axis=0), axis=0)))
    return {
        'executed_vs_planned_mean_m': run.planned_mean,
        'executed_vs_planned_max_m': run.planned_max,
        'worst_step': int(np.argmax(run.step_means)),
        'executed_final_mean_m': run.final_mean, 'predicted_final_mean_m': result.final_error,
        'position_reversals': f'{left.position_reversals},{right.position_reversals}',
        'yaw_reversals': f'{left.yaw_reversals},{right.yaw_reversals}',
        'step_ratio': max(left.step_ratio, right.step_ratio),
        'left_path_m': left.path_length, 'right_path_m': right.path_length,
        'last_turn_deg': float(turns[-1].max()), 'median_turn_deg': float(
            np.median(turns, axis=0).max()),
        'largest_stretch_m': motion.largest_stretch(result.trajectory, length),
        'max_tension_n': result.max_tension, 'min_stability_n_per_m': result.min_stability,
        'executed': run.executed,
    }


def markdown(rows):
    """Return the MuJoCo-executed table, with the issue's targets beside it."""
    lines = [
        '| task | guide | executed vs planned, mean / max (mm) | final vs target, MuJoCo / '
        'predicted (mm) | reversals, position (L,R) / yaw (L,R) | largest step / median '
        '| last step turn / median (deg) | largest stretch (mm) | max tension (N) '
        '| least margin (N/m) | cold / warm (ms) | x energy |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        timing = (f"{ms(r['cold_median_s'])} / {ms(r['warm_median_s'])} "
                  f"| {r['speedup_vs_energy']:.0f}")
        if 'executed_vs_planned_mean_m' not in r:
            lines.append(f"| {r['task']} | {r['guide']} | refused: {r['reason']} "
                         f'| | | | | | | | {timing} |')
            continue
        lines.append(
            f"| {r['task']} | {r['guide']} "
            f"| {1e3 * r['executed_vs_planned_mean_m']:.2f} / "
            f"{1e3 * r['executed_vs_planned_max_m']:.2f} "
            f"| {1e3 * r['executed_final_mean_m']:.2f} / {1e3 * r['predicted_final_mean_m']:.2f} "
            f"| {r['position_reversals']} / {r['yaw_reversals']} | {r['step_ratio']:.1f} "
            f"| {r['last_turn_deg']:.1f} / {r['median_turn_deg']:.1f} "
            f"| {1e3 * r['largest_stretch_m']:+.2f} | {r['max_tension_n']:.1f} "
            f"| {r['min_stability_n_per_m']:.2f} | {timing} |")
    return '\n'.join(lines) + '\n'


def figure(path, name, plans):
    """
    Write one task's figure: planned and executed shapes, and the gripper paths.

    Per guide, the planned shapes (green) with what MuJoCo did (dashed black), and the
    grippers' paths, their yaw drawn at every step.
    """
    from scope_ros.tools import figures
    guides = [guide for guide in GUIDES if (name, guide) in plans]
    fig, axes = figures.plt.subplots(len(guides), 2, figsize=(14.0, 4.2 * len(guides)),
                                     dpi=100, squeeze=False)
    for row, guide in zip(axes, guides):
        planned, executed = plans[(name, guide)]
        figures.plot_plan(row[0], executed, label='MuJoCo', linestyle='--', ends=False,
                          color='black')
        figures.plot_plan(row[0], planned, label='planned',
                          title=f'{name}, {guide} guide: planned and executed on MuJoCo')
        held = GripperPoses.of(planned)
        positions, yaws = held.positions, held.yaws
        arrow = 0.03 * float(shapes.length(planned[0]))
        for j, (label, colour) in enumerate((('left gripper', 'tab:red'),
                                            ('right gripper', 'tab:blue'))):
            held = positions[:, j]
            row[1].plot(*held.T, 'o-', color=colour, markersize=2.5, linewidth=1.0,
                        label=label)
            row[1].quiver(held[:, 0], held[:, 1], np.cos(yaws[:, j]), np.sin(yaws[:, j]),
                          color=colour, angles='xy', scale_units='xy', scale=1.0 / arrow,
                          width=0.003)
        row[1].set_aspect('equal')
        row[1].grid(True, linewidth=0.3)
        row[1].set_title(f'{name}, {guide} guide: gripper paths (arrows: yaw at each step)')
        row[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    figures.plt.close(fig)
