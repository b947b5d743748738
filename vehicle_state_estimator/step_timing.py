"""The inputs of a filter step and the settings of how their samples become steps.

Input names, the step policy (``TimingSettings``), the per-input stream checks and
degraded-input policy (``StreamSettings``), their durations in integer nanoseconds
(``TimingNs``, exact stamp arithmetic) and the refusal of a stamp (``StampRejected``).
The policy itself is described in ``step_assembler``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vehicle_state_estimator.signals import WHEELS

IMU = "imu"
TWIST = "twist"
STEERING = "steering"
VELOCITY_SENSOR = "velocity_sensor"
WHEEL_INPUTS: tuple[str, str, str, str] = tuple(f"wheel_{w}" for w in WHEELS)  # type: ignore[assignment]
ALL_INPUTS: tuple[str, ...] = (IMU, TWIST, STEERING, *WHEEL_INPUTS, VELOCITY_SENSOR)
TRIGGER_CHOICES: tuple[str, ...] = (IMU, TWIST, STEERING, *WHEEL_INPUTS)


@dataclass(frozen=True)
class TimingSettings:
    """How samples become steps.

    Attributes:
        trigger: input whose stamps define the steps (one of ``TRIGGER_CHOICES``).
        sensor_timeout: age beyond which a sample is stale at a step, s.
        sync_window: longest wait, in message time, for the other inputs of a step, s.
        max_step_dt: a gap (or backward jump) longer than this restarts timing, s.
        nominal_sample_time: dt of the first step after a (re)start, s.
        wheel_force_delay: the wheel-force samples describe the tyres this long before
            their header stamp, s (0: at it). A sample stamped t is used as the sample
            of t - wheel_force_delay, and a step waits that much longer for its forces.
    """

    trigger: str = IMU
    sensor_timeout: float = 0.05
    sync_window: float = 0.005
    max_step_dt: float = 0.5
    nominal_sample_time: float = 0.001
    wheel_force_delay: float = 0.0

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGER_CHOICES:
            raise ValueError(f"trigger must be one of {TRIGGER_CHOICES}, got {self.trigger!r}")
        for name in ("sensor_timeout", "sync_window", "max_step_dt", "nominal_sample_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.wheel_force_delay) and self.wheel_force_delay >= 0.0):
            raise ValueError(
                f"wheel_force_delay must be finite and >= 0, got {self.wheel_force_delay!r}"
            )


@dataclass(frozen=True)
class StreamSettings:
    """Per-input stream checks and the degraded-input policy (see the module docstring).

    Attributes:
        future_tolerance: a stamp ahead of the other inputs (or the clock) by more is
            refused, s (the assembler uses at least its ``sync_window``).
        jump_confirmations: agreeing out-of-line stamps that make a time jump (>= 2).
        min_interval_fraction: samples of one input closer than this fraction of its
            nominal period are refused (0 disables).
        nominal_periods: input name -> nominal sample period, s (absent: unknown).
        hold_inputs: inputs whose last value stands in while stale, for at most
            ``max_step_dt`` (those the model needs as inputs, not as measurements:
            steering; the speed of the bicycle).
        max_steer_rate: fastest plausible road-wheel steer rate, rad/s (0 disables the
            steering plausibility check).
        steer_step_tolerance: change of a steer angle allowed between two samples on
            top of ``max_steer_rate`` times their stamp difference (sensor noise), rad.
        frozen_time: an IMU or wheel-force sample whose values equal those of the
            input's samples for longer than this is refused (``frozen``: a stuck sensor
            or logger), s; 0 disables.
    """

    future_tolerance: float = 0.1
    jump_confirmations: int = 3
    min_interval_fraction: float = 0.5
    nominal_periods: tuple[tuple[str, float], ...] = ()
    hold_inputs: tuple[str, ...] = (STEERING,)
    max_steer_rate: float = 0.0
    steer_step_tolerance: float = 0.02
    frozen_time: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.frozen_time) and self.frozen_time >= 0.0):
            raise ValueError(f"frozen_time must be finite and >= 0, got {self.frozen_time!r}")
        if not (math.isfinite(self.max_steer_rate) and self.max_steer_rate >= 0.0):
            raise ValueError(f"max_steer_rate must be finite and >= 0, got {self.max_steer_rate!r}")
        if not (math.isfinite(self.steer_step_tolerance) and self.steer_step_tolerance >= 0.0):
            raise ValueError("steer_step_tolerance must be finite and >= 0")
        if not (math.isfinite(self.future_tolerance) and self.future_tolerance > 0.0):
            raise ValueError(
                f"future_tolerance must be finite and > 0, got {self.future_tolerance!r}"
            )
        if self.jump_confirmations < 2:
            raise ValueError("jump_confirmations must be >= 2 (one wild stamp is never a jump)")
        if not 0.0 <= self.min_interval_fraction < 1.0:
            raise ValueError("min_interval_fraction must be in [0, 1)")
        for name, period in self.nominal_periods:
            if name not in ALL_INPUTS or not (math.isfinite(period) and period > 0.0):
                raise ValueError(f"nominal period of {name!r} must be finite and > 0")


STALE_PERIODS = 2.5
"""A sample older than this many nominal periods of its input (or than sync_window if
longer; at most sensor_timeout) is stale: a silent input shows within a few steps of
its first missing message, a jitter of 1.5 periods or a lag within the sync window
is tolerated."""


class TimingNs:
    """The durations of the settings in integer nanoseconds (exact stamp arithmetic)."""

    __slots__ = (
        "ahead",
        "delay",
        "fresh",
        "frozen",
        "max_step_dt",
        "min_interval",
        "sensor_timeout",
        "sync_window",
    )

    def __init__(self, timing: TimingSettings, streams: StreamSettings) -> None:
        self.sensor_timeout = round(timing.sensor_timeout * 1e9)
        self.sync_window = round(timing.sync_window * 1e9)
        self.max_step_dt = round(timing.max_step_dt * 1e9)
        self.frozen = round(streams.frozen_time * 1e9)
        wheel_delay = round(timing.wheel_force_delay * 1e9)
        self.delay = {name: wheel_delay if name in WHEEL_INPUTS else 0 for name in ALL_INPUTS}
        """Per input, how long before its header stamp a sample describes the vehicle, ns."""
        self.ahead = round(max(streams.future_tolerance, timing.sync_window) * 1e9)
        intervals = {
            name: round(streams.min_interval_fraction * period * 1e9)
            for name, period in streams.nominal_periods
        }
        self.min_interval = {name: intervals.get(name, 0) for name in ALL_INPUTS}
        periods = dict(streams.nominal_periods)
        self.fresh = {
            name: min(
                self.sensor_timeout,
                max(round(STALE_PERIODS * periods[name] * 1e9), self.sync_window),
            )
            if name in periods
            else self.sensor_timeout
            for name in ALL_INPUTS
        }


class StampRejected(ValueError):
    """A sample's stamp does not fit its input's stream (``reason`` is a short code)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail
