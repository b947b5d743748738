"""Input messages -> validated typed samples.

Each function reads only attributes, so an rclpy message and a ``rosbags``
dataclass of the same type are equally good. A message that cannot be turned
into a sample raises ``RejectedMessage`` with a short, fixed reason code (for
counting) and a human detail (for the log).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

from msg_adapters.samples import (
    SpeedSample,
    SteeringSample,
    VelocitySample,
    WheelForceSample,
    YawRateSample,
)


class RejectedMessage(ValueError):
    """A message was refused; ``reason`` is a short code such as ``non_finite``."""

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


def stamp_nanoseconds(header: Any) -> int:
    """Header stamp (builtin_interfaces/Time) as integer nanoseconds (exact)."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _check(name: str, value: float, limit: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise RejectedMessage("non_finite", f"{name} is {value}")
    if abs(value) > limit:
        raise RejectedMessage("out_of_range", f"|{name}| = {abs(value):.6g} exceeds {limit:.6g}")
    return value


def _bad_stamp(stamp: int) -> NoReturn:
    raise RejectedMessage("bad_stamp", f"header stamp {stamp} ns is not a positive time")


def _stamp(msg: Any) -> int:
    t = msg.header.stamp  # stamp_nanoseconds inlined (one call less per message)
    stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
    if stamp <= 0:
        _bad_stamp(stamp)
    return stamp


_INF = math.inf
# Per-message fast path of ``_check``: ``a <= limit and a != inf`` (a = |value|) is
# False exactly when _check would raise (NaN, +-inf, out of range); only then is
# _check called, to raise with its reason. Keeps the order of the checks.


def yaw_rate_reader(limits: InputLimits) -> Callable[[Any], YawRateSample]:
    """``yaw_rate_from_imu`` with ``limits`` bound (the per-message form)."""
    max_yaw_rate = limits.max_yaw_rate
    max_ay = limits.max_lateral_acceleration
    isfinite = math.isfinite
    nan = math.nan

    def read(msg: Any) -> YawRateSample:
        t = msg.header.stamp  # _stamp inlined (one call less per message)
        stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
        if stamp <= 0:
            _bad_stamp(stamp)
        yaw_rate = float(msg.angular_velocity.z)
        a = abs(yaw_rate)
        if not (a <= max_yaw_rate and a != _INF):
            _check("angular_velocity.z", yaw_rate, max_yaw_rate)
        ay = float(msg.linear_acceleration.y)
        if isfinite(ay):
            if abs(ay) > max_ay:
                ay = nan
        else:
            ay = nan
        return YawRateSample(stamp, yaw_rate, ay)

    return read


def yaw_rate_from_imu(msg: Any, limits: InputLimits) -> YawRateSample:
    """sensor_msgs/Imu -> yaw rate r = angular_velocity.z (rad/s) and ay = linear_acceleration.y.

    An ay that is not finite or beyond ``max_lateral_acceleration`` becomes NaN.
    """
    return yaw_rate_reader(limits)(msg)


def speed_reader(limits: InputLimits) -> Callable[[Any], SpeedSample]:
    """``speed_from_twist`` with ``limits`` bound (the per-message form)."""
    max_speed = limits.max_speed

    def read(msg: Any) -> SpeedSample:
        t = msg.header.stamp
        stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
        if stamp <= 0:
            _bad_stamp(stamp)
        vx = float(msg.twist.linear.x)
        a = abs(vx)
        if not (a <= max_speed and a != _INF):
            _check("twist.linear.x", vx, max_speed)
        return SpeedSample(stamp, vx)

    return read


def speed_from_twist(msg: Any, limits: InputLimits) -> SpeedSample:
    """geometry_msgs/TwistStamped -> Vx = twist.linear.x, m/s (negative when reversing)."""
    return speed_reader(limits)(msg)


def wheel_force_reader(wheel: int, limits: InputLimits) -> Callable[[Any], WheelForceSample]:
    """``wheel_force_from_wrench`` with ``wheel`` and ``limits`` bound (the per-message form)."""
    limit = limits.max_force
    max_vertical = limits.max_vertical_force

    def read(msg: Any) -> WheelForceSample:
        t = msg.header.stamp
        stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
        if stamp <= 0:
            _bad_stamp(stamp)
        force = msg.wrench.force
        fx = float(force.x)
        a = abs(fx)
        if not (a <= limit and a != _INF):
            _check("wrench.force.x", fx, limit)
        fy = float(force.y)
        a = abs(fy)
        if not (a <= limit and a != _INF):
            _check("wrench.force.y", fy, limit)
        fz = float(force.z)
        a = abs(fz)
        if not (a <= max_vertical and a != _INF):
            _check("wrench.force.z", fz, max_vertical)
        if fz < 0.0:
            raise RejectedMessage("out_of_range", f"wrench.force.z = {fz:.6g} N is negative")
        return WheelForceSample(stamp, wheel, fx, fy, fz)

    return read


def wheel_force_from_wrench(msg: Any, wheel: int, limits: InputLimits) -> WheelForceSample:
    """geometry_msgs/WrenchStamped (wheel frame) -> Fx, Fy, Fz of wheel ``wheel``, N."""
    return wheel_force_reader(wheel, limits)(msg)


def ackermann_angles(
    steer: float, wheelbase: float, track_front: float
) -> tuple[float, float, float, float]:
    """Front road-wheel angles from one mean angle with ideal Ackermann geometry, rad.

    Equation: cot(d_outer) - cot(d_inner) = E/L; with R = L / tan(d) the turn radius of
    the front-axle centre projected on the rear axle, tan(dL) = L / (R - E/2) and
    tan(dR) = L / (R + E/2) (positive d = left turn). Rear angles are 0.
    """
    if abs(steer) < 1e-9:
        return (steer, steer, 0.0, 0.0)
    radius = wheelbase / math.tan(steer)
    left = math.atan(wheelbase / (radius - 0.5 * track_front))
    right = math.atan(wheelbase / (radius + 0.5 * track_front))
    return (left, right, 0.0, 0.0)


_JOINT_INDEX: dict[tuple[tuple[str, ...], tuple[str, ...]], tuple[int | None, ...]] = {}
"""(message joint names, wanted joints) -> index of each wanted joint (None: absent)."""
_JOINT_INDEX_SIZE = 64


def joint_steering_reader(
    joint_names: Sequence[str], limits: InputLimits
) -> Callable[[Any], SteeringSample]:
    """``steering_from_joint_state`` with its joints and limits bound (per-message form)."""
    joints = tuple(joint_names)
    limit = limits.max_steer_angle
    cache = _JOINT_INDEX

    def read(msg: Any) -> SteeringSample:
        t = msg.header.stamp
        stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
        if stamp <= 0:
            _bad_stamp(stamp)
        names = tuple(msg.name)
        key = (names, joints)
        lookup = cache.get(key)
        if lookup is None:
            index = {name: i for i, name in enumerate(names)}
            lookup = tuple(index.get(joint) if joint else None for joint in joints)
            if len(cache) >= _JOINT_INDEX_SIZE:
                cache.clear()
            cache[key] = lookup
        positions = msg.position
        angles = []
        for wheel, joint in enumerate(joints):
            i = lookup[wheel]
            if i is None or i >= len(positions):
                if wheel < 2:
                    raise RejectedMessage("missing_joint", f"joint '{joint}' is not in the message")
                angles.append(0.0)
                continue
            value = float(positions[i])
            a = abs(value)
            if not (a <= limit and a != _INF):
                _check(f"position of '{joint}'", value, limit)
            angles.append(value)
        return SteeringSample(stamp, (angles[0], angles[1], angles[2], angles[3]))

    return read


def steering_from_joint_state(
    msg: Any,
    joint_names: Sequence[str],
    limits: InputLimits,
) -> SteeringSample:
    """sensor_msgs/JointState -> road-wheel angles (FL, FR, RL, RR), rad.

    ``joint_names`` gives the joint of each wheel in WHEELS order. A front joint
    that is absent rejects the message; an absent rear joint (or an empty name)
    means a rear angle of 0 (no rear steer).
    """
    return joint_steering_reader(joint_names, limits)(msg)


def steering_from_ackermann_joint(
    msg: Any,
    joint: str,
    wheelbase: float,
    track_front: float,
    limits: InputLimits,
) -> SteeringSample:
    """sensor_msgs/JointState with one mean front road-wheel angle -> four angles (Ackermann)."""
    stamp = _stamp(msg)
    try:
        i = list(msg.name).index(joint)
        value = msg.position[i]
    except (ValueError, IndexError):
        raise RejectedMessage("missing_joint", f"joint '{joint}' is not in the message") from None
    steer = _check(f"position of '{joint}'", value, limits.max_steer_angle)
    return SteeringSample(stamp, ackermann_angles(steer, wheelbase, track_front))


def velocity_reader(limits: InputLimits) -> Callable[[Any], VelocitySample]:
    """``velocity_from_twist`` with ``limits`` bound (the per-message form)."""
    max_speed = limits.max_speed

    def read(msg: Any) -> VelocitySample:
        stamp = _stamp(msg)
        linear = msg.twist.linear
        vx = _check("twist.linear.x", linear.x, max_speed)
        vy = _check("twist.linear.y", linear.y, max_speed)
        return VelocitySample(stamp, vx, vy)

    return read


def velocity_from_twist(msg: Any, limits: InputLimits) -> VelocitySample:
    """geometry_msgs/TwistStamped of a velocity sensor -> (Vx, Vy) at the CoG, m/s."""
    return velocity_reader(limits)(msg)
