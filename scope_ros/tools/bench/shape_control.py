"""
Closed-loop shape control on a table (``benchmark --shape-control``), without ROS.

A ``scope_physical`` plan is run on MuJoCo's cable lying on a table (gravity, friction, a
stiffness unlike the planner's rod), observed by a tracker with noise at ``RATE`` Hz, in three
ways, each the planner node's own closed loop (:class:`~scope_ros.planning.loop.ClosedLoop`)
with some of its parameters set:

- ``open loop``: ``servo`` off: the plan's poses, one step every ``STEP`` s, then the cable is
  judged once at rest;
- ``replanning``: ``servo`` off, ``replan_rate`` one per step: the remaining steps planned again
  from the observed shape with the same model while the plan streams;
- ``feedback``: the node's defaults: every observation is compared with the running plan, a
  cable that left it is held until at rest and planned again from there, as is one that comes
  to rest farther than ``recovery_deviation`` beyond the prediction; then the final poses are
  servoed.

The runs go through :class:`~scope_ros.planning.simulation.Simulation`: the same decisions as
the node's, on a simulated clock (the grippers move linearly to each pose sent over ``STEP`` s),
so the figures do not depend on the machine's load.
"""

import dataclasses
import enum

import numpy as np

from scope_ros.planning.parameters import DEFAULTS
from scope_ros.planning.settings import Settings
from scope_ros.planning.simulation import Robot, Simulation
from scope_ros.sim.mujoco_cable import CableProperties, MujocoCable

RATE = 30.0
"""The tracker's rate (Hz)."""

STEP = 0.5
"""Seconds per planned step, and per correction (the node's step_duration)."""

NUM_STEPS = 20
"""Planned steps (the paper's T)."""


class Mode(enum.Enum):
    """How a plan is run: each a setting of the planner's parameters."""

    OPEN_LOOP = 'open loop'
    REPLANNING = 'replanning'
    FEEDBACK = 'feedback'

    @property
    def parameters(self):
        """Return the planner parameters this mode sets."""
        return {Mode.OPEN_LOOP: {'servo': False},
                Mode.REPLANNING: {'servo': False, 'replan_rate': 1.0 / STEP},
                Mode.FEEDBACK: {}}[self]


@dataclasses.dataclass(frozen=True)
class Table:
    """The cable on the table and its tracker."""

    friction: float = 0.5
    bend_stiffness: float = 0.002
    linear_density: float = 0.05
    noise: float = 3e-4
    seed: int = 0

    def cable(self):
        """Return the MuJoCo cable's properties."""
        return CableProperties(bend_stiffness=self.bend_stiffness, table=True,
                               linear_density=self.linear_density, friction=self.friction)


@dataclasses.dataclass(frozen=True)
class Run:
    """
    One target run on the table.

    Attributes
    ----------
    final_error, observed_error, predicted_error : float
        Mean node distance (m) to the target at the end: the cable's (no noise), the filtered
        observation's the outcome reports, and the first plan's prediction.
    outcome : str
        ``reached``, ``closest`` or ``gave up`` (the node's outcome).
    plans : int
        Plans made (1 + the times the cable was planned again from where it was).
    departures : int
        Times the cable was seen leaving its plan during execution.
    largest_deviation : float
        The largest distance (m) of the observed cable from its plan near the moment while
        plans ran.
    corrections : int
        Servo corrections sent.
    to_outcome : float
        Seconds from the end of the last plan's last move (its last waypoint sent, then
        ``STEP`` s to get there) to the outcome.
    total : float
        Seconds from the target to the outcome.
    times, errors : numpy.ndarray
        The cable's error to the target (m) at every observation, and when.

    """

    final_error: float
    observed_error: float
    predicted_error: float
    outcome: str
    plans: int
    departures: int
    largest_deviation: float
    corrections: int
    to_outcome: float
    total: float
    times: np.ndarray
    errors: np.ndarray


def settings(mode, num_steps=NUM_STEPS, num_points=20, **overrides):
    """Return the planner's settings for ``mode``: its defaults, scope_physical, ``overrides``."""
    unknown = set(overrides) - set(DEFAULTS)
    if unknown:
        raise ValueError(f'not planner parameters: {sorted(unknown)}')
    return Settings.from_values({
        **DEFAULTS, 'method': 'scope_physical', 'num_steps': num_steps,
        'num_points': num_points, 'step_duration': STEP, 'max_shape_age': 0.0,
        **mode.parameters, **overrides})


def run(start, target, mode, table=Table(), num_steps=NUM_STEPS, **overrides):
    """
    Plan from ``start`` to ``target`` and run it on the table in ``mode``; return a :class:`Run`.

    ``overrides`` replace the node's parameters (``plan_deviation``, ``recovery_deviation``).
    """
    robot = Robot(MujocoCable(start, table.cable()), STEP, table.noise, table.seed)
    simulation = Simulation(robot, settings(mode, num_steps, len(start), **overrides), RATE)
    done = simulation.run(target)
    if done.outcome is None:
        raise RuntimeError(f'no plan: {done.refusal.message}')
    values = done.values
    return Run(done.final_error, float(values.get('observed_final_error_m', np.nan)),
               done.predicted_error,
               values['outcome'], done.plans, done.departures, done.largest_deviation,
               int(values.get('corrections', 0)), done.to_outcome - STEP, done.end,
               done.times, done.errors)


FRICTIONS = (0.0, 0.3, 0.5, 0.8)
"""The table's sliding friction coefficients swept (0: the frictionless reference)."""

STIFFNESSES = (0.001, 0.002, 0.01, 0.05)
"""The cable's bending stiffness EI (N m^2) swept; the planner's rod has 0.0447."""

CASES = ('QSW->HSW', 'I->S', 'U->QSW', 'QSW->L', 'random 0', 'random 1')
"""The paper's four tasks and two random smooth targets."""

FIGURE_CASE = ('I->S', 0.5, 0.002)
"""The run drawn as error against time: task, friction, stiffness."""


def case(name, num_points=20):
    """Return (start, target) of a paper task or ``random K``."""
    from scope_ros.sim import tasks
    if name.startswith('random'):
        return tasks.random_task(int(name.split()[1]), num_points)
    return tasks.task(name, num_points)


def _row(job):
    """Run one (task, friction, stiffness, mode) in a worker process; return its row."""
    from threadpoolctl import threadpool_limits
    name, friction, stiffness, mode, seed = job
    with threadpool_limits(1):
        start, target = case(name)
        table = Table(friction=friction, bend_stiffness=stiffness, seed=seed)
        outcome = run(start, target, Mode(mode), table)
    return {'task': name, 'friction': friction, 'bend_stiffness': stiffness, 'mode': mode,
            'seed': seed, 'final_error_mm': 1e3 * outcome.final_error,
            'observed_error_mm': 1e3 * outcome.observed_error,
            'predicted_error_mm': 1e3 * outcome.predicted_error, 'outcome': outcome.outcome,
            'plans': outcome.plans, 'departures': outcome.departures,
            'largest_deviation_mm': 1e3 * outcome.largest_deviation,
            'corrections': outcome.corrections, 'to_outcome_s': outcome.to_outcome,
            'total_s': outcome.total, 'times': outcome.times, 'errors': outcome.errors}


def sweep(processes=2, cases=CASES, frictions=FRICTIONS, stiffnesses=STIFFNESSES):
    """
    Run every case, friction, stiffness and mode on the table; return the rows.

    Each run's tracker noise has its own seed. Runs are independent and simulated, so they go
    to ``processes`` worker processes.
    """
    import multiprocessing
    jobs = [(name, friction, stiffness, mode.value, seed)
            for seed, (name, friction, stiffness, mode) in enumerate(
                (n, f, s, m) for n in cases for f in frictions for s in stiffnesses
                for m in Mode)]
    with multiprocessing.get_context('spawn').Pool(processes) as pool:
        return pool.map(_row, jobs, chunksize=1)


def verdicts(rows):
    """
    Judge each run against the targets; return the rows with their verdicts added.

    ``allowed_mm``: max(2 mm, the same cable's frictionless open-loop final + 1 mm);
    ``wrong_mode``: ended more than ``recovery_deviation`` beyond that frictionless final;
    ``worse_than_open_loop``: ended farther than the open-loop run of the same table by more
    than the tracker's noise can explain (0.2 mm).
    """
    key = lambda r: (r['task'], r['bend_stiffness'])                         # noqa: E731
    frictionless = {key(r): r['final_error_mm'] for r in rows
                    if r['friction'] == 0.0 and r['mode'] == Mode.OPEN_LOOP.value}
    open_loop = {(key(r), r['friction']): r['final_error_mm'] for r in rows
                 if r['mode'] == Mode.OPEN_LOOP.value}
    deviation = 1e3 * DEFAULTS['recovery_deviation']
    for r in rows:
        base = frictionless[key(r)]
        r['allowed_mm'] = max(2.0, base + 1.0)
        r['within'] = r['final_error_mm'] <= r['allowed_mm']
        r['wrong_mode'] = r['final_error_mm'] > base + deviation
        r['worse_than_open_loop'] = (r['final_error_mm']
                                     > open_loop[(key(r), r['friction'])] + 0.2)
    return rows


def markdown(rows):
    """Return the report: per mode the targets, then one row per task and table."""
    rows = verdicts(rows)
    lines = ['| mode | runs on a table (friction > 0) | within max(2 mm, frictionless + 1 mm) '
             '| wrong mode at the end | worse than open loop | final error, median / max (mm) '
             '| reached | time to outcome after the last waypoint, median / max (s) |',
             '|---|---|---|---|---|---|---|---|']
    for mode in Mode:
        mine = [r for r in rows if r['mode'] == mode.value and r['friction'] > 0.0]
        finals = np.array([r['final_error_mm'] for r in mine])
        waits = np.array([r['to_outcome_s'] for r in mine])
        lines.append(
            f"| {mode.value} | {len(mine)} | {sum(r['within'] for r in mine)} "
            f"| {sum(r['wrong_mode'] for r in mine)} "
            f"| {sum(r['worse_than_open_loop'] for r in mine)} "
            f'| {np.median(finals):.2f} / {finals.max():.2f} '
            f"| {sum(r['outcome'] == 'reached' for r in mine)} "
            f'| {np.median(waits):.1f} / {waits.max():.1f} |')
    lines += ['', "Final error (mm, the cable without the tracker's noise) per run: open loop / "
              'replanning / feedback (plans, corrections, seconds to the outcome after the '
              'last waypoint); * beyond the target', '',
              '| task | EI (N m^2) | ' + ' | '.join(f'friction {f}' for f in FRICTIONS) + ' |',
              '|---|---|' + '---|' * len(FRICTIONS)]
    by = {(r['task'], r['bend_stiffness'], r['friction'], r['mode']): r for r in rows}
    for name in dict.fromkeys(r['task'] for r in rows):
        for stiffness in STIFFNESSES:
            cells = []
            for friction in FRICTIONS:
                runs = [by.get((name, stiffness, friction, m.value)) for m in Mode]
                if None in runs:
                    cells.append('')
                    continue
                text = ' / '.join(f"{r['final_error_mm']:.1f}{'' if r['within'] else '*'}"
                                  for r in runs)
                last = runs[-1]
                cells.append(f"{text} ({last['plans']}, {last['corrections']}, "
                             f"{last['to_outcome_s']:.0f} s)")
            lines.append(f'| {name} | {stiffness:g} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def figure(path, rows, chosen=FIGURE_CASE):
    """Draw the cable's error against time in each mode for one task and table."""
    from scope_ros.tools import figures
    name, friction, stiffness = chosen
    fig, ax = figures.plt.subplots(figsize=(9.0, 4.0), dpi=100)
    for r in rows:
        if (r['task'], r['friction'], r['bend_stiffness']) == chosen:
            ax.semilogy(r['times'], 1e3 * np.maximum(r['errors'], 1e-5), label=r['mode'])
    ax.axhline(1e3 * DEFAULTS['servo_tolerance'], color='grey', linestyle=':',
               label='servo_tolerance')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('mean node distance to the target (mm)')
    ax.set_title(f'{name} on a table: friction {friction}, EI {stiffness} N m^2, tracker noise '
                 '0.3 mm')
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    figures.plt.close(fig)


def csv_rows(rows):
    """Return the rows without their time series (for the CSV)."""
    return [{k: v for k, v in r.items() if k not in ('times', 'errors')} for r in rows]
