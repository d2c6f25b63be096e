"""
A cable in the air (``benchmark --air``): every 3D method's plans executed on MuJoCo's cable.

Each task's start and target are resting shapes of MuJoCo's hanging cable (the independent
judge, :mod:`scope_ros.sim.air`: reached from the start by moving its grippers), at three
stiffness-to-weight ratios EI / (rho g L^3) (the arch, whose middle rises above its ends, only
at the stiff ratio it is a resting shape of). Every 3D method plans it (N = T = 20): SCOPE with
either guide, scope_inextensible, scope_physical under gravity, and the energy baseline in 3D
with gravity; each plan is executed open loop on MuJoCo by its end poses (each step reached
linearly in ``MOVE_TIME`` s, then held until the cable rests, as a careful robot runs a plan).
Beside what MuJoCo did: how the grippers move (position and turn reversals, the largest step
against the median) and the plan's time against the energy baseline's in the same run. Then
scope_physical alone at larger N x T, planned (not executed): whether every plan is made.
"""

import numpy as np

from scope_ros.baseline import energy3d
from scope_ros.core import motion, Planner, shapes
from scope_ros.physical import PhysicalPlanner
from scope_ros.sim import air, execution
from scope_ros.tools.bench.timing import timed
from scope_ros.tools.report import ms, progress

RATIOS = (0.05, 0.2, 1.0)
"""The cables' EI / (rho g L^3): soft (it hangs), the default's, stiff."""

TASKS = ('lift', 'swing', 'S', 'sideways', 'arch', 'random 0', 'random 1', 'random 2')
"""The tasks (:mod:`scope_ros.sim.air`); the arch at its own ratio only."""

METHODS = ('scope (angle)', 'scope (linear)', 'scope_inextensible (angle)',
           'scope_physical', 'energy 3D')
"""Every method that plans in 3D, as the table names them."""

MOVE_TIME, SETTLE_TIME = 1.0, 3.0
"""Seconds per step's move on MuJoCo, and at most to settle after it."""

SIZES = ((20, 20), (40, 30), (60, 50))
"""(N, T) of the plans-made sweep."""


def cases(ratios=RATIOS, names=TASKS, num_points=air.NUM_POINTS):
    """Return (task, ratio, cable, start, target): resting shapes of MuJoCo's cable."""
    out = []
    for name in names:
        for ratio in ([air.STIFF[name]] if name in air.STIFF else ratios):
            cable = air.Cable.of_ratio(ratio)
            progress(f'{name} at EI / (rho g L^3) = {ratio:g}: resting start and target on '
                     'MuJoCo')
            start, target = air.task(name, cable, air.on_mujoco, num_points)
            out.append((name, ratio, cable, start, target))
    return out


def planners(cable):
    """Return each method's plan call ``(start, target, num_steps) -> PlanResult``."""
    scope = Planner()
    physical = PhysicalPlanner(scope, bend_stiffness=cable.bend_stiffness,
                               linear_density=cable.linear_density)
    return {
        'scope (angle)': lambda s, t, T: scope.plan(s, t, T, guide='angle'),
        'scope (linear)': lambda s, t, T: scope.plan(s, t, T, guide='linear'),
        'scope_inextensible (angle)': lambda s, t, T: scope.plan_inextensible(
            s, t, T, guide='angle'),
        'scope_physical': lambda s, t, T: physical.plan(s, t, T),
        'energy 3D': lambda s, t, T: energy3d.plan(s, t, T, cable.bend_stiffness,
                                                   cable.linear_density),
    }


def run(num_steps=20, repeats=5, methods=METHODS, ratios=RATIOS, names=TASKS):
    """Plan, time and execute every case with every method; return (rows, figure data)."""
    rows, plans = [], {}
    for name, ratio, cable, start, target in cases(ratios, names):
        calls = planners(cable)
        for method in methods:
            progress(f'{name}, ratio {ratio:g}: {method}, planned and run on MuJoCo')
            count = 1 if method == 'energy 3D' else repeats
            first, times, result = timed(lambda: calls[method](start, target, num_steps), count)
            row = {'task': name, 'ratio': ratio, 'method': method,
                   'status': result.status.value, 'reason': result.reason or '',
                   'warning': result.warning or '', 'first_s': first,
                   'median_s': float(np.median(times))}
            if result.success:
                row.update(_executed(result, start, target, cable))
                plans[(name, ratio, method)] = (result.trajectory, row.pop('executed'))
            rows.append(row)
        energy = [r for r in rows[-len(methods):] if r['method'] == 'energy 3D']
        for r in rows[-len(methods):]:
            r['speedup_vs_energy'] = (energy[0]['median_s'] / r['median_s'] if energy
                                      else float('nan'))
    return rows, plans


def _executed(result, start, target, cable):
    """Return the MuJoCo execution's and the poses' measures of a successful plan."""
    run = execution.on_mujoco(result.trajectory, start, target, air.properties(cable),
                              move_time=MOVE_TIME, settle_time=SETTLE_TIME)
    left, right = motion.gripper_motions(result.trajectory)
    predicted = (result.final_error if result.final_error is not None
                 else shapes.shape_error(result.trajectory[-1], target).mean)
    return {
        'executed_vs_planned_mean_m': run.planned_mean,
        'largest_step_m': float(run.step_means.max()),
        'executed_final_mean_m': run.final_mean, 'predicted_final_mean_m': float(predicted),
        'position_reversals': left.position_reversals + right.position_reversals,
        'turn_reversals': left.yaw_reversals + right.yaw_reversals,
        'step_ratio': max(left.step_ratio, right.step_ratio),
        'executed': run.executed,
    }


def sizes(ratios=RATIOS, names=TASKS, grid=SIZES):
    """Plan every case with scope_physical at every (N, T) of ``grid``; return the rows."""
    rows = []
    for num_points, num_steps in grid:
        for name, ratio, cable, start, target in cases(ratios, names, num_points):
            progress(f'{name}, ratio {ratio:g}: scope_physical at {num_points} x {num_steps}')
            planner = PhysicalPlanner(bend_stiffness=cable.bend_stiffness,
                                      linear_density=cable.linear_density)
            _, times, result = timed(lambda: planner.plan(start, target, num_steps), 1)
            rows.append({'task': name, 'ratio': ratio, 'N': num_points, 'T': num_steps,
                         'status': result.status.value, 'reason': result.reason or '',
                         'time_s': float(times[0]),
                         'final_error_m': (float(result.final_error) if result.success
                                           else float('nan'))})
    return rows


def markdown(rows, size_rows=()):
    """Return the executed table, a summary per method, and the plans-made sweep."""
    lines = [
        '| task | EI / (rho g L^3) | method | executed vs planned, mean / largest step (mm) '
        '| final vs target, MuJoCo / predicted (mm) | reversals, position / turn '
        '| largest / median step | plan (ms) | x energy |',
        '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        timing = f"{ms(r['median_s'])} | {r['speedup_vs_energy']:.0f}"
        if 'executed_vs_planned_mean_m' not in r:
            lines.append(f"| {r['task']} | {r['ratio']:g} | {r['method']} | refused: "
                         f"{r['reason']} | | | | {timing} |")
            continue
        lines.append(
            f"| {r['task']} | {r['ratio']:g} | {r['method']} "
            f"| {1e3 * r['executed_vs_planned_mean_m']:.2f} / {1e3 * r['largest_step_m']:.2f} "
            f"| {1e3 * r['executed_final_mean_m']:.2f} / {1e3 * r['predicted_final_mean_m']:.2f} "
            f"| {r['position_reversals']} / {r['turn_reversals']} | {r['step_ratio']:.1f} "
            f'| {timing} |')
    lines += ['', 'Per method, over every task and ratio (mm; the plan time its median):', '',
              '| method | plans made | executed vs planned, mean: median / max | largest step, '
              'max | final vs target: median / max | final minus predicted, max abs '
              '| reversals | largest / median step, max | plan (ms) | x energy, min |',
              '|---|---|---|---|---|---|---|---|---|---|']
    for method in dict.fromkeys(r['method'] for r in rows):
        mine = [r for r in rows if r['method'] == method]
        done = [r for r in mine if 'executed_vs_planned_mean_m' in r]
        if not done:
            lines.append(f'| {method} | 0 of {len(mine)} | | | | | | | | |')
            continue

        def column(key):
            return np.array([r[key] for r in done])

        mean, final = column('executed_vs_planned_mean_m'), column('executed_final_mean_m')
        lines.append(
            f'| {method} | {len(done)} of {len(mine)} '
            f'| {1e3 * np.median(mean):.2f} / {1e3 * mean.max():.2f} '
            f"| {1e3 * column('largest_step_m').max():.2f} "
            f'| {1e3 * np.median(final):.2f} / {1e3 * final.max():.2f} '
            f"| {1e3 * np.abs(final - column('predicted_final_mean_m')).max():.2f} "
            f"| {int(column('position_reversals').sum() + column('turn_reversals').sum())} "
            f"| {column('step_ratio').max():.1f} "
            f"| {ms(np.median([r['median_s'] for r in mine]))} "
            f"| {np.nanmin([r['speedup_vs_energy'] for r in mine]):.0f} |")
    if size_rows:
        lines += ['', 'scope_physical at larger sizes (planned, not executed):', '',
                  '| N x T | plans made | time median / max (ms) | refused |', '|---|---|---|---|']
        for num_points, num_steps in dict.fromkeys((r['N'], r['T']) for r in size_rows):
            mine = [r for r in size_rows if (r['N'], r['T']) == (num_points, num_steps)]
            made = [r for r in mine if r['status'] == 'converged']
            refused = '; '.join(f"{r['task']} at {r['ratio']:g}: {r['reason']}"
                                for r in mine if r not in made)
            times = [r['time_s'] for r in mine]
            lines.append(f'| {num_points} x {num_steps} | {len(made)} of {len(mine)} '
                         f'| {ms(np.median(times))} / {ms(max(times))} | {refused} |')
    return '\n'.join(lines) + '\n'


def figure(path, plans, cases_shown=(('S', 0.2), ('swing', 0.2), ('arch', 1.0), ('lift', 0.05)),
           methods=('scope (angle)', 'scope_physical')):
    """
    Write the README's figure: planned (colour) and executed (black) 3D shapes, some steps.

    One row per case, one column per method: every fourth step planned, and what MuJoCo's
    hanging cable did there.
    """
    from scope_ros.tools import figures
    shown = [case for case in cases_shown
             if all((*case, method) in plans for method in methods)]
    fig = figures.plt.figure(figsize=(5.0 * len(methods), 4.2 * len(shown)), dpi=100)
    for i, (name, ratio) in enumerate(shown):
        for j, method in enumerate(methods):
            planned, executed = plans[(name, ratio, method)]
            ax = fig.add_subplot(len(shown), len(methods), i * len(methods) + j + 1,
                                 projection='3d')
            steps = range(0, len(planned), 4)
            colours = figures.plt.cm.viridis(np.linspace(0.0, 1.0, len(steps)))
            for colour, step in zip(colours, steps):
                ax.plot(*planned[step].T, color=colour, linewidth=1.5)
                ax.plot(*executed[step].T, color='black', linewidth=0.8, linestyle='--')
            ax.plot(*planned[-1].T, color=colours[-1], linewidth=1.5, label='planned')
            ax.plot(*executed[-1].T, color='black', linewidth=0.8, linestyle='--',
                    label='MuJoCo')
            error = 1e3 * np.linalg.norm(executed - planned, axis=-1).mean()
            ax.set_title(f'{name}, EI/(rho g L^3) {ratio:g}: {method}\n'
                         f'executed vs planned {error:.1f} mm mean', fontsize=9)
            ax.set_box_aspect(np.ptp(np.concatenate([planned, executed]).reshape(-1, 3),
                                     axis=0) + 1e-3)
            ax.tick_params(labelsize=6)
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.set_major_locator(figures.plt.MaxNLocator(4))
            if i == 0 and j == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    figures.plt.close(fig)
