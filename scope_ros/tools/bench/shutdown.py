"""
Ctrl-C, many times (``benchmark --shutdown``): whether the installed nodes always exit cleanly.

An intermittent traceback is not caught by one test, so each case runs ``repeats`` times, each
in a fresh process: the planner is given a current shape and a target whose solve takes
seconds (measured first), and Ctrl-C (once, or again and again until it exits) comes at a
random moment of it. Counted: tracebacks in its output, exit codes other than
0, and the time from the first Ctrl-C to the exit. The mock gripper is stopped the same way
while it follows a streamed plan. Every output with a traceback is kept in the output folder.
"""

import os
import signal
import subprocess
import time

import numpy as np
from scope_ros.planning.methods import Method
from scope_ros.ros import interface, messages
from scope_ros.sim import tasks
from scope_ros.tools.bench.latency import LatencyClient, WAIT
from scope_ros.tools.processes import Client, config_file, executable
from std_msgs.msg import Header

CASES = ((Method.SCOPE, 400), (Method.INEXTENSIBLE, 100), (Method.PHYSICAL, 100),
         (Method.ENERGY, 30))
"""Each method, at a size whose plan takes seconds here (N = T, N for energy)."""

MOCK = 'mock_gripper'
"""The case of the mock gripper's process, as the table names it."""

EXIT_LIMIT = 3.0
"""Seconds within which a process must exit after Ctrl-C."""


def _arguments(method, size):
    """Return the planner's arguments for a long solve with ``method``."""
    steps = 20 if method is Method.ENERGY else size
    return ['--ros-args', '--params-file', config_file('planner.yaml'), '-p',
            f'method:={method.value}', '-p', f'num_points:={size}', '-p', f'num_steps:={steps}',
            '-p', 'step_duration:=0.5', '-p', 'guide:=linear']


def _stop(process, presses):
    """Ctrl-C a process (again every 50 ms with two presses); return seconds until it exited."""
    began = time.monotonic()
    process.send_signal(signal.SIGINT)
    while process.poll() is None and time.monotonic() - began < WAIT:
        try:
            process.wait(timeout=0.05)
        except subprocess.TimeoutExpired:
            if presses == 2:
                process.send_signal(signal.SIGINT)
    if process.poll() is None:
        process.kill()
    return time.monotonic() - began


def _statuses_since(client, since, name, predicate):
    """Tell whether a status ``name`` arrived after ``since`` and satisfies ``predicate``."""
    return any(arrived > since and status.name == name and predicate(status)
               for arrived, status in list(client.statuses))


def _solving(status):
    return any(kv.key == 'solving' and kv.value == 'True' for kv in status.values)


def _run_planner(client, method, size, presses, rng, solve_time=None):
    """
    Start a planner, send it a target, Ctrl-C it during the solve; return (rc, s, output, in).

    The Ctrl-C comes a random moment within ``solve_time`` (s) of the target; ``in`` tells
    whether the plan had not come yet (the Ctrl-C fell in the solve). Without ``solve_time``
    the plan is waited for, and its time returned in place of the exit's.
    """
    start, target = tasks.task('I->S', size)
    client.current = messages.shape_to_path(start, Header(frame_id='world'))
    since = time.perf_counter()
    process = subprocess.Popen([executable('planner'), *_arguments(method, size)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        if not client.wait(lambda: _statuses_since(client, since, interface.STATE_STATUS,
                                                   lambda s: s.message == 'ready')):
            raise RuntimeError('the planner never said it was ready')
        sent = time.perf_counter()
        client.target_pub.publish(messages.shape_to_path(target, Header(frame_id='world')))

        def answered():
            return _statuses_since(client, sent, interface.PLAN_STATUS, lambda s: True)
        if solve_time is None:
            if not client.wait(answered):
                raise RuntimeError(f'{method.value} at {size} never answered')
            took, during = time.perf_counter() - sent, False
        else:
            # A random moment of the solve (a stress test's spread, not a synchronisation).
            time.sleep(rng.uniform(0.1, 0.9) * solve_time)
            during = not answered()
            took = _stop(process, presses)
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=WAIT)
            except subprocess.TimeoutExpired:
                process.kill()
        output, _ = process.communicate(timeout=WAIT)
    return process.returncode, took, output, during


def _run_mock(client, presses, rng):
    """Start a planner and a mock, stream a plan, Ctrl-C the mock; return (rc, s, output)."""
    start, target = tasks.task('QSW->HSW')
    planner = subprocess.Popen([executable('planner'), *_arguments('scope', 20)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    mock = subprocess.Popen([executable('mock_gripper'), '--ros-args', '--params-file',
                             config_file('mock_gripper.yaml')],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    client.current = None
    since = time.perf_counter()
    try:
        if not client.wait(lambda: _statuses_since(client, since, interface.STATE_STATUS,
                                                   lambda s: s.message == 'ready')):
            raise RuntimeError('the planner never saw the mock')
        client.target_pub.publish(messages.shape_to_path(target, Header(frame_id='world')))
        if not client.wait(lambda: _statuses_since(client, since, interface.PLAN_STATUS,
                                                   lambda s: s.message.startswith('planned'))):
            raise RuntimeError('no plan for the mock to follow')
        time.sleep(rng.uniform(0.5, 5.0))          # a random moment of the 10 s stream
        took = _stop(mock, presses)
    finally:
        for process in (mock, planner):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        output, _ = mock.communicate(timeout=WAIT)
        planner.wait(timeout=WAIT)
    return mock.returncode, took, output


def run(output_dir, repeats=30, progress=print, seed=0):
    """Run every case ``repeats`` times with one and with two presses; return the rows."""
    rng = np.random.default_rng(seed)
    rows = []
    cases = list(CASES) + [(None, 20)]          # None: the mock gripper while it streams
    with Client() as ros:
        client = ros.spin(LatencyClient(context=ros.context))
        ros.spin(client.receiver)
        for method, size in cases:
            solve_time = None
            name = MOCK if method is None else method.value
            if method is not None:
                _, solve_time, _, _ = _run_planner(client, method, size, 1, rng)
                progress(f'{name} at {size}: a plan takes {solve_time:.2f} s')
            for presses in (1, 2):
                codes, times, tracebacks, during = [], [], 0, 0
                for k in range(repeats):
                    if method is None:
                        code, took, output = _run_mock(client, presses, rng)
                        inside = True
                    else:
                        code, took, output, inside = _run_planner(client, method, size,
                                                                  presses, rng, solve_time)
                    codes.append(code)
                    times.append(took)
                    during += inside
                    if 'Traceback' in output:
                        tracebacks += 1
                        log = f'traceback_{name}_{presses}_{k}.log'
                        with open(os.path.join(output_dir, log), 'w', encoding='utf-8') as f:
                            f.write(output)
                rows.append({'case': name, 'size': size, 'presses': presses, 'runs': repeats,
                             'during': during, 'tracebacks': tracebacks,
                             'nonzero_exits': sum(code != 0 for code in codes),
                             'exit_median_s': float(np.median(times)),
                             'exit_max_s': float(np.max(times)),
                             'over_limit': sum(t > EXIT_LIMIT for t in times)})
                progress(f'{name} x{presses}: {rows[-1]}')
    return rows


def markdown(rows):
    """Return the table of the runs."""
    lines = ['| case | Ctrl-C | runs | of them during the solve (stream) | tracebacks '
             '| exit code not 0 | exit after Ctrl-C, median / max (s) '
             f'| over {EXIT_LIMIT:.0f} s |',
             '|---|---|---|---|---|---|---|---|']
    for r in rows:
        what = (r['case'] if r['case'] == MOCK else f"planner, {r['case']} ({r['size']})")
        lines.append(f"| {what} | {'once' if r['presses'] == 1 else 'again and again'} "
                     f"| {r['runs']} | {r['during']} | {r['tracebacks']} | {r['nonzero_exits']} "
                     f"| {r['exit_median_s']:.2f} / {r['exit_max_s']:.2f} | {r['over_limit']} |")
    return '\n'.join(lines) + '\n'
