"""Typed samples that the input adapters produce: one per message, SI units, REP-103.

A sample is what one message says, validated, with its header stamp in integer
nanoseconds (``stamp_ns``) and float seconds (``stamp``).

Samples are immutable *by convention*: plain slotted classes, not frozen
dataclasses. One is built per input message (8 kHz live, ~100 kHz in a replay),
and a frozen dataclass costs ~0.64 us to construct (one ``object.__setattr__``
per field) against ~0.16 us here. Nothing in the package assigns to a sample's
fields after construction; do not either. Equality, hashing and repr are by value
as with the dataclasses they replace.
"""

from __future__ import annotations

from typing import Any


class _Stamped:
    """Base: ``stamp`` in float seconds from the exact integer ``stamp_ns``; value semantics."""

    __slots__ = ()
    stamp_ns: int

    @property
    def stamp(self) -> float:
        """Header stamp, s (float; use ``stamp_ns`` for exact arithmetic)."""
        return self.stamp_ns * 1e-9

    def _values(self) -> tuple[Any, ...]:
        return tuple(getattr(self, name) for name in self.__slots__)

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._values() == other._values()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((self.__class__.__name__, *self._values()))

    def __repr__(self) -> str:
        fields = ", ".join(f"{name}={getattr(self, name)!r}" for name in self.__slots__)
        return f"{self.__class__.__name__}({fields})"


class YawRateSample(_Stamped):
    """Yaw rate from an IMU (sensor_msgs/Imu angular_velocity.z).

    Attributes:
        stamp_ns: header stamp, ns.
        yaw_rate: rad/s about body z, positive counter-clockwise.
        lateral_acceleration: linear_acceleration.y, m/s^2, positive left (NaN if absent).
    """

    __slots__ = ("stamp_ns", "yaw_rate", "lateral_acceleration")

    def __init__(self, stamp_ns: int, yaw_rate: float, lateral_acceleration: float) -> None:
        self.stamp_ns = stamp_ns
        self.yaw_rate = yaw_rate
        self.lateral_acceleration = lateral_acceleration


class SpeedSample(_Stamped):
    """Longitudinal speed Vx of the body from odometry (TwistStamped linear.x), m/s."""

    __slots__ = ("stamp_ns", "vx")

    def __init__(self, stamp_ns: int, vx: float) -> None:
        self.stamp_ns = stamp_ns
        self.vx = vx


class WheelForceSample(_Stamped):
    """Tyre forces of one wheel in the wheel frame (x along the wheel heading, y left, z up), N.

    Attributes:
        stamp_ns: header stamp, ns.
        wheel: index into ``WHEELS`` order (0 FL, 1 FR, 2 RL, 3 RR).
        fx: longitudinal force, N.
        fy: lateral force, N, positive left.
        fz: vertical load, N, positive up.
    """

    __slots__ = ("stamp_ns", "wheel", "fx", "fy", "fz")

    def __init__(self, stamp_ns: int, wheel: int, fx: float, fy: float, fz: float) -> None:
        self.stamp_ns = stamp_ns
        self.wheel = wheel
        self.fx = fx
        self.fy = fy
        self.fz = fz


class SteeringSample(_Stamped):
    """Road-wheel steer angles (FL, FR, RL, RR), rad, positive left."""

    __slots__ = ("stamp_ns", "angles")

    def __init__(self, stamp_ns: int, angles: tuple[float, float, float, float]) -> None:
        self.stamp_ns = stamp_ns
        self.angles = angles


class VelocitySample(_Stamped):
    """CoG velocity from an optical or GNSS/INS sensor, body frame, m/s."""

    __slots__ = ("stamp_ns", "vx", "vy")

    def __init__(self, stamp_ns: int, vx: float, vy: float) -> None:
        self.stamp_ns = stamp_ns
        self.vx = vx
        self.vy = vy


Sample = YawRateSample | SpeedSample | WheelForceSample | SteeringSample | VelocitySample
