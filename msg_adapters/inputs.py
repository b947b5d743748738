"""Input messages -> validated typed samples.

Each function reads only attributes, so an rclpy message and a ``rosbags``
dataclass of the same type are equally good. A message that cannot be turned
into a sample raises ``RejectedMessage`` with a short, fixed reason code (for
counting) and a human detail (for the log). A message of the wrong shape
(missing fields, a string where a number belongs) is refused as ``malformed``:
the readers raise nothing but ``RejectedMessage``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from msg_adapters.samples import (
    SpeedSample,
    VelocitySample,
    WheelForceSample,
    YawRateSample,
)


class RejectedMessage(ValueError):
    """A message was refused; ``reason`` is a short code such as ``non_finite``.

    ``stamp_ns`` is the message's header stamp when it could be read (0 otherwise),
    so that the receiver knows from when the input has no good value.
    """

    stamp_ns: int = 0

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class InputLimits:
    """Magnitudes beyond which a measurement is physically absurd for a road car.

    Attributes:
        max_yaw_rate: |r| limit, rad/s.
        max_speed: |Vx|, |Vy| limit, m/s.
        max_force: |Fx|, |Fy| limit per tyre, N.
        max_vertical_force: Fz limit per tyre, N (negative Fz is also refused).
        max_steer_angle: |road-wheel angle| limit, rad.
        max_lateral_acceleration: |ay| limit, m/s^2 (only checked when present).
    """

    max_yaw_rate: float = 3.0
    max_speed: float = 90.0
    max_force: float = 3.0e4
    max_vertical_force: float = 4.0e4
    max_steer_angle: float = 0.8
    max_lateral_acceleration: float = 30.0


def check_limit(name: str, value: float, limit: float) -> float:
    """``value`` as a float, refused (``non_finite``, ``out_of_range``) unless |value| <= limit."""
    value = float(value)
    if not math.isfinite(value):
        raise RejectedMessage("non_finite", f"{name} is {value}")
    if abs(value) > limit:
        raise RejectedMessage("out_of_range", f"|{name}| = {abs(value):.6g} exceeds {limit:.6g}")
    return value


_MALFORMED = (AttributeError, TypeError, ValueError, IndexError, OverflowError)
"""What reading a message of the wrong shape raises (RejectedMessage is re-raised first)."""

S = TypeVar("S")


def stamped_reader(parse: Callable[[Any, int], S]) -> Callable[[Any], S]:
    """A reader: the header stamp parsed once, then ``parse(msg, stamp_ns)`` for the values.

    The stamp (builtin_interfaces/Time) becomes integer ns (exact) and is refused
    (``bad_stamp``) unless positive. A ``RejectedMessage`` raised by ``parse`` carries
    the stamp (``stamp_ns``); any error of a wrongly shaped message becomes
    ``RejectedMessage("malformed")``.
    """

    def read(msg: Any) -> S:
        stamp = 0
        try:
            t = msg.header.stamp
            stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
            if stamp <= 0:
                raise RejectedMessage(
                    "bad_stamp", f"header stamp {stamp} ns is not a positive time"
                )
            return parse(msg, stamp)
        except RejectedMessage as error:
            error.stamp_ns = stamp if stamp > 0 else 0
            raise
        except _MALFORMED as error:
            raise RejectedMessage("malformed", f"{type(error).__name__}: {error}") from None

    return read


_INF = math.inf
# Per-message fast path of ``check_limit``: ``a <= limit and a != inf`` (a = |value|) is
# False exactly when check_limit would raise (NaN, +-inf, out of range); only then is
# check_limit called, to raise with its reason. Keeps the order of the checks.


def yaw_rate_reader(limits: InputLimits) -> Callable[[Any], YawRateSample]:
    """``yaw_rate_from_imu`` with ``limits`` bound (the per-message form)."""
    max_yaw_rate = limits.max_yaw_rate
    max_ay = limits.max_lateral_acceleration
    isfinite = math.isfinite
    nan = math.nan

    def parse(msg: Any, stamp: int) -> YawRateSample:
        yaw_rate = float(msg.angular_velocity.z)
        a = abs(yaw_rate)
        if not (a <= max_yaw_rate and a != _INF):
            check_limit("angular_velocity.z", yaw_rate, max_yaw_rate)
        ay = float(msg.linear_acceleration.y)
        if not (isfinite(ay) and abs(ay) <= max_ay):
            ay = nan
        return YawRateSample(stamp, yaw_rate, ay)

    return stamped_reader(parse)


def yaw_rate_from_imu(msg: Any, limits: InputLimits) -> YawRateSample:
    """sensor_msgs/Imu -> yaw rate r = angular_velocity.z (rad/s) and ay = linear_acceleration.y.

    An ay that is not finite or beyond ``max_lateral_acceleration`` becomes NaN.
    """
    return yaw_rate_reader(limits)(msg)


def speed_reader(limits: InputLimits) -> Callable[[Any], SpeedSample]:
    """``speed_from_twist`` with ``limits`` bound (the per-message form)."""
    max_speed = limits.max_speed

    def parse(msg: Any, stamp: int) -> SpeedSample:
        vx = float(msg.twist.linear.x)
        a = abs(vx)
        if not (a <= max_speed and a != _INF):
            check_limit("twist.linear.x", vx, max_speed)
        return SpeedSample(stamp, vx)

    return stamped_reader(parse)


def speed_from_twist(msg: Any, limits: InputLimits) -> SpeedSample:
    """geometry_msgs/TwistStamped -> Vx = twist.linear.x, m/s (negative when reversing)."""
    return speed_reader(limits)(msg)


def wheel_force_reader(wheel: int, limits: InputLimits) -> Callable[[Any], WheelForceSample]:
    """``wheel_force_from_wrench`` with ``wheel`` and ``limits`` bound (the per-message form)."""
    limit = limits.max_force
    max_vertical = limits.max_vertical_force

    def parse(msg: Any, stamp: int) -> WheelForceSample:
        force = msg.wrench.force
        fx = float(force.x)
        fy = float(force.y)
        fz = float(force.z)
        ax, ay, az = abs(fx), abs(fy), abs(fz)
        if not (
            ax <= limit
            and ay <= limit
            and az <= max_vertical
            and ax != _INF
            and ay != _INF
            and az != _INF
            and fz >= 0.0
        ):  # only then find which check fails, in the order x, y, z
            check_limit("wrench.force.x", fx, limit)
            check_limit("wrench.force.y", fy, limit)
            check_limit("wrench.force.z", fz, max_vertical)
            raise RejectedMessage("out_of_range", f"wrench.force.z = {fz:.6g} N is negative")
        return WheelForceSample(stamp, wheel, fx, fy, fz)

    return stamped_reader(parse)


def wheel_force_from_wrench(msg: Any, wheel: int, limits: InputLimits) -> WheelForceSample:
    """geometry_msgs/WrenchStamped (wheel frame) -> Fx, Fy, Fz of wheel ``wheel``, N."""
    return wheel_force_reader(wheel, limits)(msg)


def velocity_reader(limits: InputLimits) -> Callable[[Any], VelocitySample]:
    """``velocity_from_twist`` with ``limits`` bound (the per-message form)."""
    max_speed = limits.max_speed

    def parse(msg: Any, stamp: int) -> VelocitySample:
        linear = msg.twist.linear
        vx = check_limit("twist.linear.x", linear.x, max_speed)
        vy = check_limit("twist.linear.y", linear.y, max_speed)
        return VelocitySample(stamp, vx, vy)

    return stamped_reader(parse)


def velocity_from_twist(msg: Any, limits: InputLimits) -> VelocitySample:
    """geometry_msgs/TwistStamped of a velocity sensor -> (Vx, Vy) at the CoG, m/s."""
    return velocity_reader(limits)(msg)
