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

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR, little endian, no options."""


class Writer:
    """Appends CDR fields to a byte buffer, keeping each aligned."""

    def __init__(self):
        self._parts = [ENCAPSULATION]
        self._size = 0                       # bytes of data after the encapsulation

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


def multidof_trajectory(stamp_ns, frame_id, joint_names, translations, rotations, times_ns):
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

    """
    writer = Writer()
    writer.header(int(stamp_ns), frame_id)
    writer.uint32(len(joint_names))
    for name in joint_names:
        writer.string(name)
    transforms = np.concatenate([translations, rotations], axis=-1)     # (T, J, 7)
    writer.uint32(len(transforms))
    for point, time_ns in zip(transforms, times_ns):
        writer.uint32(len(point))
        writer.float64s(point)               # J Transforms of 7 float64: no padding between
        writer.uint32(0)                     # velocities
        writer.uint32(0)                     # accelerations
        writer.int32(time_ns // 1_000_000_000)
        writer.uint32(time_ns % 1_000_000_000)
    return writer.serialized()
