"""Decode only the fields the estimator reads from CDR-serialised input messages.

Full deserialisation with rosbags costs ~15 us a message; a replay of a 1 kHz bag
with eight input topics would spend most of its time building covariance arrays
nobody reads. These decoders read the header stamp and the few numbers the input
adapters use straight from the little-endian CDR bytes (struct offsets of the
ROS 2 Jazzy definitions), and return small objects with the same attribute paths
(``msg.header.stamp.sec``, ``msg.wrench.force.y`` ...), so the adapters of the
live node run unchanged on them. Anything unexpected (big-endian CDR, a short
buffer) falls back to rosbags' full deserialisation.

Offsets (bytes after the 4-byte encapsulation header; CDR aligns each primitive to
its size relative to that point): Header = int32 sec @0, uint32 nanosec @4,
string frame_id @8 (uint32 length incl. NUL, then chars); the body starts at the
next multiple of 8.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from rosbags.typesys import Stores, get_typestore

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_D = struct.Struct("<d")
_DD = struct.Struct("<dd")
_DDD = struct.Struct("<ddd")
_D6 = struct.Struct("<6d")
LITTLE_ENDIAN_CDR = (b"\x00\x01", b"\x00\x03")


class _Vector3:
    """geometry_msgs/Vector3, m/s, rad/s, m/s^2 or N."""

    __slots__ = ("x", "y", "z")

    def __init__(self, x: float, y: float, z: float) -> None:
        self.x = x
        self.y = y
        self.z = z


class _Float64:
    __slots__ = ("data",)

    def __init__(self, data: float) -> None:
        self.data = data


# Stand-ins of the decoded types: one object per message where the nesting allows it
# (``header``, ``stamp``, ``twist``, ``wrench`` return the object itself), so a
# WrenchStamped costs two allocations instead of four (slots: no __dict__ per level).
class FlatHeader:
    """Base: ``header`` and ``header.stamp`` are the object itself (sec, nanosec slots)."""

    __slots__ = ("nanosec", "sec")

    @property
    def header(self) -> FlatHeader:
        """The message header (the object itself)."""
        return self

    @property
    def stamp(self) -> FlatHeader:
        """The header's stamp (the object itself)."""
        return self


class FlatImu(FlatHeader):
    """sensor_msgs/Imu: angular_velocity (rad/s) and linear_acceleration (m/s^2) decoded."""

    __slots__ = ("angular_velocity", "linear_acceleration")

    def __init__(
        self, sec: int, nanosec: int, angular_velocity: _Vector3, linear_acceleration: _Vector3
    ) -> None:
        self.sec = sec
        self.nanosec = nanosec
        self.angular_velocity = angular_velocity
        self.linear_acceleration = linear_acceleration


class FlatTwistStamped(FlatHeader):
    """geometry_msgs/TwistStamped: linear (m/s) and angular (rad/s) Vector3s."""

    __slots__ = ("angular", "linear")

    def __init__(self, sec: int, nanosec: int, linear: _Vector3, angular: _Vector3) -> None:
        self.sec = sec
        self.nanosec = nanosec
        self.linear = linear
        self.angular = angular

    @property
    def twist(self) -> FlatTwistStamped:
        """The twist (linear, angular): the object itself."""
        return self


class FlatWrenchStamped(FlatHeader):
    """WrenchStamped with only the force decoded (a Vector3, N)."""

    __slots__ = ("force",)

    def __init__(self, sec: int, nanosec: int, force: _Vector3) -> None:
        self.sec = sec
        self.nanosec = nanosec
        self.force = force

    @property
    def wrench(self) -> FlatWrenchStamped:
        """The wrench (only ``force``): the object itself."""
        return self


class FlatJointState(FlatHeader):
    """sensor_msgs/JointState with name and position (rad) decoded (not velocity, effort)."""

    __slots__ = ("name", "position")

    def __init__(
        self, sec: int, nanosec: int, name: list[str], position: tuple[float, ...]
    ) -> None:
        self.sec = sec
        self.nanosec = nanosec
        self.name = name
        self.position = position


def frame_id(raw: bytes) -> str | None:
    """header.frame_id of a little-endian CDR message with a Header first (None: not one)."""
    if raw[:2] not in LITTLE_ENDIAN_CDR or len(raw) < 16:
        return None
    (length,) = _U32.unpack_from(raw, 12)
    if length < 1 or 16 + length > len(raw):
        return None
    return raw[16 : 16 + length - 1].decode("utf-8", "replace")  # length counts the NUL


def body_offset(raw: bytes) -> int:
    """Raw offset of the 8-aligned body after the Header."""
    (length,) = _U32.unpack_from(raw, 12)
    return ((12 + length + 7) & ~7) + 4  # frame_id ends at 12 + length (data-relative)


def _imu(raw: bytes) -> FlatImu:
    body = body_offset(raw)
    # orientation (4 d) 32 B + orientation_covariance (9 d) 72 B -> angular_velocity.
    return FlatImu(
        *_STAMP.unpack_from(raw, 4),
        _Vector3(*_DDD.unpack_from(raw, body + 104)),
        _Vector3(*_DDD.unpack_from(raw, body + 104 + 24 + 72)),
    )


def _twist_stamped(raw: bytes) -> FlatTwistStamped:
    lx, ly, lz, rx, ry, rz = _D6.unpack_from(raw, body_offset(raw))
    return FlatTwistStamped(*_STAMP.unpack_from(raw, 4), _Vector3(lx, ly, lz), _Vector3(rx, ry, rz))


def _wrench_stamped(raw: bytes) -> FlatWrenchStamped:
    return FlatWrenchStamped(
        *_STAMP.unpack_from(raw, 4), _Vector3(*_DDD.unpack_from(raw, body_offset(raw)))
    )


def joint_state_layout(raw: bytes) -> tuple[list[str], int, int]:
    """(names, raw offset of the first position double, position count) of a JointState.

    CDR: frame_id, then sequence<string> name (uint32 count, each string 4-aligned:
    uint32 length incl. NUL, chars), then sequence<double> position (uint32 count,
    doubles 8-aligned relative to the data start).
    """
    (length,) = _U32.unpack_from(raw, 12)
    start = ((12 + length + 3) & ~3) + 4  # sequence<string> count, 4-aligned
    (count,) = _U32.unpack_from(raw, start)
    offset = start + 4
    names = []
    for _ in range(count):
        offset = ((offset - 4 + 3) & ~3) + 4
        (length,) = _U32.unpack_from(raw, offset)
        names.append(raw[offset + 4 : offset + 3 + length].decode())
        offset += 4 + length
    offset = ((offset - 4 + 3) & ~3) + 4
    (count,) = _U32.unpack_from(raw, offset)
    offset += 4
    offset = ((offset - 4 + 7) & ~7) + 4
    return names, offset, count


def _joint_state(raw: bytes) -> FlatJointState:
    names, offset, count = joint_state_layout(raw)
    position = struct.unpack_from(f"<{count}d", raw, offset)
    return FlatJointState(*_STAMP.unpack_from(raw, 4), names, position)


def _float64(raw: bytes) -> _Float64:
    return _Float64(_D.unpack_from(raw, 4)[0])


DECODERS: dict[str, Callable[[bytes], Any]] = {
    "sensor_msgs/msg/Imu": _imu,
    "geometry_msgs/msg/TwistStamped": _twist_stamped,
    "geometry_msgs/msg/WrenchStamped": _wrench_stamped,
    "sensor_msgs/msg/JointState": _joint_state,
    "std_msgs/msg/Float64": _float64,
}


def decode(raw: bytes, msgtype: str) -> Any:
    """The fields the estimator needs (or the full rosbags message when no fast path fits)."""
    decoder = DECODERS.get(msgtype)
    if decoder is not None and raw[:2] in LITTLE_ENDIAN_CDR:
        try:
            return decoder(raw)
        except (struct.error, UnicodeDecodeError):
            pass
    return _TYPESTORE.deserialize_cdr(raw, msgtype)
