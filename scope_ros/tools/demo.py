"""
The demo (``make demo``; ``ros2 run scope_ros demo``): the closed loop over real DDS.

Starts the planner and the mock gripper as separate processes (their installed executables,
found as ``ros2 run`` finds them), sends a benchmark target with ``send_target``, watches the
cable on ``current_shape`` until the plan's time is over and the cable is at rest, prints a
summary (executed vs planned, final vs target) and writes a figure. By default the planner uses
``scope_physical`` and the mock an elastic rod; ``--method scope`` shows the paper's SCOPE.
"""

import argparse
import os
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from scope_ros.core import shapes
from scope_ros.core.blas import limit_blas_threads
from scope_ros.planning.methods import Method
from scope_ros.ros import interface, messages
from scope_ros.ros.interface import LATCHED, PLAN_STATUS, RELIABLE, STATE_STATUS
from scope_ros.sim import tasks
from scope_ros.sim.cables import CABLE_MODELS
from scope_ros.tools import figures
from scope_ros.tools.processes import Client, config_file, executable, Processes
from trajectory_msgs.msg import MultiDOFJointTrajectory


class Monitor(Node):
    """Watches the plan, the planner's outcome and the cable's shape (stamped)."""

    def __init__(self, **kwargs):
        super().__init__('scope_demo_monitor', **kwargs)
        self.shapes = []                    # (stamp ns, shape (N, 2)) as the mock publishes
        self.plan = None
        self.plan_end_ns = None
        self.plan_stamp_ns = None
        self.outcome = None
        self.seen_shape = threading.Event()
        self.ready = threading.Event()
        self.settled = threading.Event()
        self.planned = threading.Event()
        self.create_subscription(Path, interface.CURRENT_SHAPE, self._on_shape,
                                 qos_profile_sensor_data)
        self.create_subscription(MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY,
                                 self._on_plan, LATCHED)
        self.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._on_diagnostics,
                                 RELIABLE)

    @property
    def shape(self):
        """Return the last shape the mock published."""
        return self.shapes[-1][1]

    def _on_shape(self, msg):
        stamp = messages.time_nanoseconds(msg.header.stamp)
        shape = messages.path_to_points(msg)[:, :2]
        previous = self.shapes[-1][1] if self.shapes else None
        self.shapes.append((stamp, shape))
        self.seen_shape.set()
        # Settled: the grippers are at the plan's last poses and the cable is at rest. A
        # MuJoCo cable's ends are held by stiff constraints (within about 1e-5 m) and it comes
        # to rest asymptotically: ends within REST_ENDS, and no node moving more than
        # REST_MOTION between two shapes (the quasi-static models publish equal ones).
        if (self.plan is not None and stamp > self.plan_end_ns
                and np.allclose(shape[[0, -1]], self.plan[-1][[0, -1]], rtol=0, atol=REST_ENDS)
                and previous is not None
                and np.abs(previous - shape).max() <= REST_MOTION):
            self.settled.set()

    def _on_plan(self, msg):
        self.plan, times = messages.trajectory_from_msg(msg)
        self.plan_stamp_ns = messages.time_nanoseconds(msg.header.stamp)
        self.plan_end_ns = self.plan_stamp_ns + int(times[-1] * 1e9)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == PLAN_STATUS:
                self.outcome = status
                self.planned.set()
            elif status.name == STATE_STATUS and status.message == 'ready':
                # The planner has a current shape, and its statuses reach this node.
                self.ready.set()

    def executed(self, step_ns):
        """
        Return the cable's shape at every planned step, (T, N, 2).

        For step k, the last shape published before step k + 1 was due (the grippers head for
        step k during slot k); for the last step, where the cable came to rest.
        """
        out = []
        for k in range(len(self.plan)):
            due = self.plan_stamp_ns + (k + 1) * step_ns
            before = [shape for stamp, shape in self.shapes if stamp <= due]
            out.append(before[-1] if before else self.shapes[0][1])
        out[-1] = self.shape                # the last step: where the cable came to rest
        return np.array(out)


REST_ENDS = 1e-4
"""How close (m) the cable's ends must be to the plan's last ones for it to count as there."""

REST_MOTION = 1e-6
"""Largest node motion (m) between two published shapes of a cable at rest."""


def parse_args(argv):
    """Parse the demo's command line."""
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.split('\n')[0])
    parser.add_argument('--task', default='QSW->HSW', choices=tuple(tasks.TASKS))
    parser.add_argument('--step-duration', type=float, default=0.2,
                        help='seconds per planned step (default: 0.2)')
    parser.add_argument('--output-dir', default='output', help='where the figure and logs go')
    parser.add_argument('--timeout', type=float, default=60.0, help='seconds to wait in all')
    parser.add_argument('--method', default='scope_physical', choices=[m.value for m in Method],
                        help="the planner's method (default scope_physical; scope: the paper's)")
    parser.add_argument('--cable-model', default='elastic_rod', choices=tuple(CABLE_MODELS),
                        help="the mock gripper's cable (default elastic_rod)")
    parser.add_argument('--tolerance', type=float, default=1e-3,
                        help="largest node distance (m) between the plan's last shape and "
                        'where the cable came to rest that counts as following the plan')
    return parser.parse_args(argv)


def run(args):
    """Run the demo; return 0 when the cable came to rest where the plan said."""
    os.makedirs(args.output_dir, exist_ok=True)
    start_name, target_name = tasks.TASKS[args.task]
    target = tasks.benchmark_shape(target_name, 20, 'target')
    with Client() as ros, Processes(args.output_dir) as processes:
        monitor = ros.spin(Monitor(context=ros.context))
        began = time.monotonic()
        # A physical method plans best from the angle guide; the others as the paper does.
        guide = 'angle' if Method(args.method).capabilities.physical else 'linear'
        processes.start('planner', [
            '--ros-args', '--params-file', config_file('planner.yaml'),
            '-p', f'step_duration:={args.step_duration}', '-p', f'method:={args.method}',
            '-p', f'guide:={guide}'])
        processes.start('mock_gripper', [
            '--ros-args', '--params-file', config_file('mock_gripper.yaml'),
            '-p', f'initial_shape:={start_name}', '-p', 'initial_placement:=start',
            '-p', f'cable_model:={args.cable_model}'])
        print(f'demo: planner ({args.method}) and mock_gripper ({args.cable_model}) started '
              f'(logs in {args.output_dir}/); task {args.task}')
        if not monitor.seen_shape.wait(args.timeout):
            print('demo: no current_shape from the mock gripper', file=sys.stderr)
            return 1
        if not monitor.ready.wait(args.timeout):
            print('demo: the planner never said it was ready', file=sys.stderr)
            return 1
        sent = subprocess.run([executable('send_target'), '--shape', target_name,
                               '--timeout', str(args.timeout)],
                              capture_output=True, text=True, timeout=args.timeout + 10)
        print(sent.stdout.strip() or sent.stderr.strip())
        if sent.returncode != 0 or not monitor.planned.wait(args.timeout):
            print(f'demo: the target was not planned: {sent.stderr.strip()}', file=sys.stderr)
            return 1
        sent_at = time.monotonic()
        settled = monitor.settled.wait(max(args.timeout - (sent_at - began), 1.0))
        executed_for = time.monotonic() - sent_at
        return _summarise(args, monitor, target, settled, executed_for)


def _summarise(args, monitor, target, settled, executed_for):
    values = {kv.key: kv.value for kv in monitor.outcome.values}
    plan = monitor.plan
    final = monitor.shape
    executed = monitor.executed(int(round(args.step_duration * 1e9)))
    along = np.linalg.norm(executed - plan, axis=-1)
    mean_error, max_error = shapes.shape_error(final, target)
    planned_final = shapes.shape_error(final, plan[-1])
    cable_length = float(values.get('cable_length_m', shapes.length(plan[0])))
    length_errors = shapes.length_error(plan, cable_length)
    figure = figures.save_plan_figure(
        os.path.join(args.output_dir, 'demo_plan.png'), plan,
        f'{args.task}: {args.method} plan (N={plan.shape[1]}, T={plan.shape[0]}) and where '
        f'the {args.cable_model} cable came to rest', executed=final)
    compiled = values.get('compiled') == 'True'
    followed = settled and planned_final[1] <= args.tolerance
    level = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN'}.get(
        monitor.outcome.level, 'ERROR')
    print('\n=== scope_ros demo summary ===')
    print(f'task                      {args.task}  (N = {plan.shape[1]}, T = {plan.shape[0]}); '
          f'{args.method} on a {args.cable_model} cable')
    print(f'planner outcome           {monitor.outcome.message} ({level})')
    print(f'solve time                {1e3 * float(values["solve_time_s"]):.3g} ms'
          f' ({values.get("solve_path", "?")})'
          f'{"  (first plan: includes compiling the problem)" if compiled else ""}')
    print(f'max length error          {100 * np.max(length_errors):.2f} cm '
          f'(cable {100 * cable_length:.2f} cm)')
    print(f'smoothness S              {shapes.smoothness(plan):.5f} m^2')
    print(f'executed vs planned       mean {1e3 * along.mean():.3f} mm, max '
          f'{1e3 * along.max():.3f} mm over the steps; at rest {1e3 * planned_final[0]:.3f} mm '
          f'from the last planned shape ({"followed" if followed else "NOT followed"} within '
          f'{1e3 * args.tolerance:.1f} mm)')
    print(f'final vs target           mean {1e3 * mean_error:.3f} mm, max {1e3 * max_error:.3f} mm'
          f' (predicted {1e3 * float(values.get("predicted_final_error_m", "nan")):.3f} mm)')
    print(f'execution                 {executed_for:.1f} s over DDS '
          f'(step_duration {args.step_duration} s)')
    print(f'figure                    {figure}')
    return 0 if followed else 1


def main(argv=None):
    """Run the demo from the command line."""
    limit_blas_threads()
    return run(parse_args(sys.argv[1:] if argv is None else argv))


if __name__ == '__main__':
    sys.exit(main())
