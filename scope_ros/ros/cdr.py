"""
ROS messages written straight as their serialized bytes (CDR, little endian), from arrays.

A plan of T shapes of N nodes is T * N Transform messages; building them as rclpy objects
costs about 10 ms at N = T = 20 and seconds at 500 x 500, most of a plan's latency. Written
as CDR with numpy, the same message costs a few hundred microseconds, and rclpy publishes the
bytes as they are (``Publisher.publish(bytes)``). The tests check every byte against
``rclpy.serialization.serialize_message`` of the same message built as objects.

CDR (XCDR1, as ROS 2's DDS middlewares use): a 4-byte encapsulation header (CDR little
endian), then each primitive aligned to its own size relative to the data's start; a string is
its length with the terminating NUL as uint32, the bytes, the NUL; a sequence its count as
uint32, then its elements.
"""

import functools

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR, little endian, no options."""


def point_dtype(joints):
    """Return the numpy dtype of a MultiDOFJointTrajectoryPoint with ``joints`` transforms."""
    return np.dtype([('count', '<u4'), ('pad', '<u4'), ('transforms', '<f8', (joints, 7)),
                     ('velocities', '<u4'), ('accelerations', '<u4'), ('sec', '<i4'),
                     ('nanosec', '<u4')])


class Writer:
    """Appends CDR fields to a byte buffer, keeping each aligned."""

    def __init__(self):
        self._parts = [ENCAPSULATION]
        self._size = 0                       # bytes of data after the encapsulation

    @property
    def offset(self):
        """Return the bytes written after the encapsulation (what alignment counts from)."""
        return self._size

    def _align(self, alignment):
        pad = -self._size % alignment
        if pad:
            self._parts.append(b'\x00' * pad)
            self._size += pad

    def raw(self, data, alignment):
        """Append bytes that start at the given alignment."""
        self._align(alignment)
        self._parts.append(data)
        self._size += len(data)

    def uint32(self, value):
        """Append an unsigned 32-bit integer (a sequence's count, a string's length ...)."""
        self.raw(int(value).to_bytes(4, 'little'), 4)

    def int32(self, value):
        """Append an int32."""
        self.raw(int(value).to_bytes(4, 'little', signed=True), 4)

    def string(self, text):
        """Append a string: its length with the NUL, its UTF-8 bytes, the NUL."""
        data = text.encode('utf-8') + b'\x00'
        self.uint32(len(data))
        self.raw(data, 1)

    def header(self, stamp_ns, frame_id):
        """Append a std_msgs/Header."""
        self.int32(stamp_ns // 1_000_000_000)
        self.uint32(stamp_ns % 1_000_000_000)
        self.string(frame_id)

    def float64s(self, values):
        """Append the doubles of an array of any shape, in C order, aligned to 8."""
        self.raw(np.ascontiguousarray(values, dtype='<f8').tobytes(), 8)

    def serialized(self):
        """Return the serialized message."""
        return b''.join(self._parts)


def point_dtype_with_velocities(joints):
    """
    Return the dtype of a point with velocities that starts 4 bytes past an 8-byte boundary.

    Its count, its transforms (now 8-aligned), the velocities' count, 4 bytes of padding, the
    velocities (J x 6 doubles), the accelerations' count and its time: 104 J + 24 bytes, so
    the next point starts 4 past a boundary too.
    """
    return np.dtype([('count', '<u4'), ('transforms', '<f8', (joints, 7)),
                     ('vcount', '<u4'), ('pad', '<u4'), ('velocities', '<f8', (joints, 6)),
                     ('accelerations', '<u4'), ('sec', '<i4'), ('nanosec', '<u4')])


def multidof_trajectory(stamp_ns, frame_id, joint_names, translations, rotations, times_ns,
                        velocities=None):
    """
    Return a trajectory_msgs/MultiDOFJointTrajectory as CDR bytes.

    Parameters
    ----------
    stamp_ns : int
        The header's stamp.
    frame_id : str
        The header's frame.
    joint_names : sequence of str
        J names.
    translations : numpy.ndarray, shape (T, J, 3)
        Each point's transforms' translations.
    rotations : numpy.ndarray, shape (T, J, 4)
        Their rotations as quaternions (x, y, z, w).
    times_ns : sequence of int
        Each point's time_from_start.
    velocities : numpy.ndarray, shape (T, J, 6), optional
        Each point's velocities (linear, then angular), as geometry_msgs/Twist.

    """
    if velocities is not None:
        return _with_velocities(stamp_ns, frame_id, joint_names, translations, rotations,
                                times_ns, velocities)
    writer, transforms, times_ns = _trajectory_head(stamp_ns, frame_id, joint_names,
                                                    translations, rotations, times_ns)
    if len(transforms) == 0:
        return writer.serialized()
    joints = transforms.shape[1]
    # A point is its transforms' count, its J x 7 doubles (8-aligned), two empty sequences
    # and its time: 56 J + 20 bytes, +4 of padding before the doubles when the count is
    # 8-aligned. After the first point every count is 8-aligned, so the rest are one array.
    first = 0
    if writer.offset % 8:                     # the first count is 4 past an 8-boundary
        writer.uint32(joints)
        writer.float64s(transforms[0])
        for value in (0, 0):
            writer.uint32(value)
        writer.int32(times_ns[0] // 1_000_000_000)
        writer.uint32(times_ns[0] % 1_000_000_000)
        first = 1
    points = np.zeros(len(transforms) - first, point_dtype(joints))
    points['count'] = joints
    points['transforms'] = transforms[first:]
    points['sec'] = times_ns[first:] // 1_000_000_000
    points['nanosec'] = times_ns[first:] % 1_000_000_000
    writer.raw(points.tobytes(), 8)
    return writer.serialized()


@functools.lru_cache(maxsize=32)
def _strings(names, phase):
    """Return a sequence's strings as CDR bytes, written from an offset of ``phase`` mod 4."""
    # A plan's joint names are the same for every plan of its size: written once, not per plan.
    writer = Writer()
    writer.raw(b'\x00' * phase, 1)
    for name in names:
        writer.string(name)
    return writer.serialized()[len(ENCAPSULATION) + phase:]


def _trajectory_head(stamp_ns, frame_id, joint_names, translations, rotations, times_ns):
    """Start a trajectory's bytes: header, joint names, the points' count; and its arrays."""
    writer = Writer()
    writer.header(int(stamp_ns), frame_id)
    writer.uint32(len(joint_names))
    writer.raw(_strings(tuple(joint_names), writer.offset % 4), 1)
    transforms = np.concatenate([translations, rotations], axis=-1)     # (T, J, 7)
    writer.uint32(len(transforms))
    return writer, transforms, np.asarray(times_ns, dtype=np.int64)


def _with_velocities(stamp_ns, frame_id, joint_names, translations, rotations, times_ns,
                     velocities):
    """Return :func:`multidof_trajectory`'s bytes for points that carry velocities."""
    writer, transforms, times_ns = _trajectory_head(stamp_ns, frame_id, joint_names,
                                                    translations, rotations, times_ns)
    joints = transforms.shape[1] if len(transforms) else 0
    # Points one by one until one starts 4 bytes past an 8-byte boundary: from there every
    # point does, and the rest are one array (point_dtype_with_velocities).
    first = 0
    while first < len(transforms) and writer.offset % 8 != 4:
        writer.uint32(joints)
        writer.float64s(transforms[first])
        writer.uint32(joints)
        writer.float64s(velocities[first])
        writer.uint32(0)
        writer.int32(times_ns[first] // 1_000_000_000)
        writer.uint32(times_ns[first] % 1_000_000_000)
        first += 1
    if first < len(transforms):
        points = np.zeros(len(transforms) - first, point_dtype_with_velocities(joints))
        points['count'] = points['vcount'] = joints
        points['transforms'] = transforms[first:]
        points['velocities'] = velocities[first:]
        points['sec'] = times_ns[first:] // 1_000_000_000
        points['nanosec'] = times_ns[first:] % 1_000_000_000
        writer.raw(points.tobytes(), 4)
    return writer.serialized()


class CDRError(ValueError):
    """Bytes that are not the serialized message they should be."""


def _string_at(data, offset):
    """Return (text, offset after it) of a CDR string at ``offset`` (4-aligned)."""
    if offset + 4 > len(data):
        raise CDRError('truncated before a string')
    size = int.from_bytes(data[offset:offset + 4], 'little')
    end = offset + 4 + size
    if size < 1 or end > len(data) or data[end - 1] != 0:
        raise CDRError(f'a string of {size} bytes does not fit or is not NUL-terminated')
    return data[offset + 4:end - 1].decode('utf-8'), end


def _align(offset, alignment):
    """Return ``offset`` (counted from the data's start, after the encapsulation) aligned."""
    return offset + (-(offset - len(ENCAPSULATION)) % alignment)


def path(data):
    """
    Decode a nav_msgs/Path from its CDR bytes; return (frame_id, pose frame_ids, points (M, 3)).

    Turning the bytes into rclpy objects costs 0.3 ms for 20 poses and seconds for 100,000;
    read here with numpy, the poses after the first are one strided view when their frames
    have one length (the usual case: all empty, or all the path's frame), and are read one by
    one otherwise. The orientations are not read (a shape is its positions).

    Raises
    ------
    CDRError
        If the bytes are not a little-endian CDR Path.

    """
    data = bytes(data)
    frame_id, count, offset = _path_header(data)
    frames, points = [], np.empty((count, 3))
    k = 0
    while k < count:
        own, offset = _string_at(data, _align(offset, 4) + 8)
        offset = _align(offset, 8)
        if offset + 56 > len(data):
            raise CDRError(f'truncated in pose {k}')
        points[k] = np.frombuffer(data, '<f8', 3, offset)
        frames.append(own)
        offset += 56
        k += 1
        if k == 1 and count > 1:
            # Every pose from the second on starts 8-aligned (after the first one's doubles):
            # with one frame length they follow each other at one stride.
            uniform = _uniform(data, offset, count - 1, len(own.encode('utf-8')))
            if uniform is not None:
                rest_frames, rest_points, offset = uniform
                frames.extend(rest_frames)
                points[1:] = rest_points
                k = count
    if offset != len(data):
        # The path's bytes end with its last pose (trailing padding aside).
        if offset > len(data) or any(data[offset:]):
            raise CDRError(f'{len(data) - offset} bytes after the last pose')
    return frame_id, frames, points


def path_count(data):
    """Return how many poses a nav_msgs/Path's CDR bytes hold, reading only its header."""
    return _path_header(bytes(data))[1]


def _path_header(data):
    """Return (frame_id, pose count, offset of the first pose) of a Path's CDR bytes."""
    if data[:2] != ENCAPSULATION[:2]:
        raise CDRError(f'not little-endian CDR (encapsulation {data[:4].hex()})')
    frame_id, offset = _string_at(data, len(ENCAPSULATION) + 8)     # after the stamp
    offset = _align(offset, 4)
    if offset + 4 > len(data):
        raise CDRError('truncated before the poses')
    return frame_id, int.from_bytes(data[offset:offset + 4], 'little'), offset + 4


def _uniform(data, offset, count, frame_bytes):
    """Read ``count`` poses at ``offset`` (8-aligned) whose frames are ``frame_bytes`` long."""
    head = 12 + frame_bytes + 1                       # stamp, length, frame and its NUL
    floats = _align(offset + head, 8) - offset
    stride = floats + 56
    if offset + count * stride > len(data):
        return None
    sizes = np.ndarray((count,), '<u4', data, offset + 8, (stride,))
    if not np.all(sizes == frame_bytes + 1):
        return None
    names = np.ndarray((count, frame_bytes + 1), np.uint8, data, offset + 12, (stride, 1))
    first = names[0]
    if not (np.all(names == first) and first[-1] == 0):
        return None
    text = bytes(first[:-1]).decode('utf-8')
    points = np.ndarray((count, 3), '<f8', data, offset + floats, (stride, 8)).copy()
    return [text] * count, points, offset + count * stride
