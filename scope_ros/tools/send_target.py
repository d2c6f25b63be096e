"""
Send a target shape to the planner from the command line (``ros2 run scope_ros send_target``).

The target is a benchmark shape (placed as the benchmark places targets: shifted +0.1 m in x)
or a file of points, published once on ``target_shape`` as nav_msgs/Path. By default the command
waits for the planner's outcome on ``/diagnostics`` and exits 0 if the target was planned,
1 if it was refused, 2 if nobody answered in time.

Examples
--------
``ros2 run scope_ros send_target --shape HSW``
``ros2 run scope_ros send_target --file target.csv --frame-id table``

"""

import argparse
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Path
import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from scope_ros.core.blas import limit_blas_threads
from scope_ros.ros import interface, messages
from scope_ros.ros.interface import PLAN_STATUS, REQUESTS
from scope_ros.sim import tasks
from std_msgs.msg import Header


def load_points(path):
    """Read an (M, 2) or (M, 3) array of points from a text file (comma or space separated)."""
    with open(path, encoding='utf-8') as stream:
        text = stream.read().replace(',', ' ')
    rows = [line.split() for line in text.splitlines()
            if line.strip() and not line.lstrip().startswith('#')]
    try:
        points = np.array(rows, dtype=float)
    except ValueError as error:
        raise ValueError(f'{path}: every line must hold 2 or 3 numbers ({error})') from None
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f'{path}: every line must hold 2 or 3 numbers, x y [z]')
    return points


def parse_args(argv):
    """Parse the command line (ROS arguments removed)."""
    parser = argparse.ArgumentParser(prog='send_target', description=__doc__.split('\n')[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--shape', choices=tasks.SHAPE_NAMES, help='a benchmark shape')
    source.add_argument('--file', help='a text file of points, one "x y [z]" per line')
    parser.add_argument('--placement', default='target', choices=('target', 'start', 'none'),
                        help='placement of a benchmark shape (default: target)')
    parser.add_argument('--num-points', type=int, default=20,
                        help='nodes of a benchmark shape (default: 20)')
    parser.add_argument('--frame-id', default='world', help='frame of the target path')
    parser.add_argument('--z', type=float, default=0.0, help='z of 2D points (default: 0)')
    parser.add_argument('--topic', default=interface.TARGET_SHAPE,
                        help=f'topic (default: {interface.TARGET_SHAPE})')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='seconds to wait for a subscriber and for the outcome')
    parser.add_argument('--no-wait', action='store_true',
                        help='do not wait for the planner outcome on /diagnostics')
    return parser.parse_args(argv)


def target_points(args):
    """Return the target's points (M, 2 or 3) that the arguments ask for."""
    if args.shape:
        return tasks.benchmark_shape(args.shape, args.num_points, args.placement)
    return load_points(args.file)


class TargetSender(Node):
    """Publishes one target and collects the planner's outcome from /diagnostics."""

    def __init__(self, topic, **kwargs):
        super().__init__('send_target', **kwargs)
        self.publisher = self.create_publisher(Path, topic, REQUESTS)
        self.outcome = None
        self._sent = False
        self.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._on_diagnostics,
                                 REQUESTS)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if self._sent and self.outcome is None and status.name == PLAN_STATUS:
                self.outcome = status

    def send(self, path):
        """Publish the target path."""
        self._sent = True
        self.publisher.publish(path)


def _spin_until(node, condition, timeout):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return condition()


def main(argv=None):
    """Send one target; return 0 if planned, 1 if refused or invalid, 2 on timeout."""
    argv = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(argv)[1:])
    limit_blas_threads()
    try:
        points = target_points(args)
    except (OSError, ValueError) as error:
        print(f'send_target: {error}', file=sys.stderr)
        return 1
    rclpy.init(args=argv)
    node = TargetSender(args.topic)
    try:
        header = Header(frame_id=args.frame_id, stamp=node.get_clock().now().to_msg())
        path = messages.shape_to_path(points, header, args.z)
        if not _spin_until(node, lambda: node.publisher.get_subscription_count() > 0,
                           args.timeout):
            print(f'send_target: no subscriber on {node.publisher.topic_name} after '
                  f'{args.timeout:.0f} s', file=sys.stderr)
            return 2
        if not args.no_wait:
            # Let the /diagnostics subscription match before sending, so the outcome is seen.
            _spin_until(node, lambda: node.count_publishers(interface.DIAGNOSTICS) > 0,
                        args.timeout)
        node.send(path)
        print(f'send_target: sent {len(points)} points on {node.publisher.topic_name}')
        if args.no_wait:
            # Give reliable delivery a chance before the process exits.
            node.publisher.wait_for_all_acked(Duration(seconds=args.timeout))
            return 0
        if not _spin_until(node, lambda: node.outcome is not None, args.timeout):
            print('send_target: no outcome from the planner on /diagnostics', file=sys.stderr)
            return 2
        details = ', '.join(f'{kv.key}={kv.value}' for kv in node.outcome.values)
        print(f'send_target: {node.outcome.message} ({details})')
        return 0 if node.outcome.level == DiagnosticStatus.OK else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
