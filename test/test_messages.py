"""Message conversions: the plan written as CDR bytes is the message built as objects."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from scope_ros.core import shapes
from scope_ros.core.shapes import ShapeError
from scope_ros.ros import cdr, messages
from scope_ros.sim import tasks
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory

pytestmark = pytest.mark.numeric

STAMP = 1_797_000_000_123_456_789


def as_arrays(msg):
    """Return a MultiDOFJointTrajectory's transforms (T, J, 7) and everything else."""
    transforms = np.array([[[t.translation.x, t.translation.y, t.translation.z, t.rotation.x,
                             t.rotation.y, t.rotation.z, t.rotation.w] for t in point.transforms]
                           for point in msg.points])
    rest = (msg.header, list(msg.joint_names),
            [(p.time_from_start, list(p.velocities), list(p.accelerations)) for p in msg.points])
    return transforms, rest


@pytest.mark.parametrize('frame', ['t' * k for k in range(1, 9)])
@pytest.mark.parametrize('space', ('2d', '3d'))
@pytest.mark.parametrize('build, write', [
    (messages.trajectory_to_msg, messages.trajectory_bytes),
    (messages.gripper_trajectory_to_msg, messages.gripper_trajectory_bytes)])
def test_the_plan_written_as_bytes_is_the_message_built_as_objects(space, build, write, frame):
    # Frames of 1 to 8 characters put the first point's count on either side of an 8-byte
    # boundary: both layouts of the points are written.
    start, target = tasks.task('QSW->HSW') if space == '2d' else tasks.task_3d('QSW->HSW tilted')
    trajectory = shapes.linear_interpolation(start, target, 7)
    header = Header(frame_id=frame, stamp=messages.time_from_nanoseconds(STAMP))
    expected = as_arrays(build(trajectory, header, 0.35, 0.25))
    # rclpy's own deserializer reads the bytes back: the two must agree in every field.
    decoded = as_arrays(deserialize_message(write(trajectory, frame, STAMP, 0.35, 0.25),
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


@pytest.mark.parametrize('frames', [
    [''] * 7, ['world'] * 7, ['', 'ab', 'world', '', 'x', 'cam', ''], ['w'], [],
    ['abc'] * 3 + [''] * 2, ['\u00e9t\u00e9'] * 4, ['ab', 'cd', 'ab', 'ef'],
], ids=['empty', 'the path frame', 'mixed', 'one pose', 'no pose', 'two lengths', 'utf-8',
        'one length, other frames'])
def test_a_path_read_from_its_bytes_is_the_path_rclpy_serialized(frames):
    rng = np.random.default_rng(len(frames))
    points = rng.normal(0.0, 10.0, (len(frames), 3))
    path = messages.shape_to_path(points.reshape(-1, 3), Header(frame_id='cam'))
    for pose, frame in zip(path.poses, frames):
        pose.header = Header(frame_id=frame)
    frame_id, pose_frames, read = cdr.path(serialize_message(path))
    assert frame_id == 'cam' and pose_frames == frames
    np.testing.assert_array_equal(read, messages.path_to_points(path))


def test_a_large_path_is_read_at_once_and_bad_bytes_are_refused():
    points = np.random.default_rng(0).normal(size=(100_000, 3))
    path = messages.shape_to_path(points, Header(frame_id='world'))
    data = serialize_message(path)
    shape = messages.shape_from_path_bytes(data, 'current shape')
    assert shape.frame_id == 'world' and cdr.path_count(data) == 100_000
    np.testing.assert_array_equal(shape.points, messages.path_to_points(path))
    for bad in (data[:-8], data[:40], b'\x00\x00\x00\x00' + data[4:], data + b'\x01'):
        with pytest.raises(ShapeError, match='current shape cannot be read as a nav_msgs/Path'):
            messages.shape_from_path_bytes(bad, 'current shape')
    path.poses[3].header = Header(frame_id='camera')
    with pytest.raises(ShapeError, match="current shape pose 3 is in frame 'camera'"):
        messages.shape_from_path_bytes(serialize_message(path), 'current shape')
