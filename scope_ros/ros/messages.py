"""
Conversions between numpy shapes and ROS messages (message packages only, no node).

Shapes are (N, d) arrays and trajectories (T, N, d); in 2D the messages carry ``plane_z`` as z.
Orientations point a frame's x axis along the cable (a tangent or an end segment): yaw about z,
then pitch; in 2D that is a yaw-only quaternion.
"""

import functools
import math

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Transform, Twist, Vector3
from nav_msgs.msg import Path
import numpy as np
from scope_ros.core import motion, shapes
from scope_ros.core.poses import direction_quaternions, GripperPoses
from scope_ros.core.request import FramedShape
from scope_ros.core.shapes import Fault, ShapeError
from scope_ros.ros import cdr
from scope_ros.ros.interface import LEFT_GRIPPER, RIGHT_GRIPPER
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

NANOSECONDS = 1_000_000_000
FLOAT32 = PointField.FLOAT32

MAX_MARKER_SHAPES = 50
"""Shapes a plan's RViz markers show at the most."""

MAX_MARKER_POINTS = 100
"""Points each marker strip shows at the most."""


def direction_to_quaternion(direction):
    """
    Return the quaternion turning the x axis onto ``direction`` (2 or 3 components), no roll.

    Yaw about z, then pitch about the new y axis (positive pitch tilts x down, ROS's REP 103).
    """
    v = np.zeros(3)
    v[:len(direction)] = direction
    yaw = math.atan2(v[1], v[0])
    pitch = -math.atan2(v[2], math.hypot(v[0], v[1]))
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    return Quaternion(x=-sy * sp, y=cy * sp, z=sy * cp, w=cy * cp)


def quaternion_to_direction(q):
    """Return the unit vector (3,) that a quaternion turns the x axis onto."""
    return np.array([1.0 - 2.0 * (q.y * q.y + q.z * q.z), 2.0 * (q.x * q.y + q.w * q.z),
                     2.0 * (q.x * q.z - q.w * q.y)])


def quaternion_to_yaw(q):
    """Return the yaw (rad) of a quaternion's rotation, its rotation about z."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def to_duration(seconds):
    """Return a builtin_interfaces/Duration of ``seconds``."""
    nanoseconds = int(round(seconds * NANOSECONDS))
    return Duration(sec=nanoseconds // NANOSECONDS, nanosec=nanoseconds % NANOSECONDS)


def duration_seconds(duration):
    """Return a builtin_interfaces/Duration in seconds."""
    return duration.sec + duration.nanosec / NANOSECONDS


def time_from_nanoseconds(nanoseconds):
    """Return a builtin_interfaces/Time at ``nanoseconds``."""
    nanoseconds = int(nanoseconds)
    return Time(sec=nanoseconds // NANOSECONDS, nanosec=nanoseconds % NANOSECONDS)


def time_nanoseconds(stamp):
    """Return a builtin_interfaces/Time in nanoseconds."""
    return stamp.sec * NANOSECONDS + stamp.nanosec


def path_to_points(path):
    """Return the positions of a nav_msgs/Path as an (M, 3) array."""
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                     for p in path.poses], dtype=float).reshape(-1, 3)


def cloud_to_points(cloud, name='current shape cloud'):
    """
    Return the points of a sensor_msgs/PointCloud2 with float32 x, y, z fields as (M, 3).

    Decoded with numpy from the byte buffer (sensor_msgs_py is not on PyPI): a structured
    dtype over ``point_step`` with the fields' offsets; 50,000 points in about a millisecond.

    Raises
    ------
    scope_ros.core.shapes.ShapeError
        When x, y or z is missing or not a single float32, or the data is big endian or short.

    """
    fields = {field.name: field for field in cloud.fields}
    offsets = []
    for axis in 'xyz':
        field = fields.get(axis)
        if field is None or field.datatype != FLOAT32 or field.count != 1:
            raise ShapeError(f"{name} has no single float32 field '{axis}' (fields: "
                             f"{', '.join(sorted(fields)) or 'none'})", Fault.UNREADABLE)
        offsets.append(field.offset)
    if cloud.is_bigendian:
        raise ShapeError(f'{name} is big endian: only little-endian clouds are read',
                         Fault.UNREADABLE)
    count = cloud.width * cloud.height
    if len(cloud.data) < count * cloud.point_step or cloud.point_step < max(offsets) + 4:
        raise ShapeError(f'{name} holds {len(cloud.data)} bytes, too few for {count} points '
                         f'of {cloud.point_step} bytes', Fault.UNREADABLE)
    dtype = np.dtype({'names': ['x', 'y', 'z'], 'formats': ['<f4'] * 3, 'offsets': offsets,
                      'itemsize': cloud.point_step})
    points = np.frombuffer(cloud.data, dtype=dtype, count=count)
    return np.column_stack([points['x'], points['y'], points['z']]).astype(float)


def points_to_cloud(points, header):
    """Return points (M, 3) as a PointCloud2 with float32 x, y, z (12 bytes a point)."""
    data = np.ascontiguousarray(points, dtype='<f4')
    return PointCloud2(header=header, height=1, width=len(data), is_bigendian=False,
                       point_step=12, row_step=12 * len(data), is_dense=True,
                       fields=[PointField(name=axis, offset=4 * k, datatype=FLOAT32, count=1)
                               for k, axis in enumerate('xyz')],
                       data=data.tobytes())


def observed_shape(observation):
    """Return a received current shape (a Path's bytes, or a tracker's cloud) as points."""
    msg = observation.message
    if observation.from_tracker:
        return FramedShape(msg.header.frame_id, cloud_to_points(msg))
    return shape_from_path_bytes(msg, 'current shape')


def point_count(msg):
    """Return how many points a received current shape (Path bytes or a cloud) holds."""
    return msg.width * msg.height if isinstance(msg, PointCloud2) else cdr.path_count(msg)


def check_pose_frames(frame, pose_frames, name):
    """
    Refuse a Path with a pose in another frame than its header's (empty: the header's).

    Such a pose's position would be mixed up with the others'.

    Raises
    ------
    scope_ros.core.shapes.ShapeError
        Naming the first such pose and both frames.

    """
    for i, own in enumerate(pose_frames):
        if own and own != frame:
            raise ShapeError(f"{name} pose {i} is in frame '{own}' but the path in '{frame}': "
                             "every pose must be in the path's frame (or leave it empty)",
                             Fault.FRAME)


def shape_from_path_bytes(data, name):
    """
    Return the FramedShape of a nav_msgs/Path's CDR bytes, its pose frames checked.

    Raises
    ------
    scope_ros.core.shapes.ShapeError
        If the bytes are not a Path, or a pose is in another frame (:func:`check_pose_frames`).

    """
    try:
        frame_id, pose_frames, points = cdr.path(data)
    except (cdr.CDRError, UnicodeDecodeError) as error:
        raise ShapeError(f'{name} cannot be read as a nav_msgs/Path: {error}',
                         Fault.UNREADABLE) from None
    check_pose_frames(frame_id, pose_frames, name)
    return FramedShape(frame_id, points)


def _xyz(point, plane_z):
    return (float(point[0]), float(point[1]),
            float(point[2]) if len(point) > 2 else float(plane_z))


def shape_to_path(shape, header, plane_z=0.0):
    """Return a nav_msgs/Path through a shape (N, d); poses face along the cable's tangent."""
    return Path(header=header, poses=[
        pose_msg(point, quaternion, header, plane_z) for point, quaternion in zip(
            shape, direction_quaternions(shapes.tangents(shape)))])


def _transform(point, direction, plane_z):
    x, y, z = _xyz(point, plane_z)
    return Transform(translation=Vector3(x=x, y=y, z=z),
                     rotation=direction_to_quaternion(direction))


def _pose_transform(point, quaternion, plane_z):
    x, y, z = _xyz(point, plane_z)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    return Transform(translation=Vector3(x=x, y=y, z=z),
                     rotation=Quaternion(x=qx, y=qy, z=qz, w=qw))


@functools.lru_cache(maxsize=16)
def node_joint_names(num_points):
    """Joint names of the cable's nodes in a planned trajectory: node_0 .. node_{N-1}."""
    return tuple(f'node_{i}' for i in range(num_points))


def trajectory_to_msg(trajectory, header, step_duration, plane_z=0.0):
    """
    Return the whole plan (T, N, d) as a MultiDOFJointTrajectory, one joint per node.

    Point t holds every node's position (orientation: the cable's tangent) and
    ``time_from_start = t * step_duration``.
    """
    msg = MultiDOFJointTrajectory(header=header,
                                  joint_names=list(node_joint_names(trajectory.shape[1])))
    for t, shape in enumerate(trajectory):
        msg.points.append(MultiDOFJointTrajectoryPoint(
            transforms=[_transform(p, tangent, plane_z)
                        for p, tangent in zip(shape, shapes.tangents(shape))],
            time_from_start=to_duration(t * step_duration)))
    return msg


def _in_space(points, plane_z):
    """Return points (..., d) as (..., 3): in 2D at z = plane_z."""
    points = np.asarray(points, dtype=float)
    if points.shape[-1] == 3:
        return points
    return np.concatenate([points, np.full(points.shape[:-1] + (1,), float(plane_z))], axis=-1)


def _times_ns(count, step_duration):
    return [int(round(t * step_duration * NANOSECONDS)) for t in range(count)]


def trajectory_bytes(trajectory, frame_id, stamp_ns, step_duration, plane_z=0.0):
    """
    Return :func:`trajectory_to_msg`'s message serialized, built from the arrays (fast).

    The same message, byte for byte but for CDR's padding (tested by deserializing it).
    """
    return cdr.multidof_trajectory(stamp_ns, frame_id, node_joint_names(trajectory.shape[1]),
                                   _in_space(trajectory, plane_z),
                                   direction_quaternions(shapes.tangents(trajectory)),
                                   _times_ns(len(trajectory), step_duration))


def gripper_trajectory_bytes(trajectory, frame_id, stamp_ns, step_duration, plane_z=0.0):
    """Return :func:`gripper_trajectory_to_msg`'s message serialized, built from the arrays."""
    poses = GripperPoses.of(trajectory)
    return cdr.multidof_trajectory(stamp_ns, frame_id, [LEFT_GRIPPER, RIGHT_GRIPPER],
                                   _in_space(poses.positions, plane_z), poses.quaternions,
                                   _times_ns(len(trajectory), step_duration),
                                   motion.gripper_velocities(trajectory, step_duration))


def trajectory_from_msg(msg, dimension=2):
    """Return the shapes (T, N, d) and times (T,) of a planned-trajectory message."""
    trajectory = np.array(
        [[[tf.translation.x, tf.translation.y, tf.translation.z][:dimension]
          for tf in point.transforms] for point in msg.points], dtype=float)
    times = np.array([duration_seconds(p.time_from_start) for p in msg.points])
    return trajectory, times


def gripper_trajectory_to_msg(trajectory, header, step_duration, plane_z=0.0):
    """Return the grippers' plan as a MultiDOFJointTrajectory: left_gripper, right_gripper."""
    poses = GripperPoses.of(trajectory)
    velocities = motion.gripper_velocities(trajectory, step_duration)
    msg = MultiDOFJointTrajectory(header=header, joint_names=[LEFT_GRIPPER, RIGHT_GRIPPER])
    for t in range(trajectory.shape[0]):
        msg.points.append(MultiDOFJointTrajectoryPoint(
            transforms=[_pose_transform(poses.positions[t, j], poses.quaternions[t, j],
                                        plane_z) for j in range(2)],
            velocities=[Twist(linear=Vector3(x=v[0], y=v[1], z=v[2]),
                              angular=Vector3(x=v[3], y=v[4], z=v[5]))
                        for v in velocities[t].tolist()],
            time_from_start=to_duration(t * step_duration)))
    return msg


def pose_msg(position, quaternion, header, plane_z=0.0):
    """Return a position (d,) and a quaternion (4,: x, y, z, w) as a PoseStamped."""
    x, y, z = _xyz(position, plane_z)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    msg = PoseStamped(header=header)
    msg.pose = Pose(position=Point(x=x, y=y, z=z),
                    orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))
    return msg


def waypoint_msgs(poses, header, plane_z=0.0):
    """Return both grippers' poses (GripperPoses of one moment) as PoseStampeds, left first."""
    return [pose_msg(poses.positions[j], poses.quaternions[j], header, plane_z)
            for j in range(2)]


def gripper_paths(trajectory, frame_id, stamp_ns, step_ns, plane_z=0.0):
    """
    Return each gripper's planned poses as a nav_msgs/Path, one pose per step at its due time.

    Pose k of a gripper is stamped ``stamp_ns + k * step_ns``, its x axis along the end segment
    it clamps (as the waypoints are); the Paths are stamped ``stamp_ns``.

    Returns
    -------
    tuple of nav_msgs/Path
        ``(left gripper's, right gripper's)``.

    """
    poses = GripperPoses.of(trajectory)
    header = Header(frame_id=frame_id, stamp=time_from_nanoseconds(stamp_ns))
    due = [Header(frame_id=frame_id, stamp=time_from_nanoseconds(stamp_ns + k * step_ns))
           for k in range(len(trajectory))]
    return tuple(Path(header=header, poses=[
        pose_msg(poses.positions[k, j], poses.quaternions[k, j], due[k], plane_z)
        for k in range(len(trajectory))]) for j in range(2))


def _evenly(count, most):
    """Return up to ``most`` indices of ``count``, evenly spread, first and last included."""
    return np.unique(np.round(np.linspace(0, count - 1, min(count, most))).astype(int))


def shapes_to_markers(trajectory, header, plane_z=0.0, namespace='scope_plan',
                      max_shapes=MAX_MARKER_SHAPES, max_points=MAX_MARKER_POINTS):
    """
    Return a MarkerArray with one LINE_STRIP per planned shape, red (start) to blue (target).

    The first marker is a DELETEALL so that a shorter plan leaves no stale strips in RViz. A
    large plan shows ``max_shapes`` of its shapes, each by ``max_points`` of its nodes (evenly
    spread, the ends kept): a picture for RViz, not the plan (that is planned_trajectory), and
    one built in milliseconds at any size.
    """
    markers = MarkerArray(markers=[Marker(header=header, ns=namespace,
                                          action=Marker.DELETEALL)])
    last = max(trajectory.shape[0] - 1, 1)
    nodes = _evenly(trajectory.shape[1], max_points)
    for t in _evenly(trajectory.shape[0], max_shapes):
        shape = trajectory[t, nodes]
        t = int(t)
        s = t / last
        marker = Marker(header=header, ns=namespace, id=t, type=Marker.LINE_STRIP,
                        action=Marker.ADD)
        marker.pose.orientation.w = 1.0
        marker.scale.x = 0.004
        marker.color = ColorRGBA(r=1.0 - s, g=0.2, b=s, a=1.0)
        marker.points = [Point(x=x, y=y, z=z) for x, y, z in
                         (_xyz(p, plane_z) for p in shape)]
        markers.markers.append(marker)
    return markers


def diagnostic_status(name, level, message, values=(), hardware_id=''):
    """Return a DiagnosticStatus of a level (``DiagnosticStatus.OK`` ...), with key-value pairs."""
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=str(v)) for k, v in values])
