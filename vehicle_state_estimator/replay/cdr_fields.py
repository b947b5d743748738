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
_LITTLE_ENDIAN_CDR = (b"\x00\x01", b"\x00\x03")


class Fields:
    """Attribute bag standing in for a message (only the decoded fields exist)."""

    __slots__ = ("__dict__",)

    def __init__(self, **fields: Any) -> None:
        self.__dict__.update(fields)


def _header(raw: bytes) -> tuple[Fields, int]:
    """(header, offset of the 8-aligned body) from CDR bytes including encapsulation."""
    sec, nanosec = _STAMP.unpack_from(raw, 4)
    (length,) = _U32.unpack_from(raw, 12)
    end = 12 + length  # relative to the data start (raw offset - 4)
    body = (end + 7) & ~7
    header = Fields(stamp=Fields(sec=sec, nanosec=nanosec))
    return header, body + 4


def _imu(raw: bytes) -> Fields:
    header, body = _header(raw)
    # orientation (4 d) 32 B + orientation_covariance (9 d) 72 B -> angular_velocity.
    wx, wy, wz = _DDD.unpack_from(raw, body + 104)
    ax, ay, az = _DDD.unpack_from(raw, body + 104 + 24 + 72)
    return Fields(
        header=header,
        angular_velocity=Fields(x=wx, y=wy, z=wz),
        linear_acceleration=Fields(x=ax, y=ay, z=az),
    )


def _twist_stamped(raw: bytes) -> Fields:
    header, body = _header(raw)
    lx, ly, lz = _DDD.unpack_from(raw, body)
    rx, ry, rz = _DDD.unpack_from(raw, body + 24)
    return Fields(
        header=header,
        twist=Fields(linear=Fields(x=lx, y=ly, z=lz), angular=Fields(x=rx, y=ry, z=rz)),
    )


def _wrench_stamped(raw: bytes) -> Fields:
    header, body = _header(raw)
    fx, fy, fz = _DDD.unpack_from(raw, body)
    return Fields(header=header, wrench=Fields(force=Fields(x=fx, y=fy, z=fz)))


def _joint_state(raw: bytes) -> Fields:
    header, _ = _header(raw)
    (length,) = _U32.unpack_from(raw, 12)
    offset = ((12 + length + 3) & ~3) + 4  # sequence<string> count, 4-aligned
    (count,) = _U32.unpack_from(raw, offset)
    offset += 4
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
    position = struct.unpack_from(f"<{count}d", raw, offset)
    return Fields(header=header, name=names, position=position)


def _float64(raw: bytes) -> Fields:
    return Fields(data=_D.unpack_from(raw, 4)[0])


DECODERS: dict[str, Callable[[bytes], Fields]] = {
    "sensor_msgs/msg/Imu": _imu,
    "geometry_msgs/msg/TwistStamped": _twist_stamped,
    "geometry_msgs/msg/WrenchStamped": _wrench_stamped,
    "sensor_msgs/msg/JointState": _joint_state,
    "std_msgs/msg/Float64": _float64,
}


def decode(raw: bytes, msgtype: str) -> Any:
    """The fields the estimator needs (or the full rosbags message when no fast path fits)."""
    decoder = DECODERS.get(msgtype)
    if decoder is not None and raw[:2] in _LITTLE_ENDIAN_CDR:
        try:
            return decoder(raw)
        except (struct.error, UnicodeDecodeError):
            pass
    return _TYPESTORE.deserialize_cdr(raw, msgtype)
