"""The inputs a configuration needs, and the adapter (message -> sample) of each.

The readers have their constants (limits, steering joints, geometry) bound, so that a
message costs one Python call.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from msg_adapters import inputs as adapters
from msg_adapters import steering as steering_readers
from msg_adapters.samples import Sample
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.step_timing import (
    IMU,
    STEERING,
    TWIST,
    VELOCITY_SENSOR,
    WHEEL_INPUTS,
)


def expected_inputs(config: Configuration) -> tuple[str, ...]:
    """Inputs the model needs at every step (the velocity sensor only for the variant)."""
    names = (IMU, TWIST, STEERING, *WHEEL_INPUTS)
    return (*names, VELOCITY_SENSOR) if config.filter.measure_velocity else names


def sample_readers(config: Configuration) -> dict[str, Callable[[Any], Sample]]:
    """Input name -> adapter turning a message of that input into a sample."""
    limits = config.limits
    vehicle = config.filter.vehicle
    # Readers with their constants bound: one Python call per message.
    if config.steering.mode == "ackermann":
        joint = config.steering.ackermann_joint
        wheelbase = vehicle.cog_to_front_axle + vehicle.cog_to_rear_axle
        track_front = vehicle.track_front

        steering = steering_readers.ackermann_steering_reader(joint, wheelbase, track_front, limits)
    else:
        steering = steering_readers.joint_steering_reader(config.steering.joint_names, limits)

    readers: dict[str, Callable[[Any], Sample]] = {
        IMU: adapters.yaw_rate_reader(limits),
        TWIST: adapters.speed_reader(limits),
        STEERING: steering,
        VELOCITY_SENSOR: adapters.velocity_reader(limits),
    }
    for wheel, name in enumerate(WHEEL_INPUTS):
        readers[name] = adapters.wheel_force_reader(wheel, limits)
    return readers
