"""
The paper's comparison (``benchmark``; ``make benchmark``): every method on the paper's tasks.

Runs SCOPE (both guides), its inextensible refinement, scope_physical and the energy-based
baseline on the paper's four tasks, side by side in one process, and writes a table in the
paper's layout with the paper's numbers beside ours, per task a figure like the paper's
Figure 3, the plans executed open loop on MuJoCo's cable and open and closed loop on the
elastic rod. SCOPE is timed three
ways: as this package plans (exact shortcuts, then the certified paths), the compiled cvxpy
problem, and the plain way a user would write it (a cvxpy problem built anew for each call).
Timing covers the planning call only, after a warm-up call, with time.perf_counter.
"""

import numpy as np

from scope_ros import baseline
from scope_ros.core import guides, Planner, segment_length_bound, shapes
from scope_ros.core.request import prepare
from scope_ros.physical import PhysicalPlanner
from scope_ros.planning.methods import Methods
from scope_ros.planning.parameters import DEFAULTS
from scope_ros.planning.settings import Settings
from scope_ros.planning.simulation import Robot, Simulation
from scope_ros.planning.worker import Job
from scope_ros.sim import execution, tasks
from scope_ros.sim.cable_model import ElasticRod
from scope_ros.tools.bench.timing import timed
from scope_ros.tools.cvxpy_models import CompiledPlanner, plain_scope
from scope_ros.tools.report import ms, progress

PAPER = {
    # task: (SCOPE time s, SCOPE max error cm, energy time s, energy max error cm), Table 1.
    'QSW->HSW': (2.4, 0.7, 22.73, 0.7),
    'I->S': (1.52, 5.2, 59.13, 0.7),
    'U->QSW': (1.4, 1.6, 31.91, 0.8),
    'QSW->L': (3.01, 2.8, 187.52, 0.7),
}
"""The paper's Table 1 (MATLAB R2024a, CVX + SDPT3 and fmincon, i7-9700K)."""

ROD_SUBDIVISIONS = 3
"""Links per cable segment of MuJoCo's cable that executes every plan, of the elastic rod of
the closed loop, and of scope_physical's rod."""

MOVE_TIME, SETTLE_TIME = 1.0, 3.0
"""Seconds per step's move on MuJoCo, and at most to settle after it."""


def _scope_rows(name, start, target, num_steps, repeats, w_smooth, w_guide, compiled=True):
    """Measure SCOPE and its refinement, both guides, on one task; return (rows, plans)."""
    cable_length = float(shapes.length(start))
    l0 = segment_length_bound(start, target, cable_length)
    rows, plans = [], {}
    weights = {'w_smooth': w_smooth, 'w_guide': w_guide}
    plain_repeats = repeats if compiled else max(repeats // 5, 1)
    for guide_name in ('linear', 'angle'):
        guide = guides.GUIDES[guide_name](start, target, num_steps)
        planner = Planner()
        progress(f'{name}: SCOPE, {guide_name} guide')
        first, times, result = timed(
            lambda: planner.plan(start, target, num_steps, guide, **weights), repeats)
        extra = {'solve_path': result.solve_path}
        if compiled:
            reference = CompiledPlanner()
            c_first, c_times, c_result = timed(lambda: reference.plan(
                start, target, num_steps, guide, **weights), repeats)
            if not c_result.success:
                raise RuntimeError(f'{name}: the compiled cvxpy solve failed: {c_result.reason}')
            extra.update({
                'compiled_first_s': c_first, 'compiled_median_s': float(np.median(c_times)),
                'speedup_vs_compiled': float(np.median(c_times) / np.median(times)),
                'diff_vs_compiled_m': float(np.abs(result.trajectory
                                                   - c_result.trajectory).max())})
        progress(f'{name}: SCOPE, {guide_name} guide, plain cvxpy (rebuilt per call)')
        _, p_times, plain = timed(lambda: plain_scope(
            start, target, guide, num_steps, w_smooth, w_guide, l0), plain_repeats)
        if not result.success or plain is None:
            raise RuntimeError(f'{name}: a SCOPE solve failed ({result.reason}, '
                               f'plain {plain is not None})')
        extra.update({'plain_median_s': float(np.median(p_times)),
                      'speedup_vs_plain': float(np.median(p_times) / np.median(times)),
                      'diff_vs_plain_m': float(np.abs(result.trajectory - plain).max())})
        plans[f'scope_{guide_name}'] = result.trajectory
        progress(f'{name}: SCOPE inextensible, {guide_name} guide')
        refiner = Planner()
        i_first, i_times, refined = timed(lambda: refiner.plan_inextensible(
            start, target, num_steps, guide, **weights), repeats)
        if not refined.success:
            raise RuntimeError(f'{name}: the inextensible refinement failed: {refined.reason}')
        plans[f'inextensible_{guide_name}'] = refined.trajectory
        rows.append(_row(name, f'SCOPE ({guide_name} guide)', first, times, result.trajectory,
                         target, cable_length, extra=extra, start=start))
        plans[f'scope_{guide_name}_executed'] = rows[-1].pop('executed')
        rows.append(_row(name, f'SCOPE inextensible ({guide_name} guide)', i_first, i_times,
                         refined.trajectory, target, cable_length, start=start,
                         extra={'solve_path': refined.solve_path}))
        rows[-1].pop('executed')
    return rows, plans


def run_task(name, num_points, num_steps, repeats, w_smooth=1.0, w_guide=0.1):
    """Measure every method on one task; return (rows, trajectories for the figure)."""
    start, target = tasks.task(name, num_points)
    cable_length = float(shapes.length(start))
    rows, plans = _scope_rows(name, start, target, num_steps, repeats, w_smooth, w_guide)
    progress(f'{name}: scope_physical')
    physical = PhysicalPlanner(Planner(), subdivisions=ROD_SUBDIVISIONS)
    f_first, f_times, f_result = timed(lambda: physical.plan(
        start, target, num_steps, 'angle', w_smooth, w_guide), repeats)
    if not f_result.success:
        raise RuntimeError(f'{name}: scope_physical failed: {f_result.reason}')
    plans['physical'] = f_result.trajectory
    rows.append(_row(name, 'scope_physical (angle guide)', f_first, f_times,
                     f_result.trajectory, target, cable_length, start=start,
                     extra={'solve_path': f_result.solve_path,
                            'predicted_final_error_m': f_result.final_error}))
    plans['physical_executed'] = rows[-1].pop('executed')
    progress(f'{name}: energy-based baseline')
    e_first, e_times, e_result = timed(lambda: baseline.solve(start, target),
                                       max(repeats // 5, 1))
    e_trajectory = e_result.trajectory(num_steps)
    plans['energy'] = e_trajectory
    row = _row(name, 'energy-based', e_first, e_times, e_trajectory, target, cable_length,
               extra={'solve_path': e_result.status.value, 'iterations': e_result.iterations},
               start=start)
    row.pop('executed')
    row['max_length_error_m'] = e_result.max_length_error     # over every shape it visited
    mean, worst = e_result.final_error
    row['final_error_mean_m'], row['final_error_max_m'] = mean, worst
    rows.append(row)
    for r in rows[:-1]:
        r['speedup_vs_energy'] = float(np.median(e_times) / r['median_s'])
    row['speedup_vs_energy'] = 1.0
    return rows, plans


CLOSED_LOOP_STEP, CLOSED_LOOP_SUBSTEPS = 0.5, 5
"""Seconds per step of the closed loop on the elastic rod, and the rod's quasi-static increments
(its tracker's frames) per step."""


def closed_loop_rows(name, num_points, num_steps):
    """
    Run SCOPE and scope_physical open and closed loop on the elastic rod; return 4 rows.

    Closed loop is the planner's own (ClosedLoop, offline on a simulated clock) with
    ``replan_rate`` one per step and ``servo`` off: while a plan streams, the steps that remain
    are planned again from the rod's shape.
    """
    start, target = tasks.task(name, num_points)
    rows = []
    for label, method, guide in (('SCOPE (linear guide)', 'scope', 'linear'),
                                 ('scope_physical (angle guide)', 'scope_physical', 'angle')):
        progress(f'{name}: {label} on the elastic rod, open and closed loop')
        values = {**DEFAULTS, 'method': method, 'guide': guide, 'num_points': num_points,
                  'num_steps': num_steps, 'rod_subdivisions': ROD_SUBDIVISIONS,
                  'step_duration': CLOSED_LOOP_STEP, 'replan_rate': 1.0 / CLOSED_LOOP_STEP,
                  'servo': False, 'max_shape_age': 0.0}
        settings = Settings.from_values(values)
        first = Methods().solve(Job(0, prepare(start, target, num_points, 1.0), settings, ''))
        if not first.success:
            raise RuntimeError(f'{name}: {label} failed: {first.reason}')
        opened = execution.on_rod(first.trajectory, target, subdivisions=ROD_SUBDIVISIONS,
                                  start=start)
        robot = Robot(ElasticRod(start, subdivisions=ROD_SUBDIVISIONS), CLOSED_LOOP_STEP)
        closed = Simulation(robot, settings, CLOSED_LOOP_SUBSTEPS / CLOSED_LOOP_STEP).run(target)
        if closed.outcome is None:
            raise RuntimeError(f'{name}: {label} closed loop: {closed.refusal.message}')
        final = shapes.shape_error(robot.cable.shape, target)
        latencies = np.array(closed.solve_times[1:]) if closed.replans else np.array([np.nan])
        rows += [{'task': name, 'method': label, 'loop': 'open',
                  'final_mean_m': opened.final_mean, 'final_max_m': opened.final_max,
                  'replans': 0, 'latency_median_s': float('nan'),
                  'latency_max_s': float('nan')},
                 {'task': name, 'method': label, 'loop': 'closed',
                  'final_mean_m': final.mean, 'final_max_m': final.worst,
                  'replans': closed.replans,
                  'latency_median_s': float(np.median(latencies)),
                  'latency_max_s': float(np.max(latencies))}]
    return rows


def closed_loop_markdown(rows):
    """Return the open/closed-loop results as Markdown."""
    lines = ['| start -> target | method | loop | final error mean / max (mm) | replans '
             '| replan latency median / max (ms) |', '|---|---|---|---|---|---|']
    for r in rows:
        latency = ('-' if r['loop'] == 'open' else
                   f"{1e3 * r['latency_median_s']:.2f} / {1e3 * r['latency_max_s']:.2f}")
        lines.append(f"| {r['task']} | {r['method']} | {r['loop']} | "
                     f"{1e3 * r['final_mean_m']:.2f} / "
                     f"{1e3 * r['final_max_m']:.2f} | {r['replans']} | {latency} |")
    return '\n'.join(lines) + '\n'


def run_task_3d(name, num_points, num_steps, repeats, w_smooth=1.0, w_guide=0.1):
    """Measure SCOPE and its inextensible refinement on a 3D task (the baseline is planar)."""
    start, target = tasks.task_3d(name, num_points)
    progress(f'{name} (3D)')
    return _scope_rows(name, start, target, num_steps, repeats, w_smooth, w_guide,
                       compiled=False)[0]


def _row(task, method, first, times, trajectory, target, cable_length, extra=(), start=None):
    mean, worst = shapes.shape_error(trajectory[-1], target)
    nan = float('nan')
    executed = (execution.on_mujoco(trajectory, start, target, subdivisions=ROD_SUBDIVISIONS,
                                    move_time=MOVE_TIME, settle_time=SETTLE_TIME)
                if trajectory.shape[-1] == 2 else                 # MuJoCo's cable is planar
                execution.Execution(None, nan, nan, None, nan, nan))
    paper = PAPER.get(task)
    paper_time = paper_error = ''
    if paper:
        if method.startswith('SCOPE ('):
            paper_time, paper_error = paper[0], paper[1]
        elif method == 'energy-based':
            paper_time, paper_error = paper[2], paper[3]
    row = {
        'task': task, 'method': method, 'N': trajectory.shape[1], 'T': trajectory.shape[0],
        'first_call_s': first, 'median_s': float(np.median(times)),
        'min_s': float(np.min(times)), 'max_s': float(np.max(times)), 'repeats': len(times),
        'max_length_error_m': float(shapes.length_error(trajectory, cable_length).max()),
        'final_error_mean_m': mean, 'final_error_max_m': worst,
        'smoothness': shapes.smoothness(trajectory),
        'paper_time_s': paper_time, 'paper_max_error_cm': paper_error,
        'executed_vs_planned_mean_m': executed.planned_mean,
        'executed_vs_planned_max_m': executed.planned_max,
        'executed_final_mean_m': executed.final_mean,
        'executed_final_max_m': executed.final_max,
        'executed': executed.executed,
    }
    row.update(dict(extra))
    return row


def markdown(rows):
    """Return the results as Markdown: the paper's layout, then the speed comparison."""
    lines = [
        '| start -> target | method | first call (ms) | warm median (ms) [min-max] '
        '| max length error (cm) | final error mean / max (mm) | smoothness S '
        '| paper: time (s) | paper: max error (cm) |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append(
            f"| {r['task']} | {r['method']} | {ms(r['first_call_s'])} "
            f"| {ms(r['median_s'])} [{ms(r['min_s'])}-{ms(r['max_s'])}] "
            f"| {100 * r['max_length_error_m']:.2f} "
            f"| {1e3 * r['final_error_mean_m']:.2f} / {1e3 * r['final_error_max_m']:.2f} "
            f"| {r['smoothness']:.4f} | {r['paper_time_s']} | {r['paper_max_error_cm']} |")
    lines += [
        '', "Executability: each plan's gripper poses executed open loop on MuJoCo's cable "
        "(cable_model: mujoco; planar, frictionless, inextensible, the baseline's bending "
        f'stiffness; each step reached in {MOVE_TIME:g} s, then settled), node distances in '
        'mm:', '',
        '| start -> target | method | executed vs planned: mean / max '
        '| executed final vs target: mean / max |', '|---|---|---|---|']
    for r in rows:
        if not np.isfinite(r['executed_vs_planned_mean_m']):
            continue                                # 3D: MuJoCo's cable here is planar
        lines.append(
            f"| {r['task']} | {r['method']} "
            f"| {1e3 * r['executed_vs_planned_mean_m']:.1f} / "
            f"{1e3 * r['executed_vs_planned_max_m']:.1f} "
            f"| {1e3 * r['executed_final_mean_m']:.1f} / {1e3 * r['executed_final_max_m']:.1f} |")
    lines += [
        '', 'scope_physical beside SCOPE and the baseline, same run (executed on MuJoCo at '
        f'{ROD_SUBDIVISIONS} links per segment):', '',
        '| start -> target | method | plan, warm median (ms) | x faster than energy '
        '| executed vs planned, mean (mm) | executed final vs target, mean (mm) |',
        '|---|---|---|---|---|---|']
    for r in rows:
        if r['method'] not in ('scope_physical (angle guide)', 'SCOPE inextensible (angle '
                               'guide)', 'energy-based') or r['task'] not in PAPER:
            continue
        lines.append(
            f"| {r['task']} | {r['method']} | {ms(r['median_s'])} "
            f"| {r['speedup_vs_energy']:.0f} | {1e3 * r['executed_vs_planned_mean_m']:.2f} "
            f"| {1e3 * r['executed_final_mean_m']:.2f} |")
    lines += [
        '', 'SCOPE speed, side by side in the same run (warm medians):', '',
        '| start -> target | guide | solve path | ours (ms) | compiled cvxpy (ms) '
        '| plain cvxpy (ms) | x plain | x compiled | x energy | max diff vs plain (m) |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        if not r['method'].startswith('SCOPE (') or 'compiled_median_s' not in r:
            continue
        guide = r['method'].split('(')[1].split()[0]
        lines.append(
            f"| {r['task']} | {guide} | {r['solve_path']} | {ms(r['median_s'])} "
            f"| {ms(r['compiled_median_s'])} | {ms(r['plain_median_s'])} "
            f"| {r['speedup_vs_plain']:.0f} | {r['speedup_vs_compiled']:.0f} "
            f"| {r['speedup_vs_energy']:.0f} | {r['diff_vs_plain_m']:.1e} |")
    return '\n'.join(lines) + '\n'


def task_figure(path, name, plans):
    """
    Write a figure like the paper's Figure 3, and the shapes the rod took.

    Left: SCOPE (linear guide) solid green, the baseline dashed. Middle: SCOPE (angle guide)
    planned, green, and what MuJoCo's cable did under its poses, dashed black. Right:
    scope_physical planned, green, and executed on MuJoCo, dashed black.
    """
    from scope_ros.tools import figures
    fig, axes = figures.plt.subplots(1, 3, figsize=(17.0, 4.5), dpi=110)
    figures.plot_plan(axes[0], plans['energy'], label='energy-based', linestyle='--',
                      ends=False)
    figures.plot_plan(axes[0], plans['scope_linear'],
                      title=f'{name}: SCOPE (linear guide) and energy-based')
    for ax, key, title in ((axes[1], 'scope_angle', 'SCOPE (angle guide)'),
                           (axes[2], 'physical', 'scope_physical')):
        figures.plot_plan(ax, plans[f'{key}_executed'], label='executed on MuJoCo',
                          linestyle='--', ends=False, color='black')
        figures.plot_plan(ax, plans[key], title=f'{name}: {title}, planned and executed',
                          label=f'{title}, planned')
    fig.tight_layout()
    fig.savefig(path)
    figures.plt.close(fig)
