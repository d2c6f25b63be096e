"""What the planner node publishes, and how: its publishers and the messages of a plan."""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from scope_ros.planning.reports import Level
from scope_ros.ros import interface, messages
from scope_ros.ros.interface import LATCHED, RELIABLE
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

LEVELS = {Level.OK: DiagnosticStatus.OK, Level.WARN: DiagnosticStatus.WARN,
          Level.ERROR: DiagnosticStatus.ERROR}
"""The planner's levels as diagnostic_msgs' levels."""


class PlannerOutputs:
    """
    The planner's publishers: the plan (latched), the grippers' paths and waypoints, statuses.

    Parameters
    ----------
    node : rclpy.node.Node
        The planner node they belong to.

    """

    def __init__(self, node):
        self._node = node
        self.trajectory = node.create_publisher(
            MultiDOFJointTrajectory, interface.PLANNED_TRAJECTORY, LATCHED)
        self.grippers = node.create_publisher(
            MultiDOFJointTrajectory, interface.GRIPPER_TRAJECTORY, LATCHED)
        self.markers = node.create_publisher(MarkerArray, interface.PLANNED_SHAPES, LATCHED)
        self.waypoints = [node.create_publisher(PoseStamped, interface.waypoint_topic(side),
                                                RELIABLE) for side in interface.GRIPPERS]
        self.paths = [node.create_publisher(Path, interface.path_topic(side), LATCHED)
                      for side in interface.GRIPPERS]
        self.diagnostics = node.create_publisher(DiagnosticArray, interface.DIAGNOSTICS,
                                                 interface.REQUESTS)

    def plan(self, result, job, stamp_ns):
        """Publish a plan's messages stamped ``stamp_ns``; return when the plan went out."""
        step = job.settings.step_duration
        header = Header(frame_id=job.frame_id, stamp=messages.time_from_nanoseconds(stamp_ns))
        z = job.request.plane_z
        trajectory = result.trajectory
        # The plan first, written straight as its bytes: what waits on it waits least.
        self.trajectory.publish(messages.trajectory_bytes(
            trajectory, job.frame_id, stamp_ns, step, z))
        published = time.perf_counter()
        self.grippers.publish(messages.gripper_trajectory_bytes(
            trajectory, job.frame_id, stamp_ns, step, z))
        self.markers.publish(messages.shapes_to_markers(trajectory, header, z))
        for publisher, path in zip(self.paths, messages.gripper_paths(
                trajectory, job.frame_id, stamp_ns, int(round(step * 1e9)), z)):
            publisher.publish(path)
        return published

    def poses(self, job, stamp_ns, poses):
        """
        Publish where both grippers are to go (GripperPoses of one moment), stamped ``stamp_ns``.

        A plan's waypoint is stamped with the time it is due, a correction after the plan with
        the time it was sent: a follower tells which planned step a pose belongs to by its stamp.
        """
        header = Header(frame_id=job.frame_id, stamp=messages.time_from_nanoseconds(stamp_ns))
        for publisher, msg in zip(self.waypoints, messages.waypoint_msgs(
                poses, header, job.request.plane_z)):
            publisher.publish(msg)

    def status(self, name, report):
        """Publish a :class:`~scope_ros.planning.reports.Report` on /diagnostics."""
        status = messages.diagnostic_status(name, LEVELS[report.level], report.message,
                                            report.values,
                                            hardware_id=self._node.get_fully_qualified_name())
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self.diagnostics.publish(array)
