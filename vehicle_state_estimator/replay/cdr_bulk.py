"""Bulk decoding of one topic's CDR messages (the MCAP fast path of ``cdr_fields``).

All messages of one topic usually share their layout: the same frame_id (hence the
same body offset) and, for JointState, the same joint names. ``decode_many`` takes the
layout of the first message of a topic as a template, checks every message against it
(same encapsulation header, identical bytes from the frame_id length up to the
first decoded number, long enough), reads the numbers of all matching messages at
once with numpy, and decodes the others one by one with ``cdr_fields.decode`` (same
objects either way, same values bit for bit: both read little-endian IEEE doubles).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np

from vehicle_state_estimator.replay.cdr_fields import (
    DECODERS,
    LITTLE_ENDIAN_CDR,
    FlatImu,
    FlatJointState,
    FlatTwistStamped,
    FlatWrenchStamped,
    _Float64,
    _Vector3,
    body_offset,
    decode,
    joint_state_layout,
)

_F8 = np.dtype("<f8")
_I4 = np.dtype("<i4")
_U4 = np.dtype("<u4")


@numba.njit(cache=True, nogil=True)
def _copy_fields(buf: np.ndarray, starts: np.ndarray, offsets: np.ndarray, out: np.ndarray) -> None:
    """out[i, j * size : (j + 1) * size] = buf[starts[i] + offsets[j] :][:size] (bytes)."""
    size = out.shape[1] // offsets.shape[0]
    for i in range(starts.shape[0]):
        for j in range(offsets.shape[0]):
            base = starts[i] + offsets[j]
            for b in range(size):
                out[i, j * size + b] = buf[base + b]


@numba.njit(cache=True, nogil=True)
def _same_bytes(
    buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, needed: int, first: np.ndarray,
    end: int,
) -> np.ndarray:  # fmt: skip
    """Per message: at least ``needed`` bytes, the first's 4-byte header and bytes 12..end."""
    ok = np.empty(starts.shape[0], dtype=np.bool_)
    for i in range(starts.shape[0]):
        s = starts[i]
        same = lengths[i] >= needed
        for b in range(4):
            same = same and buf[s + b] == first[b]
        for b in range(12, end):
            same = same and buf[s + b] == first[b]
        ok[i] = same
    return ok


def _gather(buf: np.ndarray, starts: np.ndarray, offsets: Sequence[int], dtype: np.dtype) -> Any:
    """Values of ``dtype`` (little-endian) at ``starts + offset`` for each offset: (n, offsets)."""
    raw = np.empty((len(starts), len(offsets) * dtype.itemsize), dtype=np.uint8)
    _copy_fields(buf, np.asarray(starts, dtype=np.int64), np.asarray(offsets, dtype=np.int64), raw)
    return raw.view(dtype)


def _layout(raw: bytes, msgtype: str) -> tuple[int, list[int], Any] | None:
    """(end of the template region, raw offsets of the doubles, extra) of one message.

    The template region is ``raw[12:end]``: frame_id length and characters, padding
    and, for JointState, the names and the position count. None: no fast layout.
    """
    if raw[:2] not in LITTLE_ENDIAN_CDR:
        return None
    if msgtype == "std_msgs/msg/Float64":
        return 4, [4], None
    if len(raw) < 16:
        return None
    try:
        body = body_offset(raw)
        if msgtype == "sensor_msgs/msg/Imu":
            return (
                body,
                [body + 104 + 8 * i for i in range(3)] + [body + 200 + 8 * i for i in range(3)],
                None,
            )
        if msgtype == "geometry_msgs/msg/TwistStamped":
            return body, [body + 8 * i for i in range(6)], None
        if msgtype == "geometry_msgs/msg/WrenchStamped":
            return body, [body + 8 * i for i in range(3)], None
        if msgtype == "sensor_msgs/msg/JointState":
            names, offset, count = joint_state_layout(raw)
            return offset, [offset + 8 * i for i in range(count)], names
    except (struct.error, UnicodeDecodeError):
        return None
    return None


def _build(msgtype: str, stamps: list[list[int]], values: list[list[float]], extra: Any) -> list:
    """Message objects (flat stand-ins) from decoded stamps and doubles (one row each)."""
    if msgtype == "std_msgs/msg/Float64":
        return [_Float64(row[0]) for row in values]
    if msgtype == "sensor_msgs/msg/Imu":
        return [
            FlatImu(s, n, _Vector3(a, b, c), _Vector3(d, e, f))
            for (s, n), (a, b, c, d, e, f) in zip(stamps, values, strict=True)
        ]
    if msgtype == "geometry_msgs/msg/TwistStamped":
        return [
            FlatTwistStamped(s, n, _Vector3(a, b, c), _Vector3(d, e, f))
            for (s, n), (a, b, c, d, e, f) in zip(stamps, values, strict=True)
        ]
    if msgtype == "geometry_msgs/msg/WrenchStamped":
        return [
            FlatWrenchStamped(s, n, _Vector3(a, b, c))
            for (s, n), (a, b, c) in zip(stamps, values, strict=True)
        ]
    # JointState: every message of the template has the same names (one shared list,
    # read-only by convention: the adapters only read it).
    return [
        FlatJointState(s, n, extra, tuple(row)) for (s, n), row in zip(stamps, values, strict=True)
    ]


def decode_many(buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, msgtype: str) -> list:
    """``decode`` of many messages of one type stored in ``buf`` (uint8).

    Args:
        buf: the bytes holding the messages.
        starts: offset of each message's CDR data in ``buf`` (int64).
        lengths: its length, bytes (int64).
        msgtype: the ROS type of all of them.

    Returns:
        One decoded object per message, as ``decode`` returns it.
    """
    count = len(starts)
    if count == 0:
        return []

    def one(i: int) -> Any:
        start = int(starts[i])
        return decode(buf[start : start + int(lengths[i])].tobytes(), msgtype)

    template = _template(buf, starts, lengths, msgtype)
    if template is None:
        return [one(i) for i in range(count)]
    fast, ok, offsets, extra = template
    s = starts[fast]
    values = _gather(buf, s, offsets, _F8).tolist()
    if msgtype == "std_msgs/msg/Float64":
        stamps: list[list[int]] = []
    else:
        sec = _gather(buf, s, [4], _I4)[:, 0]
        nanosec = _gather(buf, s, [8], _U4)[:, 0]
        stamps = np.stack([sec.astype(np.int64), nanosec.astype(np.int64)], axis=1).tolist()
    built = _build(msgtype, stamps, values, extra)
    if len(fast) == count:
        return built
    out: list[Any] = [None] * count
    for i, message in zip(fast.tolist(), built, strict=True):
        out[i] = message
    for i in np.flatnonzero(~ok).tolist():
        out[i] = one(i)
    return out


def _template(
    buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, msgtype: str
) -> tuple[np.ndarray, np.ndarray, list[int], Any] | None:
    """(indices matching the first message's layout, their mask, double offsets, extra).

    None when the type has no fast layout (every message is then decoded alone).
    """
    first = buf[int(starts[0]) : int(starts[0]) + int(lengths[0])].tobytes()
    layout = _layout(first, msgtype) if msgtype in DECODERS else None
    if layout is None:
        return None
    end, offsets, extra = layout
    needed = max(offsets, default=end - 8) + 8
    template = np.frombuffer(first[: max(end, 4)], dtype=np.uint8)
    ok = _same_bytes(
        buf, np.asarray(starts, dtype=np.int64), np.asarray(lengths, dtype=np.int64), needed,
        template, end,
    )  # fmt: skip
    return np.flatnonzero(ok), ok, offsets, extra


VALUE_FIELDS: dict[str, tuple[str, ...]] = {
    "std_msgs/msg/Float64": ("data",),
    "geometry_msgs/msg/TwistStamped": (
        "twist.linear.x",
        "twist.linear.y",
        "twist.linear.z",
        "twist.angular.x",
        "twist.angular.y",
        "twist.angular.z",
    ),
}
"""Types ``decode_values`` reads, and the attribute path of each column it returns."""


def message_values(message: Any, msgtype: str) -> tuple[float, ...]:
    """The ``VALUE_FIELDS`` of one decoded message, as floats (one row of ``decode_values``)."""
    row = []
    for path in VALUE_FIELDS[msgtype]:
        value = message
        for part in path.split("."):
            value = getattr(value, part)
        row.append(float(value))
    return tuple(row)


def decode_values(
    buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, msgtype: str
) -> np.ndarray:
    """The ``VALUE_FIELDS`` of many messages of one type as an (n, fields) float64 array.

    Same numbers bit for bit as ``message_values(decode(raw, msgtype), msgtype)`` per
    message, without building message objects (ground-truth topics of a replay).

    Raises:
        KeyError: ``msgtype`` is not in ``VALUE_FIELDS``.
    """
    width = len(VALUE_FIELDS[msgtype])
    count = len(starts)
    out = np.empty((count, width), dtype=np.float64)
    if count == 0:
        return out
    template = _template(buf, starts, lengths, msgtype)
    if template is None:
        fast, ok = np.zeros(0, dtype=np.int64), np.zeros(count, dtype=bool)
    else:
        fast, ok, offsets, _ = template
        # The layouts list the doubles in VALUE_FIELDS order (Float64: data; Twist: 6).
        out[fast] = _gather(buf, starts[fast], offsets, _F8)
    for i in np.flatnonzero(~ok).tolist():
        start = int(starts[i])
        raw = buf[start : start + int(lengths[i])].tobytes()
        out[i] = message_values(decode(raw, msgtype), msgtype)
    return out
