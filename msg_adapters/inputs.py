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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from msg_adapters.samples import (
    SpeedSample,
    SteeringSample,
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


def _check(name: str, value: float, limit: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise RejectedMessage("non_finite", f"{name} is {value}")
    if abs(value) > limit:
        raise RejectedMessage("out_of_range", f"|{name}| = {abs(value):.6g} exceeds {limit:.6g}")
    return value


def _stamp(msg: Any) -> int:
    """Header stamp (builtin_interfaces/Time) in integer ns (exact), refused unless positive.

    The one stamp parse of every reader.
    """
    t = msg.header.stamp
    stamp = int(t.sec) * 1_000_000_000 + int(t.nanosec)
    if stamp <= 0:
        raise RejectedMessage("bad_stamp", f"header stamp {stamp} ns is not a positive time")
    return stamp


_MALFORMED = (AttributeError, TypeError, ValueError, IndexError, OverflowError)
"""What reading a message of the wrong shape raises (RejectedMessage is re-raised first)."""


def _malformed(error: Exception) -> RejectedMessage:
    return RejectedMessage("malformed", f"{type(error).__name__}: {error}")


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
        stamp = 0
        try:
            stamp = _stamp(msg)
            yaw_rate = float(msg.angular_velocity.z)
            a = abs(yaw_rate)
            if not (a <= max_yaw_rate and a != _INF):
                _check("angular_velocity.z", yaw_rate, max_yaw_rate)
            ay = float(msg.linear_acceleration.y)
        except RejectedMessage as error:
            error.stamp_ns = stamp
            raise
        except _MALFORMED as error:
            raise _malformed(error) from None
        if not (isfinite(ay) and abs(ay) <= max_ay):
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
        stamp = 0
        try:
            stamp = _stamp(msg)
            vx = float(msg.twist.linear.x)
            a = abs(vx)
            if not (a <= max_speed and a != _INF):
                _check("twist.linear.x", vx, max_speed)
        except RejectedMessage as error:
            error.stamp_ns = stamp
            raise
        except _MALFORMED as error:
            raise _malformed(error) from None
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
        stamp = 0
        try:
            stamp = _stamp(msg)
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
        except RejectedMessage as error:
            error.stamp_ns = stamp
            raise
        except _MALFORMED as error:
            raise _malformed(error) from None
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


def _joint_names(msg: Any) -> tuple[str, ...]:
    """The JointState's names, refused unless one position per name and no name twice."""
    names = tuple(msg.name)
    n_positions = len(msg.position)
    if len(names) != n_positions:
        raise RejectedMessage(
            "joint_length_mismatch",
            f"JointState has {len(names)} name(s) and {n_positions} position(s)",
        )
    return names


def _check_unique(names: tuple[str, ...]) -> None:
    if len(set(names)) != len(names):
        twice = sorted({name for name in names if names.count(name) > 1})
        raise RejectedMessage("duplicate_joint", f"joint(s) {twice} named more than once")


_Lookup = tuple[tuple[int | None, ...], tuple[int | None, ...]]
_JOINT_INDEX: dict[tuple[tuple[str, ...], tuple[str, ...]], _Lookup] = {}
"""(message joint names, wanted joints) -> (index of each wanted joint (None: absent),
rank of that index among the present wanted joints)."""
_JOINT_INDEX_SIZE = 64


def joint_steering_reader(
    joint_names: Sequence[str], limits: InputLimits
) -> Callable[[Any], SteeringSample]:
    """``steering_from_joint_state`` with its joints and limits bound (per-message form).

    The reader is strict about the message's layout: as many positions as names, no
    name twice, and the order of the wanted joints in the message fixed by the first
    accepted message. A stream whose names change order (front-left and front-right
    swapped, say) is refused: its publisher has changed how positions map to wheels.
    """
    joints = tuple(joint_names)
    limit = limits.max_steer_angle
    cache = _JOINT_INDEX
    first_order: list[tuple[int | None, ...]] = []  # relative order of the wanted joints

    def lookup_of(names: tuple[str, ...]) -> _Lookup:
        _check_unique(names)
        index = {name: i for i, name in enumerate(names)}
        lookup = tuple(index.get(joint) if joint else None for joint in joints)
        if len(cache) >= _JOINT_INDEX_SIZE:
            cache.clear()
        cache[(names, joints)] = entry = (lookup, _order(lookup))
        return entry

    def read(msg: Any) -> SteeringSample:
        stamp = 0
        try:
            stamp = _stamp(msg)
            names = _joint_names(msg)
            entry = cache.get((names, joints))
            if entry is None:
                entry = lookup_of(names)
            lookup, order = entry
            positions = msg.position
            angles = []
            for wheel, joint in enumerate(joints):
                i = lookup[wheel]
                if i is None:
                    if wheel < 2:
                        raise RejectedMessage(
                            "missing_joint", f"joint '{joint}' is not in the message"
                        )
                    angles.append(0.0)
                    continue
                value = float(positions[i])
                a = abs(value)
                if not (a <= limit and a != _INF):
                    _check(f"position of '{joint}'", value, limit)
                angles.append(value)
            if not first_order:
                first_order.append(order)
            elif order != first_order[0] and _same_joints(order, first_order[0]):
                raise RejectedMessage(
                    "joint_order_changed",
                    f"steering joints now in the order {_ordered(joints, order)}, first "
                    f"{_ordered(joints, first_order[0])}: positions would go to other wheels",
                )
        except RejectedMessage as error:
            error.stamp_ns = stamp
            raise
        except _MALFORMED as error:
            raise _malformed(error) from None
        return SteeringSample(stamp, (angles[0], angles[1], angles[2], angles[3]))

    return read


def _order(lookup: tuple[int | None, ...]) -> tuple[int | None, ...]:
    """Rank of each wanted joint's index among the present ones (None: absent)."""
    present = sorted(i for i in lookup if i is not None)
    return tuple(None if i is None else present.index(i) for i in lookup)


def _same_joints(a: tuple[int | None, ...], b: tuple[int | None, ...]) -> bool:
    return all((x is None) == (y is None) for x, y in zip(a, b, strict=True))


def _ordered(joints: tuple[str, ...], order: tuple[int | None, ...]) -> list[str]:
    ranked = sorted(
        (rank, joint) for joint, rank in zip(joints, order, strict=True) if rank is not None
    )
    return [joint for _, joint in ranked]


def steering_from_joint_state(
    msg: Any,
    joint_names: Sequence[str],
    limits: InputLimits,
) -> SteeringSample:
    """sensor_msgs/JointState -> road-wheel angles (FL, FR, RL, RR), rad.

    ``joint_names`` gives the joint of each wheel in WHEELS order. A front joint
    that is absent rejects the message; an absent rear joint (or an empty name)
    means a rear angle of 0 (no rear steer). A message with a position count other
    than its name count, or a name twice, is refused.
    """
    return joint_steering_reader(joint_names, limits)(msg)


def steering_from_ackermann_joint(
    msg: Any,
    joint: str,
    wheelbase: float,
    track_front: float,
    limits: InputLimits,
) -> SteeringSample:
    """sensor_msgs/JointState with one mean front road-wheel angle -> four angles (Ackermann).

    Refused when the inner road wheel's angle would exceed ``max_steer_angle``.
    """
    stamp = 0
    try:
        stamp = _stamp(msg)
        names = _joint_names(msg)
        _check_unique(names)
        if joint not in names:
            raise RejectedMessage("missing_joint", f"joint '{joint}' is not in the message")
        value = msg.position[names.index(joint)]
        steer = _check(f"position of '{joint}'", value, limits.max_steer_angle)
        angles = ackermann_angles(steer, wheelbase, track_front)
        inner = max(abs(angles[0]), abs(angles[1]))
        if not inner <= limits.max_steer_angle:
            raise RejectedMessage(
                "out_of_range",
                f"mean angle {steer:.4g} rad gives an inner road-wheel angle of {inner:.4g} rad, "
                f"beyond {limits.max_steer_angle:.4g}",
            )
    except RejectedMessage as error:
        error.stamp_ns = stamp
        raise
    except _MALFORMED as error:
        raise _malformed(error) from None
    return SteeringSample(stamp, angles)


def velocity_reader(limits: InputLimits) -> Callable[[Any], VelocitySample]:
    """``velocity_from_twist`` with ``limits`` bound (the per-message form)."""
    max_speed = limits.max_speed

    def read(msg: Any) -> VelocitySample:
        stamp = 0
        try:
            stamp = _stamp(msg)
            linear = msg.twist.linear
            vx = _check("twist.linear.x", linear.x, max_speed)
            vy = _check("twist.linear.y", linear.y, max_speed)
        except RejectedMessage as error:
            error.stamp_ns = stamp
            raise
        except _MALFORMED as error:
            raise _malformed(error) from None
        return VelocitySample(stamp, vx, vy)

    return read


def velocity_from_twist(msg: Any, limits: InputLimits) -> VelocitySample:
    """geometry_msgs/TwistStamped of a velocity sensor -> (Vx, Vy) at the CoG, m/s."""
    return velocity_reader(limits)(msg)
