"""
The paper's comparison, measured here (``ros2 run scope_ros benchmark``; ``make benchmark``).

Runs SCOPE (both guides) and the energy-based baseline on the paper's four tasks, side by side
in one process, and writes a table in the paper's layout with the paper's numbers beside ours
(CSV and Markdown), and per task a figure like the paper's Figure 3. SCOPE is timed three ways:
as this package plans (exact shortcuts, then the compiled problem), the compiled cvxpy problem
alone, and the plain way a user would write it (a cvxpy problem built anew for each call).
``--scaling`` measures time and peak memory per plan over N x T. Timing covers the planning
call only, after a warm-up call, with a monotonic clock (time.perf_counter).
"""

import argparse
import csv
import json
import os
import platform
import resource
import subprocess
import sys
import time
import warnings

import clarabel
import cvxpy as cp
import numpy as np

from scope_ros import baseline
from scope_ros.core import guides, Planner, segment_length_bound, shapes
from scope_ros.core.solvers.conic import CLARABEL_SETTINGS
from scope_ros.physical import PhysicalPlanner
from scope_ros.ros.blas import limit_blas_threads
from scope_ros.sim import execution, tasks
from scope_ros.tools.compiled import CompiledPlanner

PAPER = {
    # task: (SCOPE time s, SCOPE max error cm, energy time s, energy max error cm), Table 1.
    'QSW->HSW': (2.4, 0.7, 22.73, 0.7),
    'I->S': (1.52, 5.2, 59.13, 0.7),
    'U->QSW': (1.4, 1.6, 31.91, 0.8),
    'QSW->L': (3.01, 2.8, 187.52, 0.7),
}
"""The paper's Table 1 (MATLAB R2024a, CVX + SDPT3 and fmincon, i7-9700K)."""

ROD_SUBDIVISIONS = 3
"""Links per cable segment of the elastic rod that executes every plan (and scope_physical's)."""

SCALING_N = (20, 50, 100, 200)
SCALING_T = (20, 50, 100)


def plain_scope(start, target, guide, num_steps, w_smooth, w_guide, segment_length):
    """
    Solve SCOPE the plain way: build the cvxpy problem for this call, solve it with Clarabel.

    Parameters
    ----------
    start : numpy.ndarray, shape (N, d)
        The hard first shape.
    target : numpy.ndarray, shape (N, d)
        The hard last shape.
    guide : numpy.ndarray, shape (T, N, d)
        The guide trajectory.
    num_steps : int
        T.
    w_smooth : float
        w1.
    w_guide : float
        w2.
    segment_length : float
        l0.

    Returns
    -------
    numpy.ndarray, shape (T, N, d), or None if the status is not optimal

    """
    T = num_steps
    p = [cp.Variable(start.shape) for _ in range(T)]
    constraints = [p[0] == start, p[-1] == target]
    # The cones of the fixed start and target are checks on data, not constraints; written as
    # constraints they leave no strictly feasible point when a segment is exactly l0 long.
    constraints += [cp.norm(p[t][1:] - p[t][:-1], 2, axis=1) <= segment_length
                    for t in range(1, T - 1)]
    smooth = sum(cp.sum_squares(p[t + 1] - p[t]) for t in range(T - 1))
    guided = sum(cp.sum_squares(p[t][1:-1] - guide[t][1:-1]) for t in range(1, T - 1))
    problem = cp.Problem(cp.Minimize(w_smooth * smooth + w_guide * guided), constraints)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        problem.solve(solver=cp.CLARABEL, **CLARABEL_SETTINGS)
    if problem.status != cp.OPTIMAL:
        return None
    return np.array([v.value for v in p])


def timed(call, repeats):
    """Return (first call's time, times of ``repeats`` further calls, last result)."""
    began = time.perf_counter()
    result = call()
    first = time.perf_counter() - began
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - began)
    return first, np.array(times), result


def progress(message):
    """Print a progress line to stderr."""
    print(f'[benchmark] {message}', file=sys.stderr, flush=True)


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


def closed_loop_rows(name, num_points, num_steps):
    """Run SCOPE and scope_physical open and closed loop on the elastic rod; return 4 rows."""
    start, target = tasks.task(name, num_points)
    planner = Planner()
    physical = PhysicalPlanner(planner, subdivisions=ROD_SUBDIVISIONS)
    rows = []
    for method in ('SCOPE (linear guide)', 'scope_physical (angle guide)'):
        last = []

        def plan(a, b, steps, method=method, last=last):
            if method.startswith('SCOPE'):
                result = planner.plan(a, b, steps, guide='linear')
            else:      # replans start from the last plan, as the node's closed loop does
                result = physical.plan(a, b, steps, cable_length=float(shapes.length(start)),
                                       warm_start=last[-1] if last else None)
            if not result.success:
                raise RuntimeError(f'{name}: a {method} replan failed: {result.reason}')
            last.append(result)
            return result.trajectory

        progress(f'{name}: {method} on the elastic rod, open and closed loop')
        opened = execution.execute(plan(start, target, num_steps), target,
                                   subdivisions=ROD_SUBDIVISIONS, start=start)
        last.clear()
        closed = execution.closed_loop(plan, start, target, num_steps,
                                       subdivisions=ROD_SUBDIVISIONS)
        rows += [{'task': name, 'method': method, 'loop': 'open',
                  'final_mean_m': opened.final_mean, 'final_max_m': opened.final_max,
                  'replans': 0, 'latency_median_s': float('nan'),
                  'latency_max_s': float('nan')},
                 {'task': name, 'method': method, 'loop': 'closed',
                  'final_mean_m': closed.final_mean, 'final_max_m': closed.final_max,
                  'replans': len(closed.latencies),
                  'latency_median_s': float(np.median(closed.latencies)),
                  'latency_max_s': float(np.max(closed.latencies))}]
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
    executed = (execution.execute(trajectory, target, subdivisions=ROD_SUBDIVISIONS,
                                  start=start)
                if trajectory.shape[-1] == 2 else
                execution.Execution(None, nan, nan, nan, nan))   # the rod is planar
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


def _ms(seconds):
    return f'{1e3 * seconds:.3g}'


def markdown(rows, machine):
    """Return the results as Markdown: the paper's layout, then the speed comparison."""
    lines = [
        f'Measured on {machine}.', '',
        '| start -> target | method | first call (ms) | warm median (ms) [min-max] '
        '| max length error (cm) | final error mean / max (mm) | smoothness S '
        '| paper: time (s) | paper: max error (cm) |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append(
            f"| {r['task']} | {r['method']} | {_ms(r['first_call_s'])} "
            f"| {_ms(r['median_s'])} [{_ms(r['min_s'])}-{_ms(r['max_s'])}] "
            f"| {100 * r['max_length_error_m']:.2f} "
            f"| {1e3 * r['final_error_mean_m']:.2f} / {1e3 * r['final_error_max_m']:.2f} "
            f"| {r['smoothness']:.4f} | {r['paper_time_s']} | {r['paper_max_error_cm']} |")
    lines += [
        '', "Executability: each plan's gripper poses executed open loop on the elastic rod "
        "(cable_model: elastic_rod, the baseline's stiffnesses), node distances in mm:", '',
        '| start -> target | method | executed vs planned: mean / max '
        '| executed final vs target: mean / max |', '|---|---|---|---|']
    for r in rows:
        if not np.isfinite(r['executed_vs_planned_mean_m']):
            continue                                # 3D: the elastic rod is planar
        lines.append(
            f"| {r['task']} | {r['method']} "
            f"| {1e3 * r['executed_vs_planned_mean_m']:.1f} / "
            f"{1e3 * r['executed_vs_planned_max_m']:.1f} "
            f"| {1e3 * r['executed_final_mean_m']:.1f} / {1e3 * r['executed_final_max_m']:.1f} |")
    lines += [
        '', 'scope_physical beside SCOPE and the baseline, same run (executed on the rod at '
        f'{ROD_SUBDIVISIONS} links per segment):', '',
        '| start -> target | method | plan, warm median (ms) | x faster than energy '
        '| executed vs planned, mean (mm) | executed final vs target, mean (mm) |',
        '|---|---|---|---|---|---|']
    for r in rows:
        if r['method'] not in ('scope_physical (angle guide)', 'SCOPE inextensible (angle '
                               'guide)', 'energy-based') or r['task'] not in PAPER:
            continue
        lines.append(
            f"| {r['task']} | {r['method']} | {_ms(r['median_s'])} "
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
            f"| {r['task']} | {guide} | {r['solve_path']} | {_ms(r['median_s'])} "
            f"| {_ms(r['compiled_median_s'])} | {_ms(r['plain_median_s'])} "
            f"| {r['speedup_vs_plain']:.0f} | {r['speedup_vs_compiled']:.0f} "
            f"| {r['speedup_vs_energy']:.0f} | {r['diff_vs_plain_m']:.1e} |")
    return '\n'.join(lines) + '\n'


def write_csv(path, rows):
    """Write rows (dicts) as CSV with the union of their keys as columns."""
    columns = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def task_figure(path, name, plans):
    """
    Write a figure like the paper's Figure 3, and the shapes the rod took.

    Left: SCOPE (linear guide) solid green, the baseline dashed. Middle: SCOPE (angle guide)
    planned, green, and what the elastic rod did under its poses, dashed black. Right:
    scope_physical planned, green, and executed on the rod, dashed black.
    """
    from scope_ros.tools import figures
    fig, axes = figures.plt.subplots(1, 3, figsize=(17.0, 4.5), dpi=110)
    figures.plot_plan(axes[0], plans['energy'], label='energy-based', linestyle='--',
                      ends=False)
    figures.plot_plan(axes[0], plans['scope_linear'],
                      title=f'{name}: SCOPE (linear guide) and energy-based')
    for ax, key, title in ((axes[1], 'scope_angle', 'SCOPE (angle guide)'),
                           (axes[2], 'physical', 'scope_physical')):
        figures.plot_plan(ax, plans[f'{key}_executed'], label='executed on the rod',
                          linestyle='--', ends=False, color='black')
        figures.plot_plan(ax, plans[key], title=f'{name}: {title}, planned and executed',
                          label=f'{title}, planned')
    fig.tight_layout()
    fig.savefig(path)
    figures.plt.close(fig)


def machine_description():
    """Return a one-line description of this machine and its solver stack."""
    cpu = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            cpu = next(line.split(':', 1)[1].strip() for line in stream
                       if line.startswith('model name'))
    except (OSError, StopIteration):
        pass
    return (f'{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, '
            f'cvxpy {cp.__version__}, Clarabel {clarabel.__version__}, numpy {np.__version__}')


def scaling_point(num_points, num_steps, path):
    """Measure one (N, T) in this process: times and peak memory of a plan; return a dict."""
    start = tasks.benchmark_shape('QSW', num_points, 'start')
    target = tasks.benchmark_shape('HSW', num_points, 'target')
    guide = guides.angle(start, target, num_steps)
    before = _reset_peak_memory()
    if path == 'full':
        planner, options = CompiledPlanner(), {}
    else:
        planner, options = Planner(), {'path': path}
    first, times, result = timed(
        lambda: planner.plan(start, target, num_steps, guide=guide, **options), 3)
    return {'N': num_points, 'T': num_steps, 'path': path, 'status': result.status.value,
            'solve_path': result.solve_path, 'first_call_s': first,
            'median_s': float(np.median(times)),
            'peak_memory_mb': (_memory_kb('VmHWM') - before) / 1024.0}


def _memory_kb(field):
    """Return a /proc/self/status memory figure (kB): VmRSS now, or VmHWM, the peak."""
    with open('/proc/self/status', encoding='utf-8') as stream:
        for line in stream:
            if line.startswith(field + ':'):
                return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _reset_peak_memory():
    """Reset the peak (VmHWM) to the current RSS, so the peak measures what follows; return RSS."""
    try:
        with open('/proc/self/clear_refs', 'w', encoding='utf-8') as stream:
            stream.write('5')       # Linux: reset the resident-set high-water mark
    except OSError:
        pass
    return _memory_kb('VmRSS')


def run_scaling(output_dir, paths=('auto', 'conic', 'full'), timeout=900):
    """Measure every (N, T) of the grid, each in a fresh process; write CSV and a plot."""
    rows = []
    for path in paths:
        for n in SCALING_N:
            for t in SCALING_T:
                progress(f'scaling: N={n} T={t} path={path}')
                command = [sys.executable, '-m', 'scope_ros.tools.benchmark', '--scaling-point',
                           str(n), str(t), path]
                try:
                    done = subprocess.run(command, capture_output=True, text=True,
                                          timeout=timeout)
                    error = done.stderr.strip().splitlines()[-1:] if done.returncode else None
                except subprocess.TimeoutExpired:
                    done, error = None, [f'timed out after {timeout} s']
                if error is None:
                    rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
                    continue
                # A failed point is a result too (cvxpy's DPP tensor outgrows memory).
                rows.append({'N': n, 'T': t, 'path': path, 'status': f'failed: {error[0]}',
                             'solve_path': '', 'first_call_s': float('nan'),
                             'median_s': float('nan'), 'peak_memory_mb': float('nan')})
    write_csv(os.path.join(output_dir, 'scaling.csv'), rows)
    from scope_ros.tools import figures
    fig, axes = figures.plt.subplots(1, 2, figsize=(11.0, 4.2), dpi=110)
    for path, marker in zip(paths, ('o', 's', '^')):
        for t in SCALING_T:
            sel = [r for r in rows if r['path'] == path and r['T'] == t
                   and np.isfinite(r['median_s'])]
            n = [r['N'] for r in sel]
            axes[0].loglog(n, [r['median_s'] for r in sel], marker=marker,
                           label=f'{path}, T={t}')
            axes[1].loglog(n, [max(r['peak_memory_mb'], 0.1) for r in sel], marker=marker,
                           label=f'{path}, T={t}')
    axes[0].set(xlabel='N (nodes)', ylabel='warm plan time (s)', title='time per plan')
    axes[1].set(xlabel='N (nodes)', ylabel='peak memory added (MB)', title='memory per plan')
    for ax in axes:
        ax.grid(True, which='both', linewidth=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(output_dir, 'scaling.png'))
    figures.plt.close(fig)
    return rows


def scaling_markdown(rows):
    """Return the scaling results as a Markdown table."""
    lines = ['| path asked | N | T | answered by | status | first call (ms) '
             '| warm median (ms) | peak memory (MB) |', '|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['path']} | {r['N']} | {r['T']} | {r['solve_path']} "
                     f"| {r['status']} | {_ms(r['first_call_s'])} | {_ms(r['median_s'])} "
                     f"| {r['peak_memory_mb']:.0f} |")
    return '\n'.join(lines) + '\n'


def parse_args(argv):
    """Parse the benchmark's command line."""
    parser = argparse.ArgumentParser(prog='benchmark', description=__doc__.split('\n')[1])
    parser.add_argument('--num-points', '-N', type=int, default=20, help='N (default 20)')
    parser.add_argument('--num-steps', '-T', type=int, default=20, help='T (default 20)')
    parser.add_argument('--repeats', type=int, default=20,
                        help='timed repeats after the warm-up call (default 20; the energy '
                        'baseline runs a fifth as many, at least one)')
    parser.add_argument('--tasks', nargs='+', default=list(tasks.TASKS),
                        choices=list(tasks.TASKS), help='tasks (default: all four)')
    parser.add_argument('--output-dir', default='output/benchmark',
                        help='where CSV, Markdown and figures go (default output/benchmark)')
    parser.add_argument('--no-3d', action='store_true',
                        help='skip the 3D task (the target turned out of the plane)')
    parser.add_argument('--scaling', action='store_true',
                        help='also measure N in {20,50,100,200} x T in {20,50,100}')
    parser.add_argument('--scaling-only', action='store_true',
                        help='measure only the scaling grid (implies --scaling)')
    parser.add_argument('--ros-latency', action='store_true',
                        help='measure only the ROS latency: the installed planner in its own '
                        'process, 100 sequential targets over DDS, and one N = T = 500 plan')
    parser.add_argument('--active-cones', action='store_true',
                        help='measure only SCOPE where its cones bind: N = T = 20, 100 x 100, '
                        '200 x 100, cold and warm, beside Clarabel and plain cvxpy')
    parser.add_argument('--scaling-point', nargs=3, metavar=('N', 'T', 'PATH'),
                        help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def main(argv=None):
    """Run the benchmark; print the table; write CSV, Markdown and figures."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    limit_blas_threads()
    if args.scaling_point:
        n, t, path = args.scaling_point
        print(json.dumps(scaling_point(int(n), int(t), path)))
        return 0
    os.makedirs(args.output_dir, exist_ok=True)
    machine = machine_description()
    if args.ros_latency:
        from scope_ros.tools import latency
        progress('ROS latency: 100 sequential targets, then one N = T = 500 plan')
        rows = latency.sequential()
        write_csv(os.path.join(args.output_dir, 'ros_latency.csv'), rows)
        text = f'Measured on {machine}.\n\n' + latency.markdown(rows, latency.large())
        with open(os.path.join(args.output_dir, 'ros_latency.md'), 'w', encoding='utf-8') as out:
            out.write(text)
        print(text)
        return 0
    if args.active_cones:
        from scope_ros.tools import active_cones
        rows = active_cones.run(progress=progress)
        write_csv(os.path.join(args.output_dir, 'active_cones.csv'), rows)
        text = f'Measured on {machine}.\n\n' + active_cones.markdown(rows)
        with open(os.path.join(args.output_dir, 'active_cones.md'), 'w',
                  encoding='utf-8') as out:
            out.write(text)
        print(text)
        return 0
    if args.scaling_only:
        text = f'Measured on {machine}.\n\n' + scaling_markdown(run_scaling(args.output_dir))
        with open(os.path.join(args.output_dir, 'scaling.md'), 'w', encoding='utf-8') as out:
            out.write(text)
        print(text)
        return 0
    rows = []
    for name in args.tasks:
        task_rows, plans = run_task(name, args.num_points, args.num_steps, args.repeats)
        rows += task_rows
        task_figure(os.path.join(args.output_dir, f'{name.replace("->", "_to_")}.png'),
                    name, plans)
    if not args.no_3d:
        for name in tasks.TASKS_3D:
            rows += run_task_3d(name, args.num_points, args.num_steps, args.repeats)
    write_csv(os.path.join(args.output_dir, 'results.csv'), rows)
    loops = [row for name in args.tasks
             for row in closed_loop_rows(name, args.num_points, args.num_steps)]
    write_csv(os.path.join(args.output_dir, 'closed_loop.csv'), loops)
    text = markdown(rows, machine)
    text += ("\nOn the elastic rod, open loop and closed loop (replanning from the rod's shape "
             'after every step over the remaining steps; scope_physical replans from its last '
             'plan):\n\n')
    text += closed_loop_markdown(loops)
    if args.scaling:
        text += '\nScaling (QSW -> HSW, angle guide; each point in a fresh process):\n\n'
        text += scaling_markdown(run_scaling(args.output_dir))
    with open(os.path.join(args.output_dir, 'results.md'), 'w', encoding='utf-8') as stream:
        stream.write(text)
    print(text)
    print(f'written: {args.output_dir}/results.csv, results.md and one figure per task')
    return 0


if __name__ == '__main__':
    sys.exit(main())
