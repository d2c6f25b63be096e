"""
The ROS interface's latency, measured across processes (``benchmark --ros-latency``).

The installed planner runs as its own process; this process publishes the cable's shape at
20 Hz, sends targets one after the other and times each from publishing ``target_shape`` to
receiving ``planned_trajectory`` (as bytes: the receiver's own deserialization is not the
planner's latency), over DDS on this machine; an echo node in a process of its own
(:mod:`scope_ros.tools.bench.echo`) answers the same targets, so each latency has its floor
beside it. A second run plans N = T = 500 and watches the
planner's 1 Hz state status meanwhile: a callback that held the planner's executor would show
as a gap.
"""

import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from scope_ros.ros import interface, messages
from scope_ros.sim import tasks
from scope_ros.tools.bench.echo import ECHO
from scope_ros.tools.processes import Client, config_file, Processes
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory

WAIT = 60.0
"""Seconds to wait for any one answer."""


class LatencyClient(Node):
    """Publishes the current shape and targets; notes when plans and statuses arrive."""

    def __init__(self, **kwargs):
        super().__init__('scope_latency_client', **kwargs)
        self.current_pub = self.create_publisher(Path, interface.CURRENT_SHAPE,
                                                 interface.RELIABLE)
        self.target_pub = self.create_publisher(Path, interface.TARGET_SHAPE,
                                                interface.REQUESTS)
        self.current = None
        self.last_sent = None            # perf_counter when the last planned target went out
        self.plans = []                  # (arrival perf_counter, bytes)
        self.statuses = []               # (arrival perf_counter, DiagnosticStatus)
        self._condition = threading.Condition()
        # The plans on a node and executor of their own: an arrival is noted at once, not
        # after a status or a shape this process is busy with.
        self.receiver = Node('scope_latency_receiver', **kwargs)
        self.receiver.create_subscription(MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY,
                                          self._on_plan, interface.LATCHED, raw=True)
        self.echoes = []                 # arrival perf_counter of the echo node's answers
        self.receiver.create_subscription(Path, ECHO, self._on_echo, interface.LATCHED,
                                          raw=True)
        self.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._on_status,
                                 interface.REQUESTS)
        self.create_timer(0.05, self._publish_current)

    def _publish_current(self):
        if self.current is not None:
            self.current_pub.publish(self.current)

    def _on_echo(self, data):
        with self._condition:
            self.echoes.append(time.perf_counter())
            self._condition.notify_all()

    def echo_after(self, began):
        """Return the seconds from ``began`` to the echo node's first answer after it."""
        if not self.wait(lambda: any(t > began for t in self.echoes)):
            raise RuntimeError('no answer from the echo node')
        return min(t for t in self.echoes if t > began) - began

    def _on_plan(self, data):
        with self._condition:
            self.plans.append((time.perf_counter(), data))
            self._condition.notify_all()

    def _on_status(self, msg):
        now = time.perf_counter()
        with self._condition:
            self.statuses.extend((now, status) for status in msg.status)
            self._condition.notify_all()

    def wait(self, predicate, timeout=WAIT):
        """Wait until ``predicate()`` holds; return whether it did."""
        with self._condition:
            return self._condition.wait_for(predicate, timeout)

    def _answers(self):
        return sum(s.name == interface.PLAN_STATUS for _, s in self.statuses)

    def plan_now(self, target):
        """
        Send a target; return (seconds to the plan's arrival, the plan (T, N, 2)).

        (None, None) when the planner refused it (before it has a current shape, say).
        """
        count, answers = len(self.plans), self._answers()
        path = messages.shape_to_path(target, Header(frame_id='world'))
        began = time.perf_counter()
        self.target_pub.publish(path)
        if not self.wait(lambda: len(self.plans) > count or self._answers() > answers):
            raise RuntimeError('no answer from the planner')
        if not self.wait(lambda: self._answers() > answers):
            raise RuntimeError('a plan came without its status')
        status = [s for _, s in self.statuses if s.name == interface.PLAN_STATUS][answers]
        if not status.message.startswith('planned'):
            return None, None
        if not self.wait(lambda: len(self.plans) > count):
            raise RuntimeError('no plan for a planned target')
        arrived, data = self.plans[count]
        plan = messages.trajectory_from_msg(deserialize_message(data, MultiDOFJointTrajectory))
        self.last_sent = began
        return arrived - began, plan[0]


def _session(extra, work):
    """Start a planner and an echo node as processes, and a client; run ``work(client)``."""
    with Client() as ros, Processes() as processes:
        client = ros.spin(LatencyClient(context=ros.context))
        ros.spin(client.receiver)
        processes.start('planner', [
            '--ros-args', '--params-file', config_file('planner.yaml'),
            '-p', 'step_duration:=0.01', *extra])
        echo = subprocess.Popen([sys.executable, '-m', 'scope_ros.tools.bench.echo'],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            # Both up before the first target: the planner and the echo node subscribed, and
            # the echo node's answers matched by the receiver.
            if not client.wait(lambda: client.target_pub.get_subscription_count() >= 2
                               and client.receiver.count_publishers(ECHO) >= 1):
                raise RuntimeError('the planner and the echo node did not both come up')
            return work(client)
        finally:
            echo.send_signal(signal.SIGINT)
            echo.wait(timeout=WAIT)


def _switch_to(client, start, target):
    """Make ``start`` the planner's current shape: plan until a plan starts from it."""
    client.current = messages.shape_to_path(start, Header(frame_id='world'))
    if not client.wait(lambda: client.target_pub.get_subscription_count() > 0):
        raise RuntimeError('no planner subscribed to target_shape')
    for _ in range(200):
        _, plan = client.plan_now(target)
        if plan is not None and np.array_equal(plan[0], start):
            return
        client.wait(lambda: False, timeout=0.05)     # let the shape reach the planner
    raise RuntimeError('the planner never planned from the new current shape')


def sequential(requests=100, num_points=20):
    """Time ``requests`` sequential plans (the paper's four tasks in turn); return rows."""
    names = list(tasks.TASKS)
    per_task = requests // len(names)

    def work(client):
        rows = []
        for name in names:
            start, target = tasks.task(name, num_points)
            _switch_to(client, start, target)
            times, echoes = [], []
            for _ in range(per_task):
                times.append(client.plan_now(target)[0])
                # The same target reached the echo node: its answer is the floor of this one.
                echoes.append(client.echo_after(client.last_sent))
            values = [{kv.key: kv.value for kv in s.values} for _, s in client.statuses
                      if s.name == interface.PLAN_STATUS][-per_task:]
            solve = [float(v['solve_time_s']) for v in values]
            in_node = [float(v['node_latency_s']) for v in values]
            rows.append({'task': name, 'requests': per_task,
                         'median_s': float(np.median(times)),
                         'p95_s': float(np.percentile(times, 95)), 'max_s': float(max(times)),
                         'solve_median_s': float(np.median(solve)),
                         'node_median_s': float(np.median(in_node)),
                         'echo_median_s': float(np.median(echoes)),
                         'ratio_to_echo': float(np.median(times) / np.median(echoes))})
        return rows
    return _session(['-p', f'num_points:={num_points}'], work)


def large(size=500):
    """Plan N = T = ``size`` once; return its latency and the longest gap in state statuses."""
    def work(client):
        start, target = tasks.task('QSW->HSW', size)
        _switch_to(client, start, target)
        began = time.perf_counter()
        seconds, _ = client.plan_now(target)
        # Statuses keep coming until a few after the plan went out.
        client.wait(lambda: sum(s.name == interface.STATE_STATUS and t > began + seconds
                                for t, s in client.statuses) >= 3)
        states = [t for t, s in client.statuses
                  if s.name == interface.STATE_STATUS and t >= began - 2.0]
        return {'N': size, 'T': size, 'latency_s': seconds,
                'longest_state_gap_s': float(np.max(np.diff(states)))}
    return _session(['-p', f'num_points:={size}', '-p', f'num_steps:={size}'], work)


PROBE_WAIT = 5.0
"""Seconds the EventsExecutor probe waits for an answer, and for an exit after Ctrl-C."""


def events_executor():
    """
    Try rclpy's EventsExecutor where the nodes would need it; return what it did.

    In this process: a guard condition (how the planner's solver thread hands a plan back, and
    how rclpy's own Ctrl-C handler wakes an executor). As a process: the echo node on it, sent
    targets for PROBE_WAIT s, then Ctrl-C.
    """
    from rclpy.experimental import EventsExecutor
    from scope_ros.tools.bench.echo import EVENTS
    found = {}
    with Client() as ros:
        node = Node('scope_events_probe', context=ros.context)
        node.create_guard_condition(lambda: None).trigger()
        executor = EventsExecutor(context=ros.context)
        executor.add_node(node)
        try:
            executor.spin_once(timeout_sec=0.1)
            found['guard_condition'] = 'taken'
        except RuntimeError as error:
            found['guard_condition'] = f'RuntimeError: {error}'
        finally:
            executor.shutdown()
            node.destroy_node()
        client = ros.spin(LatencyClient(context=ros.context))
        ros.spin(client.receiver)
        echo = subprocess.Popen([sys.executable, '-m', 'scope_ros.tools.bench.echo', EVENTS],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            path = messages.shape_to_path(tasks.task('QSW->HSW', 20)[1], Header(frame_id='w'))
            began, found['sent'] = time.perf_counter(), 0
            while time.perf_counter() - began < PROBE_WAIT and not client.echoes:
                client.target_pub.publish(path)
                found['sent'] += 1
                client.wait(lambda: bool(client.echoes), timeout=0.05)
            found['answers'] = len(client.echoes)
            found['subscribed'] = client.target_pub.get_subscription_count() > 0
            echo.send_signal(signal.SIGINT)
            stopped = time.perf_counter()
            try:
                echo.wait(timeout=PROBE_WAIT)
                found['exit_after_ctrl_c_s'] = time.perf_counter() - stopped
            except subprocess.TimeoutExpired:
                found['exit_after_ctrl_c_s'] = None
        finally:
            if echo.poll() is None:
                echo.kill()
                echo.wait()
    return found


def events_markdown(found):
    """Return the EventsExecutor probe's findings as Markdown."""
    exit_s = found['exit_after_ctrl_c_s']
    return (f"rclpy's EventsExecutor (`rclpy.experimental`), tried here: a guard condition: "
            f"{found['guard_condition']}; the echo node on it (subscribed: "
            f"{found['subscribed']}) answered {found['answers']} of {found['sent']} targets "
            f'sent over up to {PROBE_WAIT:.0f} s; after Ctrl-C it '
            + (f'exited in {exit_s:.2f} s' if exit_s is not None
               else f'was still running {PROBE_WAIT:.0f} s later (killed)') + '.\n')


def markdown(rows, big):
    """Return the latency results as Markdown."""
    lines = ['| start -> target | requests | publish -> plan received: median / p95 / max (ms) '
             '| in the planner, target received -> plan sent: median (ms) '
             '| of which the solve, median (ms) | echo node, same targets: median (ms) '
             '| planner / echo |', '|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['task']} | {r['requests']} | {1e3 * r['median_s']:.2f} / "
                     f"{1e3 * r['p95_s']:.2f} / {1e3 * r['max_s']:.2f} "
                     f"| {1e3 * r['node_median_s']:.2f} | {1e3 * r['solve_median_s']:.3f} "
                     f"| {1e3 * r['echo_median_s']:.2f} | {r['ratio_to_echo']:.2f}x |")
    lines += ['', f"N = T = {big['N']}: publish -> plan received {1e3 * big['latency_s']:.0f} ms;"
              f" the planner's 1 Hz state status came at most {big['longest_state_gap_s']:.2f} s "
              'apart meanwhile (1 s plus the longest a callback held its executor).']
    return '\n'.join(lines) + '\n'
