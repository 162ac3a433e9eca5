"""The ROS 1 wire format of the transport's messages, read and written without genpy's message objects.

On the 1 kHz path genpy builds a Python object per field for every message
(a Header, a Time, a list per array, a str per joint name); the control loop
needs a handful of floats. The layouts (ROS 1 serialisation: little-endian,
every string and array preceded by its uint32 length in bytes or elements):

- ``std_msgs/Header``: uint32 seq, uint32 secs, uint32 nsecs, string frame_id.
- ``sensor_msgs/JointState``: Header, string[] name, float64[] position,
  float64[] velocity, float64[] effort.
- ``geometry_msgs/WrenchStamped``: Header, then force x, y, z and torque
  x, y, z (six float64).
- ``rosgraph_msgs/Clock``: uint32 secs, uint32 nsecs.

On a TCPROS connection each message goes after its uint32 length in bytes:
the ``*Frames`` classes write that frame whole, for a publisher that writes
its connections itself (the simulator node).

Both ends of the lab's loop use it: the lab's ``RosTransport`` and the
simulator node, each behind its ``/ros_transport/fast_path`` switch.

Every function here gives what genpy gives for the same bytes (checked by
tests on random messages); malformed bytes raise :class:`WireError`. This
module is free of rospy.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

UINT32 = struct.Struct("<I")
#: Header's seq, stamp.secs, stamp.nsecs.
_STAMP = struct.Struct("<3I")
_WRENCH = struct.Struct("<6d")
#: Header's seq, stamp.secs, stamp.nsecs and the length of its frame_id.
_HEADER = struct.Struct("<4I")
#: An empty string[] (no joint names).
NO_NAMES = UINT32.pack(0)
#: An empty string (the command's frame_id).
_EMPTY_STRING = UINT32.pack(0)
#: float64 in ROS's byte order.
_FLOAT64_LE = np.dtype("<f8")
#: A TCPROS frame of rosgraph_msgs/Clock: length 8, secs, nsecs.
_CLOCK_FRAME = struct.Struct("<3I")


class WireError(ValueError):
    """Bytes that are not a message of the expected type."""


class JointStateWire(NamedTuple):
    """A decoded sensor_msgs/JointState.

    Attributes:
        secs, nsecs: header stamp as sent (not canonicalised, as genpy).
        names: the serialised ``name`` field (count and strings), compared as
            bytes: decode it with :func:`decode_names` only when it changed.
        position, velocity, effort: float64 arrays (writable, owned).
    """

    secs: int
    nsecs: int
    names: bytes
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def stamp_to_sec(secs: int, nsecs: int) -> float:
    """Seconds of a ROS time, rounded as ``genpy.Time.to_sec``."""
    return float(secs) + float(nsecs) / 1e9


def header_stamp(buff: bytes | bytearray | memoryview) -> tuple[int, int]:
    """(secs, nsecs) of the Header a serialised message starts with (at least 12 bytes: check them first)."""
    _, secs, nsecs = _STAMP.unpack_from(buff, 0)
    return secs, nsecs


def _skip_header(buff: bytes | bytearray, end: int) -> tuple[int, int, int]:
    """(secs, nsecs, offset after the header) of a message that starts with a Header."""
    _, secs, nsecs = _STAMP.unpack_from(buff, 0)
    (length,) = UINT32.unpack_from(buff, 12)
    offset = 16 + length
    if offset > end:
        raise WireError(f"frame_id of {length} bytes overruns a message of {end}")
    return secs, nsecs, offset


class _Layout(NamedTuple):
    """Where the fields of a serialised sensor_msgs/JointState are: stamp, names, and (count, offset) of each array."""

    secs: int
    nsecs: int
    names_start: int
    names_end: int
    arrays: tuple[tuple[int, int], tuple[int, int], tuple[int, int]]


def _joint_state_layout(buff: bytes | bytearray) -> _Layout:
    end = len(buff)
    try:
        secs, nsecs, offset = _skip_header(buff, end)
        names_start = offset
        (count,) = UINT32.unpack_from(buff, offset)
        offset += 4
        for _ in range(count):
            (length,) = UINT32.unpack_from(buff, offset)
            offset += 4 + length
        if offset > end:
            raise WireError(f"{count} joint names overrun a message of {end} bytes")
        names_end = offset
        arrays = []
        for _ in range(3):
            (count,) = UINT32.unpack_from(buff, offset)
            arrays.append((count, offset + 4))
            offset += 4 + 8 * count
            if offset > end:
                raise WireError(f"float64[{count}] overruns a message of {end} bytes")
    except struct.error as exc:
        raise WireError(f"truncated sensor_msgs/JointState ({end} bytes): {exc}") from exc
    if offset != end:
        raise WireError(f"sensor_msgs/JointState of {offset} bytes followed by {end - offset} more")
    position, velocity, effort = arrays
    return _Layout(secs, nsecs, names_start, names_end, (position, velocity, effort))


def decode_joint_state(buff: bytes | bytearray) -> JointStateWire:
    """A serialised sensor_msgs/JointState (without its TCPROS length prefix), arrays as numpy vectors."""
    # A private writable copy: the arrays are views into it, so they own their data.
    data = buff if isinstance(buff, bytearray) else bytearray(buff)
    layout = _joint_state_layout(data)
    position, velocity, effort = (
        np.frombuffer(data, dtype="<f8", count=count, offset=offset) for count, offset in layout.arrays
    )
    return JointStateWire(
        layout.secs, layout.nsecs, bytes(data[layout.names_start : layout.names_end]), position, velocity, effort
    )


@functools.lru_cache(maxsize=16)
def _doubles(count: int) -> struct.Struct:
    return struct.Struct(f"<{count}d")


def decode_joint_values(
    buff: bytes | bytearray,
) -> tuple[bytes, tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """The serialised ``name`` field and the three arrays of a sensor_msgs/JointState, as tuples of floats.

    What a consumer of plain Python numbers (the simulator's command check)
    takes: genpy gives the same values, as lists.
    """
    layout = _joint_state_layout(buff)
    position, velocity, effort = (_doubles(count).unpack_from(buff, offset) for count, offset in layout.arrays)
    return bytes(buff[layout.names_start : layout.names_end]), position, velocity, effort


def decode_names(names: bytes) -> list[str]:
    """The joint names of a serialised ``string[] name`` field (UTF-8; bytes that are not: U+FFFD, as genpy)."""
    (count,) = UINT32.unpack_from(names, 0)
    offset, result = 4, []
    for _ in range(count):
        (length,) = UINT32.unpack_from(names, offset)
        offset += 4
        result.append(names[offset : offset + length].decode("utf-8", "replace"))
        offset += length
    return result


def encode_names(names: Sequence[str]) -> bytes:
    """A ``string[]`` field as serialised."""
    parts = [UINT32.pack(len(names))]
    for name in names:
        encoded = name.encode("utf-8")
        parts += [UINT32.pack(len(encoded)), encoded]
    return b"".join(parts)


def decode_wrench_stamped(buff: bytes | bytearray | memoryview) -> tuple[int, int, np.ndarray]:
    """(secs, nsecs, [fx, fy, fz, tx, ty, tz]) of a serialised geometry_msgs/WrenchStamped (the array: owned)."""
    end = len(buff)
    try:
        _, secs, nsecs, frame_length = _HEADER.unpack_from(buff)
    except struct.error as exc:
        raise WireError(f"truncated geometry_msgs/WrenchStamped ({end} bytes): {exc}") from exc
    offset = 16 + frame_length
    if offset + _WRENCH.size != end:
        raise WireError(f"geometry_msgs/WrenchStamped of {end} bytes, expected {offset + _WRENCH.size}")
    return secs, nsecs, np.frombuffer(buff, _FLOAT64_LE, 6, offset).copy()


def encode_joint_state(
    seq: int, secs: int, nsecs: int, names: bytes, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray
) -> bytes:
    """A sensor_msgs/JointState with an empty frame_id, as genpy serialises it.

    ``names`` is the serialised ``name`` field (:func:`encode_names`, or
    :data:`NO_NAMES`); the arrays are float64 vectors.
    """
    return b"".join(
        (
            _STAMP.pack(seq, secs, nsecs),
            _EMPTY_STRING,
            names,
            UINT32.pack(len(position)),
            np.ascontiguousarray(position, dtype="<f8").tobytes(),
            UINT32.pack(len(velocity)),
            np.ascontiguousarray(velocity, dtype="<f8").tobytes(),
            UINT32.pack(len(effort)),
            np.ascontiguousarray(effort, dtype="<f8").tobytes(),
        )
    )


def encode_wrench_stamped(seq: int, secs: int, nsecs: int, frame_id: str, values: Sequence[float]) -> bytes:
    """A geometry_msgs/WrenchStamped as genpy serialises it; ``values``: force x, y, z then torque x, y, z."""
    frame = frame_id.encode("utf-8")
    return b"".join((_STAMP.pack(seq, secs, nsecs), UINT32.pack(len(frame)), frame, _WRENCH.pack(*values)))


def _float64_bytes(values: np.ndarray) -> bytes:
    return np.ascontiguousarray(values, dtype=_FLOAT64_LE).tobytes()


class JointStateFrames:
    """TCPROS frames of sensor_msgs/JointState with fixed joint names: empty frame_id, one value per joint.

    ``frame(...)`` gives the uint32 length and then the bytes genpy
    serialises (as rospy writes them on a connection). Every frame of one
    instance has the same layout, so the frame is kept whole between calls:
    a call writes the header's seq and stamp and the three vectors in place
    (through a float64 view of the three arrays) and returns a copy.

    Args:
        names: the joint names every frame carries (``()``: none, as
            /command may be sent).
        count: the number of joints; needed only without names (with names:
            ``len(names)``, else ValueError).
    """

    def __init__(self, names: Sequence[str], count: int | None = None) -> None:
        if count is None:
            count = len(names)
        if names and count != len(names):
            raise ValueError(f"{len(names)} joint names for {count} joints")
        encoded = encode_names(names)
        self._count = count
        arrays_at = 20 + len(encoded)  # length, seq, secs, nsecs, the empty frame_id, the names
        array_size = 4 + 8 * count
        self._frame = bytearray(arrays_at + 3 * array_size)
        UINT32.pack_into(self._frame, 0, len(self._frame) - 4)
        self._frame[20:arrays_at] = encoded
        for k in range(3):
            UINT32.pack_into(self._frame, arrays_at + k * array_size, count)
        #: position, velocity and effort: rows of a view into the frame (each array after its count).
        self._values = np.ndarray(
            (3, count), _FLOAT64_LE, memoryview(self._frame), arrays_at + 4, (array_size, _FLOAT64_LE.itemsize)
        )

    def frame(
        self, seq: int, secs: int, nsecs: int, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray
    ) -> bytes:
        """The frame of one message; the three float64 vectors have one value per joint (else ValueError)."""
        count = self._count
        if not len(position) == len(velocity) == len(effort) == count:
            raise ValueError(
                f"a joint state of {count} joints, got {len(position)}, {len(velocity)} and {len(effort)} values"
            )
        _STAMP.pack_into(self._frame, 4, seq, secs, nsecs)
        values = self._values
        values[0] = position
        values[1] = velocity
        values[2] = effort
        return bytes(self._frame)


class WrenchStampedFrames:
    """TCPROS frames of geometry_msgs/WrenchStamped with a fixed frame_id (length, then genpy's bytes)."""

    def __init__(self, frame_id: str) -> None:
        encoded = frame_id.encode("utf-8")
        self._head = struct.Struct(f"<5I{len(encoded)}s")
        self._length = self._head.size - 4 + _WRENCH.size
        self._frame_id = encoded

    def frame(self, seq: int, secs: int, nsecs: int, values: np.ndarray) -> bytes:
        """The frame of one message; ``values``: six float64, force x, y, z then torque x, y, z (else ValueError)."""
        if len(values) != 6:
            raise ValueError(f"a wrench has 6 values, got {len(values)}")
        head = self._head.pack(self._length, seq, secs, nsecs, len(self._frame_id), self._frame_id)
        return head + _float64_bytes(values)


def clock_frame(secs: int, nsecs: int) -> bytes:
    """The TCPROS frame of a rosgraph_msgs/Clock (length, then genpy's bytes)."""
    return _CLOCK_FRAME.pack(8, secs, nsecs)
