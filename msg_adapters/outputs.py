"""Estimates -> output messages, for any message implementation.

The builders take the message classes as arguments (``OutputTypes``), so the
node passes rclpy classes and the offline replay passes ``rosbags`` classes, and
both publish byte-for-byte the same content. Every field is given to the
constructor by keyword, which both implementations accept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class OutputTypes:
    """The message classes the builders construct (rclpy or rosbags)."""

    Time: Any
    Header: Any
    Float64: Any
    Vector3: Any
    Twist: Any
    TwistWithCovariance: Any
    TwistWithCovarianceStamped: Any
    KeyValue: Any = None
    DiagnosticStatus: Any = None
    DiagnosticArray: Any = None


def time_message(types: OutputTypes, stamp: float | int) -> Any:
    """Stamp -> builtin_interfaces/Time: an ``int`` is exact nanoseconds, a ``float`` seconds."""
    total_ns = stamp if isinstance(stamp, int) else round(stamp * 1e9)
    return types.Time(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def float64_message(types: OutputTypes, value: float) -> Any:
    """std_msgs/Float64 holding ``value``."""
    return types.Float64(data=float(value))


UNESTIMATED_VARIANCE = 1e6
"""Variance of a twist axis this source does not estimate, (m/s)^2 or (rad/s)^2."""


def twist_with_covariance_message(
    types: OutputTypes,
    stamp: float | int,
    frame_id: str,
    velocity: Sequence[float],
    covariance: np.ndarray,
) -> Any:
    """(Vx, Vy, r) with their 3x3 covariance -> TwistWithCovarianceStamped.

    The 6x6 row-major covariance is over (x, y, z, roll, pitch, yaw); the
    unestimated axes (z, roll, pitch) get a large variance (``UNESTIMATED_VARIANCE``)
    so that a consumer such as robot_localization ignores them, as REP-105 users
    expect. So does an axis whose given variance is 0: one the filter takes from a
    measurement rather than estimating it (the bicycle's Vx, the measured speed), which
    a variance of 0 would claim to be exact.
    """
    vx, vy, r = (float(v) for v in velocity)
    full = np.zeros((6, 6))
    full[2, 2] = full[3, 3] = full[4, 4] = UNESTIMATED_VARIANCE
    index = (0, 1, 5)
    for i, a in enumerate(index):
        for j, b in enumerate(index):
            full[a, b] = covariance[i, j]
        if covariance[i, i] == 0.0:
            full[a, a] = UNESTIMATED_VARIANCE
    twist = types.Twist(
        linear=types.Vector3(x=vx, y=vy, z=0.0),
        angular=types.Vector3(x=0.0, y=0.0, z=r),
    )
    return types.TwistWithCovarianceStamped(
        header=types.Header(stamp=time_message(types, stamp), frame_id=frame_id),
        twist=types.TwistWithCovariance(twist=twist, covariance=full.reshape(36)),
    )


def diagnostic_level(types: OutputTypes, level: int) -> Any:
    """A level in the representation of ``types`` (rclpy uses bytes, rosbags int)."""
    return bytes([level]) if isinstance(types.DiagnosticStatus.OK, bytes) else int(level)


def diagnostic_array_message(
    types: OutputTypes,
    stamp: float | int,
    statuses: Sequence[tuple[int, str, str, str, Mapping[str, str]]],
) -> Any:
    """(level, name, message, hardware_id, key->value) tuples -> diagnostic_msgs/DiagnosticArray."""
    status_messages = [
        types.DiagnosticStatus(
            level=diagnostic_level(types, level),
            name=name,
            message=message,
            hardware_id=hardware_id,
            values=[types.KeyValue(key=k, value=v) for k, v in values.items()],
        )
        for level, name, message, hardware_id, values in statuses
    ]
    return types.DiagnosticArray(
        header=types.Header(stamp=time_message(types, stamp), frame_id=""),
        status=status_messages,
    )


def finite_or(value: float, fallback: float) -> float:
    """``value`` when finite, else ``fallback`` (outputs never carry NaN)."""
    return value if math.isfinite(value) else fallback
