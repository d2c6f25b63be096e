"""
The package's ROS interface in one place: node names, topic names, QoS profiles, status names.

Every node and tool takes its names from here, so a tool that only sends a target (send_target)
loads rclpy's QoS module and no solver.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

PLANNER_NODE = 'scope_planner'
MOCK_GRIPPER_NODE = 'mock_gripper'

CURRENT_SHAPE = 'current_shape'
CURRENT_SHAPE_CLOUD = 'current_shape_cloud'
TARGET_SHAPE = 'target_shape'
PLANNED_TRAJECTORY = 'planned_trajectory'
GRIPPER_TRAJECTORY = 'gripper_trajectory'
PLANNED_SHAPES = 'planned_shapes'
DIAGNOSTICS = '/diagnostics'
LEFT_GRIPPER = 'left_gripper'
RIGHT_GRIPPER = 'right_gripper'
GRIPPERS = (LEFT_GRIPPER, RIGHT_GRIPPER)
"""The grippers holding node 0 and node N-1, in that order."""


def waypoint_topic(side):
    """Return the topic of one gripper's streamed waypoints."""
    return f'{side}/waypoint'


def path_topic(side):
    """Return the topic of one gripper's whole planned path (latched)."""
    return f'{side}/path'


CANCEL = '~/cancel'
"""The planner's service (std_srvs/Trigger) that stops the waypoint stream."""

RESET_CABLE_LENGTH = '~/reset_cable_length'
"""The planner's service (std_srvs/Trigger) after which the next current shape sets L."""


PLAN_STATUS = f'{PLANNER_NODE}: plan'
"""Name of the one diagnostic status each target gets."""

STATE_STATUS = f'{PLANNER_NODE}: state'
"""Name of the planner's 1 Hz state status."""

OUTCOME_STATUS = f'{PLANNER_NODE}: outcome'
"""One status per target once its plan has run and the cable settled: reached, closest or
gave up, with the observed final error."""

LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A plan that late subscribers need: reliable, transient local, the last one kept."""

RELIABLE = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
"""Waypoints and shapes."""

REQUESTS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
"""
Targets, and the statuses that answer them: every target gets one status, also in a burst.

A burst of 500 targets in one second arrives faster than the executor validates them (about a
millisecond each), so the queue holds them meanwhile: 1000 deep, reliable, on both the
subscriber and the publisher side (a writer keeping 10 overwrites what its reader has not yet
taken). Bounded rather than KEEP_ALL, so that a flood of large paths cannot take the memory.
"""
