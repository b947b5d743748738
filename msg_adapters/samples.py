"""Typed samples that the input adapters produce: one per message, SI units, REP-103.

A sample is what one message says, validated, with its header stamp in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass


class _Stamped:
    """Mixin: ``stamp`` in float seconds from the exact integer ``stamp_ns``."""

    __slots__ = ()
    stamp_ns: int

    @property
    def stamp(self) -> float:
        """Header stamp, s (float; use ``stamp_ns`` for exact arithmetic)."""
        return self.stamp_ns * 1e-9


@dataclass(frozen=True, slots=True)
class YawRateSample(_Stamped):
    """Yaw rate from an IMU (sensor_msgs/Imu angular_velocity.z).

    Attributes:
        stamp_ns: header stamp, ns.
        yaw_rate: rad/s about body z, positive counter-clockwise.
        lateral_acceleration: linear_acceleration.y, m/s^2, positive left (NaN if absent).
    """

    stamp_ns: int
    yaw_rate: float
    lateral_acceleration: float


@dataclass(frozen=True, slots=True)
class SpeedSample(_Stamped):
    """Longitudinal speed Vx of the body from odometry (TwistStamped linear.x), m/s."""

    stamp_ns: int
    vx: float


@dataclass(frozen=True, slots=True)
class WheelForceSample(_Stamped):
    """Tyre forces of one wheel in the wheel frame (x along the wheel heading, y left, z up), N.

    Attributes:
        stamp_ns: header stamp, ns.
        wheel: index into ``WHEELS`` order (0 FL, 1 FR, 2 RL, 3 RR).
        fx: longitudinal force, N.
        fy: lateral force, N, positive left.
        fz: vertical load, N, positive up.
    """

    stamp_ns: int
    wheel: int
    fx: float
    fy: float
    fz: float


@dataclass(frozen=True, slots=True)
class SteeringSample(_Stamped):
    """Road-wheel steer angles (FL, FR, RL, RR), rad, positive left."""

    stamp_ns: int
    angles: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class VelocitySample(_Stamped):
    """CoG velocity from an optical or GNSS/INS sensor, body frame, m/s."""

    stamp_ns: int
    vx: float
    vy: float


Sample = YawRateSample | SpeedSample | WheelForceSample | SteeringSample | VelocitySample
