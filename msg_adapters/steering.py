"""sensor_msgs/JointState -> road-wheel steer angles (FL, FR, RL, RR), rad.

Two layouts: one joint per wheel (``joint_steering_reader``; strict about names and
positions, see there), or one mean front angle turned into four by ideal Ackermann
geometry (``ackermann_steering_reader``). Refusals are ``RejectedMessage`` as for every
reader of ``inputs``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from msg_adapters.inputs import InputLimits, RejectedMessage, check_limit, stamped_reader
from msg_adapters.samples import SteeringSample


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

    def parse(msg: Any, stamp: int) -> SteeringSample:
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
                    raise RejectedMessage("missing_joint", f"joint '{joint}' is not in the message")
                angles.append(0.0)
                continue
            value = float(positions[i])
            a = abs(value)
            if not (a <= limit and a != math.inf):
                check_limit(f"position of '{joint}'", value, limit)
            angles.append(value)
        if not first_order:
            first_order.append(order)
        elif order != first_order[0] and _same_joints(order, first_order[0]):
            raise RejectedMessage(
                "joint_order_changed",
                f"steering joints now in the order {_ordered(joints, order)}, first "
                f"{_ordered(joints, first_order[0])}: positions would go to other wheels",
            )
        return SteeringSample(stamp, (angles[0], angles[1], angles[2], angles[3]))

    return stamped_reader(parse)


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


def ackermann_steering_reader(
    joint: str, wheelbase: float, track_front: float, limits: InputLimits
) -> Callable[[Any], SteeringSample]:
    """``steering_from_ackermann_joint`` with its joint, geometry and limits bound."""
    max_angle = limits.max_steer_angle

    def parse(msg: Any, stamp: int) -> SteeringSample:
        names = _joint_names(msg)
        _check_unique(names)
        if joint not in names:
            raise RejectedMessage("missing_joint", f"joint '{joint}' is not in the message")
        value = msg.position[names.index(joint)]
        steer = check_limit(f"position of '{joint}'", value, max_angle)
        angles = ackermann_angles(steer, wheelbase, track_front)
        inner = max(abs(angles[0]), abs(angles[1]))
        if not inner <= max_angle:
            raise RejectedMessage(
                "out_of_range",
                f"mean angle {steer:.4g} rad gives an inner road-wheel angle of {inner:.4g} rad, "
                f"beyond {max_angle:.4g}",
            )
        return SteeringSample(stamp, angles)

    return stamped_reader(parse)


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
    return ackermann_steering_reader(joint, wheelbase, track_front, limits)(msg)
