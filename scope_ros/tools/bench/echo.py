"""
The latency floor (``benchmark --ros-latency``): an rclpy node that only echoes a Path.

It subscribes ``target_shape`` as the planner does (the same QoS, taken as bytes) and publishes
what came, unchanged, on ``echo_shape`` with the QoS of the planner's plans, from its own
process on the same executor and runner: what a target costs over DDS through an rclpy node
that does nothing, against which the planner's latency is compared in the same run.
"""

import sys

from nav_msgs.msg import Path
from rclpy.node import Node
from scope_ros.ros import interface, runner

ECHO = 'echo_shape'
"""Where the echo node publishes what it received."""


class EchoNode(Node):
    """Publishes every target it receives, unchanged, on ``echo_shape``."""

    def __init__(self, **kwargs):
        super().__init__('scope_echo', **kwargs)
        self.publisher = self.create_publisher(Path, ECHO, interface.LATCHED)
        self.create_subscription(Path, interface.TARGET_SHAPE, self.publisher.publish,
                                 interface.REQUESTS, raw=True)


EVENTS = '--events-executor'
"""The option that spins the echo node on rclpy's EventsExecutor instead (to measure it)."""


def main(args=None):
    """Run the echo node until shut down (on the EventsExecutor with ``--events-executor``)."""
    args = list(sys.argv if args is None else args)
    if EVENTS in args:
        args.remove(EVENTS)
        from rclpy.experimental import EventsExecutor
        return runner.run(EchoNode, args, EventsExecutor)
    return runner.run(EchoNode, args)


if __name__ == '__main__':
    sys.exit(main())
