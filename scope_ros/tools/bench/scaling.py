"""
Time and memory per plan over N x T (``benchmark --scaling``), each point in a fresh process.

QSW -> HSW with the angle guide; each (N, T) and path runs in a process of its own (``python -m
scope_ros.tools.bench.scaling N T PATH``), so that its peak memory is its own.
"""

import json
import os
import resource
import subprocess
import sys

import numpy as np

from scope_ros.core import guides, Planner
from scope_ros.core.request import prepare
from scope_ros.planning.methods import Method, Methods
from scope_ros.planning.parameters import DEFAULTS
from scope_ros.planning.settings import Settings
from scope_ros.planning.worker import Job
from scope_ros.sim import tasks
from scope_ros.tools.bench.timing import timed
from scope_ros.tools.cvxpy_models import CompiledPlanner
from scope_ros.tools.report import ms, progress, write_csv

SCALING_N = (20, 50, 100, 200)
SCALING_T = (20, 50, 100)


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
                command = [sys.executable, '-m', 'scope_ros.tools.bench.scaling', str(n), str(t),
                           path]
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
                     f"| {r['status']} | {ms(r['first_call_s'])} | {ms(r['median_s'])} "
                     f"| {r['peak_memory_mb']:.0f} |")
    return '\n'.join(lines) + '\n'


METHOD_SIZES = ((20, 20), (60, 50), (100, 50), (150, 80), (200, 100), (200, 200))
"""N x T of the method rows: the coarse size the growth is measured against, then finer."""

METHOD_TASKS = tuple(tasks.TASKS) + ('random 0', 'random 1')
"""The benchmark's four tasks and two random smooth targets (``tasks.random_task``)."""

LARGEST_PHYSICAL = 150 * 80
"""Largest N x T at which scope_physical is measured (minutes a plan beyond it)."""


def _method_task(name, num_points):
    if name.startswith('random '):
        return tasks.random_task(int(name.split()[1]), num_points)
    return tasks.task(name, num_points)


def method_point(method, guide, name, num_points, num_steps):
    """Plan one task with a :class:`Method`, as the planner node does; return a dict."""
    start, target = _method_task(name, num_points)
    settings = Settings.from_values({**DEFAULTS, 'method': method.value, 'guide': guide,
                                     'num_points': num_points, 'num_steps': num_steps})
    job = Job(0, prepare(start, target, num_points, 1.0), settings, '')
    first, times, result = timed(lambda: Methods().solve(job), 1)
    return {'method': method.value, 'guide': guide, 'task': name, 'N': num_points, 'T': num_steps,
            'planned': bool(result.success), 'status': result.status.value,
            'reason': '' if result.success else result.reason,
            'iterations': int(result.iterations), 'time_s': float(np.median(times)),
            'segment_error_m': (result.segment_error if result.trajectory is not None
                                else float('nan'))}


def run_methods(output_dir, progress=progress, sizes=METHOD_SIZES, cases=METHOD_TASKS,
                largest_physical=LARGEST_PHYSICAL):
    """
    Measure scope_inextensible and scope_physical, both guides, at every N x T of ``sizes``.

    ``cases`` are the tasks; scope_physical is measured up to N T = ``largest_physical``.
    """
    rows = []
    for method in (Method.INEXTENSIBLE, Method.PHYSICAL):
        for guide in ('angle', 'linear'):
            for n, t in sizes:
                if method is Method.PHYSICAL and n * t > largest_physical:
                    continue
                for name in cases:
                    progress(f'scaling: {method.value} {guide} {name} N={n} T={t}')
                    rows.append(method_point(method, guide, name, n, t))
    for row in rows:
        coarse = next(r for r in rows if r['method'] == row['method']
                      and r['guide'] == row['guide'] and r['task'] == row['task']
                      and (r['N'], r['T']) == sizes[0])
        row['growth'] = row['time_s'] / coarse['time_s']
        row['allowed_growth'] = 2.0 * row['N'] * row['T'] / (coarse['N'] * coarse['T'])
    write_csv(os.path.join(output_dir, 'scaling_methods.csv'), rows)
    return rows


def methods_markdown(rows):
    """Return the method rows as Markdown: per method, guide and size, planned and times."""
    lines = ['| method | guide | N x T | planned | time per plan: median / max (ms) '
             '| iterations: max | growth against 20 x 20: max (allowed 2 NT / 400) '
             '| not planned |', '|---|---|---|---|---|---|---|---|']
    groups = dict.fromkeys((r['method'], r['guide'], r['N'], r['T']) for r in rows)
    for method, guide, n, t in groups:
        sel = [r for r in rows if (r['method'], r['guide'], r['N'], r['T'])
               == (method, guide, n, t)]
        done = [r for r in sel if r['planned']]
        times = [r['time_s'] for r in sel]
        failed = '; '.join(f"{r['task']}: {r['reason'][:90]}" for r in sel if not r['planned'])
        growth = max(r['growth'] for r in sel)
        lines.append(f'| {method} | {guide} | {n} x {t} | {len(done)}/{len(sel)} '
                     f'| {ms(float(np.median(times)))} / {ms(max(times))} '
                     f"| {max(r['iterations'] for r in sel)} "
                     f"| {growth:.1f}x ({sel[0]['allowed_growth']:.0f}x) | {failed} |")
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    from scope_ros.core.blas import limit_blas_threads
    limit_blas_threads()
    print(json.dumps(scaling_point(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3])))
