"""Messages in, estimates out: adapters -> step assembler -> estimator.

This is the one code path shared by the live node and the offline replay: both
hand it ``(input name, message)`` pairs in arrival order and get back the
estimates those messages release. It counts everything that goes wrong (for the
diagnostics) and never raises on bad data.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from msg_adapters import inputs as adapters
from msg_adapters.samples import Sample
from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.signals import Estimate
from vehicle_state_estimator.step_assembler import (
    ALL_INPUTS,
    IMU,
    STEERING,
    TWIST,
    VELOCITY_SENSOR,
    WHEEL_INPUTS,
    StampRejected,
    StepAssembler,
)

RejectCallback = Callable[[str, str, str], None]
"""Called as (input name, reason code, human detail) for every refused message."""


@dataclass
class InputStatistics:
    """Counters of one input (message-time based, so replay and live agree)."""

    received: int = 0
    accepted: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    stale_steps: int = 0
    last_stamp_ns: int | None = None
    """Stamp of the newest accepted sample, integer ns (None before the first)."""
    first_stamp_ns: int | None = None
    """Stamp of the first accepted sample, integer ns (None before the first)."""

    @property
    def last_stamp(self) -> float:
        """Stamp of the newest accepted sample, s (NaN before the first)."""
        stamp = self.last_stamp_ns
        return math.nan if stamp is None else stamp * 1e-9

    @last_stamp.setter
    def last_stamp(self, seconds: float) -> None:
        self.last_stamp_ns = None if math.isnan(seconds) else round(seconds * 1e9)

    @property
    def first_stamp(self) -> float:
        """Stamp of the first accepted sample, s (NaN before the first)."""
        stamp = self.first_stamp_ns
        return math.nan if stamp is None else stamp * 1e-9

    @first_stamp.setter
    def first_stamp(self, seconds: float) -> None:
        self.first_stamp_ns = None if math.isnan(seconds) else round(seconds * 1e9)

    def rate_hz(self) -> float:
        """Mean rate of accepted samples over their stamps, Hz (NaN before two samples)."""
        span = self.last_stamp - self.first_stamp
        return (self.accepted - 1) / span if self.accepted > 1 and span > 0 else math.nan


@dataclass
class PipelineStatistics:
    """Everything the diagnostics report, ROS-free.

    Attributes:
        inputs: per-input counters.
        steps: filter steps run or held.
        held: held steps by reason.
        resets: filter re-initialisations (timing restarts, numerical resets, service calls).
        covariance_repairs: steps at which the covariance was repaired.
        observable_steps: steps at which the stiffness was observable.
        nis: recent (NIS, dof) pairs, for the consistency check.
        step_time_s: recent wall-clock durations of estimator steps, s.
    """

    inputs: dict[str, InputStatistics] = field(
        default_factory=lambda: {name: InputStatistics() for name in ALL_INPUTS}
    )
    steps: int = 0
    held: Counter[str] = field(default_factory=Counter)
    resets: int = 0
    covariance_repairs: int = 0
    observable_steps: int = 0
    last_observable: bool = False
    last_stamp: float = math.nan
    nis: deque[tuple[float, int]] = field(default_factory=lambda: deque(maxlen=1000))
    step_time_s: deque[float] = field(default_factory=lambda: deque(maxlen=1000))

    def total_rejected(self) -> int:
        """All refused messages of all inputs."""
        return sum(sum(s.rejected.values()) for s in self.inputs.values())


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

        def steering(message: Any) -> Sample:
            return adapters.steering_from_ackermann_joint(
                message, joint, wheelbase, track_front, limits
            )
    else:
        steering = adapters.joint_steering_reader(config.steering.joint_names, limits)

    readers: dict[str, Callable[[Any], Sample]] = {
        IMU: adapters.yaw_rate_reader(limits),
        TWIST: adapters.speed_reader(limits),
        STEERING: steering,
        VELOCITY_SENSOR: adapters.velocity_reader(limits),
    }
    for wheel, name in enumerate(WHEEL_INPUTS):
        readers[name] = adapters.wheel_force_reader(wheel, limits)
    return readers


class EstimationPipeline:
    """Adapters, step assembler and estimator of one vehicle, fed message by message."""

    def __init__(self, config: Configuration, on_reject: RejectCallback | None = None) -> None:
        """Build the estimator (compiling its kernels) and the assembler for ``config``."""
        self._config = config
        self._estimator = Estimator(config.filter)
        self._assembler = StepAssembler(config.timing, expected_inputs(config))
        self._readers = sample_readers(config)
        self._on_reject = on_reject
        self.statistics = PipelineStatistics()

    @property
    def config(self) -> Configuration:
        """The configuration in force."""
        return self._config

    @property
    def estimator(self) -> Estimator:
        """The estimator (for its names and settings; step it only through ``ingest``)."""
        return self._estimator

    def inputs(self) -> tuple[str, ...]:
        """Inputs to subscribe to / read from a bag."""
        return expected_inputs(self._config)

    def reconfigure(self, config: Configuration) -> None:
        """Apply a new configuration live (same model and wiring); next step uses it.

        Raises:
            ValueError: the estimator refuses the change (different layout).
        """
        self._estimator.retune(config.filter)
        self._assembler.set_timing(config.timing)
        self._readers = sample_readers(config)
        self._config = config

    def reset(self) -> None:
        """Re-initialise the filter and forget buffered samples."""
        self._estimator.reset()
        self._assembler.reset()
        self.statistics.resets += 1

    def _reject(self, name: str, reason: str, detail: str) -> None:
        self.statistics.inputs[name].rejected[reason] += 1
        if self._on_reject is not None:
            self._on_reject(name, reason, detail)

    def ingest(self, name: str, message: Any) -> list[Estimate]:
        """Feed one message of input ``name``; return the estimates it releases (often 0 or 1)."""
        stats = self.statistics.inputs[name]
        stats.received += 1
        try:
            sample = self._readers[name](message)
            steps = self._assembler.add(name, sample)
        except (adapters.RejectedMessage, StampRejected) as error:
            self._reject(name, error.reason, error.detail)
            return []
        except (AttributeError, TypeError, IndexError) as error:
            self._reject(name, "malformed", f"{type(error).__name__}: {error}")
            return []
        stats.accepted += 1
        stats.last_stamp_ns = stamp = sample.stamp_ns
        if stats.first_stamp_ns is None:
            stats.first_stamp_ns = stamp
        return self._run(steps) if steps else steps

    def ingest_many(self, items: Iterable[tuple[str, Any]]) -> list[Estimate]:
        """Feed ``(input name, message)`` pairs in order; return the estimates they release.

        Exactly ``ingest`` applied to each pair in turn (same adapters, same assembler,
        same statistics after every message, same rejections and callbacks), with the
        per-message lookups done once per call: for a batch at hand, such as a bag.
        An unknown input name raises ``KeyError`` as in ``ingest`` (the estimates of
        the pairs before it are then not returned).
        """
        estimates: list[Estimate] = []
        inputs = self.statistics.inputs
        readers = self._readers
        add = self._assembler.add
        run = self._run
        rejections = (adapters.RejectedMessage, StampRejected)
        malformed = (AttributeError, TypeError, IndexError)
        for name, message in items:
            stats = inputs[name]
            stats.received += 1
            try:
                sample = readers[name](message)
                steps = add(name, sample)
            except rejections as error:
                self._reject(name, error.reason, error.detail)
                readers = self._readers  # the callback may have reconfigured
                continue
            except malformed as error:
                self._reject(name, "malformed", f"{type(error).__name__}: {error}")
                readers = self._readers
                continue
            stats.accepted += 1
            stats.last_stamp_ns = stamp = sample.stamp_ns
            if stats.first_stamp_ns is None:
                stats.first_stamp_ns = stamp
            if steps:
                run(steps, estimates)
        return estimates

    def flush(self) -> list[Estimate]:
        """Run every step still waiting for inputs (end of a bag)."""
        return self._run(self._assembler.flush())

    def _run(self, steps: list[Any], estimates: list[Estimate] | None = None) -> list[Estimate]:
        """Run ``steps``; their estimates are appended to ``estimates`` (default: a new list)."""
        if estimates is None:
            estimates = []
        stats = self.statistics
        step_fn = self._estimator.step
        perf_counter = time.perf_counter
        record_time = stats.step_time_s.append
        isfinite = math.isfinite
        append = estimates.append
        for step in steps:
            if step.restarted and stats.steps > 0:
                self._estimator.reset()
                stats.resets += 1
            for name in step.stale_inputs:
                stats.inputs[name].stale_steps += 1
            signals = step.signals
            started = perf_counter()
            estimate = step_fn(signals)
            record_time(perf_counter() - started)
            if estimate.stamp_ns != signals.stamp_ns:  # the estimator sets it; other stamps
                estimate = replace(estimate, stamp_ns=signals.stamp_ns)
            stats.steps += 1
            stats.last_stamp = estimate.stamp
            health = estimate.health
            if health.held:
                stats.held[health.hold_reason or "held"] += 1
            if health.covariance_repaired:
                stats.covariance_repairs += 1
            if health.reset:
                stats.resets += 1
            if health.nis_dof > 0 and isfinite(health.nis):
                stats.nis.append((health.nis, health.nis_dof))
            observable = health.stiffness_observable
            stats.last_observable = observable
            if observable:
                stats.observable_steps += 1
            append(estimate)
        return estimates
