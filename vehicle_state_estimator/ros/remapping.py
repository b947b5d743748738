"""Launch-argument remappings of the node's inputs (used by launch/estimator.launch.py).

Each input is subscribed under its relative default name from the parameter table
(``topics.imu`` = imu/data ...). A launch argument per input (and one prefix for the
four wheel-force topics) that differs from that default becomes a ROS remapping
``default:=value``; an absolute value is used as it is, a relative one resolves in the
node's namespace.
"""

from __future__ import annotations

from collections.abc import Mapping

from vehicle_state_estimator.parameters import SPECS
from vehicle_state_estimator.signals import WHEELS

INPUT_ARGUMENTS: dict[str, tuple[str, str]] = {
    "imu_topic": (SPECS["topics.imu"].default, "sensor_msgs/Imu: yaw rate"),
    "twist_topic": (SPECS["topics.twist"].default, "geometry_msgs/TwistStamped: speed"),
    "steering_topic": (
        SPECS["topics.steering"].default,
        "sensor_msgs/JointState: road-wheel angles",
    ),
    "velocity_sensor_topic": (
        SPECS["topics.velocity_sensor"].default,
        "geometry_msgs/TwistStamped: CoG velocity (measure_velocity only)",
    ),
}
"""Launch argument -> (the node's relative default input name, what it carries)."""

WHEEL_FORCES_PREFIX = SPECS["topics.wheel_forces.front_left"].default.rsplit("/", 1)[0]
"""Default prefix of the four wheel-force topics ('wheel_forces')."""


def remapping_pairs(values: Mapping[str, str]) -> list[tuple[str, str]]:
    """(from, to) for every input whose launch argument differs from its default name.

    Args:
        values: launch argument -> value (``INPUT_ARGUMENTS`` and ``wheel_forces_prefix``;
            a missing one keeps its default).
    """
    pairs = []
    for argument, (default, _) in INPUT_ARGUMENTS.items():
        target = values.get(argument, default)
        if target != default:
            pairs.append((default, target))
    prefix = values.get("wheel_forces_prefix", WHEEL_FORCES_PREFIX).rstrip("/")
    if prefix != WHEEL_FORCES_PREFIX:
        pairs += [(f"{WHEEL_FORCES_PREFIX}/{w}", f"{prefix}/{w}") for w in WHEELS]
    return pairs
