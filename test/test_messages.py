"""Message conversions: the plan written as CDR bytes is the message built as objects."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from scope_ros.core import shapes
from scope_ros.ros import messages
from scope_ros.sim import tasks
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory

STAMP = 1_797_000_000_123_456_789


def as_arrays(msg):
    """Return a MultiDOFJointTrajectory's transforms (T, J, 7) and everything else."""
    transforms = np.array([[[t.translation.x, t.translation.y, t.translation.z, t.rotation.x,
                             t.rotation.y, t.rotation.z, t.rotation.w] for t in point.transforms]
                           for point in msg.points])
    rest = (msg.header, list(msg.joint_names),
            [(p.time_from_start, list(p.velocities), list(p.accelerations)) for p in msg.points])
    return transforms, rest


@pytest.mark.parametrize('space', ('2d', '3d'))
@pytest.mark.parametrize('build, write', [
    (messages.trajectory_to_msg, messages.trajectory_bytes),
    (messages.gripper_trajectory_to_msg, messages.gripper_trajectory_bytes)])
def test_the_plan_written_as_bytes_is_the_message_built_as_objects(space, build, write):
    start, target = tasks.task('QSW->HSW') if space == '2d' else tasks.task_3d('QSW->HSW tilted')
    trajectory = shapes.linear_interpolation(start, target, 7)
    header = Header(frame_id='table', stamp=messages.time_from_nanoseconds(STAMP))
    expected = as_arrays(build(trajectory, header, 0.35, 0.25))
    # rclpy's own deserializer reads the bytes back: the two must agree in every field.
    decoded = as_arrays(deserialize_message(write(trajectory, 'table', STAMP, 0.35, 0.25),
                                            MultiDOFJointTrajectory))
    assert decoded[1] == expected[1]
    # Quaternions from numpy's and math's sin and cos: a rounding apart at most.
    np.testing.assert_allclose(decoded[0], expected[0], rtol=0, atol=4e-16)


def test_a_large_plans_markers_are_a_bounded_picture():
    trajectory = shapes.linear_interpolation(*tasks.task('QSW->HSW', 300), 400)
    markers = messages.shapes_to_markers(trajectory, Header(frame_id='world'))
    strips = markers.markers[1:]
    assert len(strips) == messages.MAX_MARKER_SHAPES
    assert (strips[0].id, strips[-1].id) == (0, 399)
    assert all(len(m.points) == messages.MAX_MARKER_POINTS for m in strips)
    first = strips[0].points
    np.testing.assert_array_equal([[first[0].x, first[0].y], [first[-1].x, first[-1].y]],
                                  trajectory[0, [0, -1]])
