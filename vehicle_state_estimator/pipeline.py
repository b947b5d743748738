"""Messages in, estimates out: adapters -> step assembler -> estimator -> validity.

This is the one code path shared by the live node and the offline replay: both
hand it ``(input name, message)`` pairs in arrival order and get back the
estimates those messages release. It counts everything that goes wrong (for the
diagnostics) and never raises on bad data.

Validity: every step is judged ``VALID``, ``DEGRADED`` or ``INVALID``
(``statistics.status``, with its reasons). Only valid and degraded estimates are
returned (published); an invalid step -- the estimator held (speed below the
minimum, steering missing beyond ``input_hold_time``: the filter keeps running on its last
value up to ``max_step_dt`` and restarts when it returns after longer), the speed or
every wheel missing beyond ``input_hold_time``, or an absurd estimate (``robustness.implausible``,
after which the filter is reset) -- returns nothing, so that a frozen or garbage
estimate is never published as if it were one. Degraded: some input stale or held
(its rows dropped, its last value standing in), or the covariance was repaired.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.stats import chi2

from msg_adapters import inputs as adapters
from msg_adapters.samples import Sample
from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.robustness import (
    RobustnessSettings,
    check_configuration,
    implausible,
    robustness_settings,
)
from vehicle_state_estimator.signals import Estimate, VehicleSignals
from vehicle_state_estimator.step_assembler import (
    ALL_INPUTS,
    IMU,
    STEERING,
    TWIST,
    VELOCITY_SENSOR,
    WHEEL_INPUTS,
    AssembledStep,
    StampRejected,
    StepAssembler,
)

RejectCallback = Callable[[str, str, str], None]
"""Called as (input name, reason code, human detail) for every refused message."""

NoticeCallback = Callable[[str, str, str], None]
"""Called as (level "info" | "warn" | "error", key, text) for events worth a log line:
time jumps, filter resets, validity changes, kernel building."""

VALID, DEGRADED, INVALID = "valid", "degraded", "invalid"

NIS_QUANTILE = 0.99
"""A step's NIS above chi2.ppf(NIS_QUANTILE, dof) counts as high (1 % of a consistent filter)."""

GAP_FACTOR = 1.5
"""A step whose dt exceeds this many nominal sample times is a gap: predicted through."""

_NIS_HIGH = tuple(float(chi2.ppf(NIS_QUANTILE, dof)) if dof else math.inf for dof in range(33))


@dataclass(frozen=True)
class StepStatus:
    """Validity of the latest step: ``level`` (VALID / DEGRADED / INVALID) and why."""

    level: str = INVALID
    reasons: tuple[str, ...] = ("no filter step yet",)
    stamp_ns: int = -1


@dataclass
class InputStatistics:
    """Counters of one input (message-time based, so replay and live agree)."""

    received: int = 0
    accepted: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    stale_steps: int = 0
    substituted_steps: int = 0
    missed: int = 0
    """Messages missing by the stamps (gaps longer than 1.5 expected periods)."""
    lost: int = 0
    """Messages the middleware reported lost."""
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

    Counters are cumulative; the diagnostics judge their change over a window.

    Attributes:
        inputs: per-input counters.
        steps: filter steps run or held.
        held: held steps by reason.
        resets: filter re-initialisations (timing restarts, numerical resets, service calls).
        divergences: resets because the filter diverged (numerical, or an absurd estimate).
        time_jumps: confirmed time jumps (each also a reset).
        covariance_repairs: steps at which the covariance was repaired.
        observable_steps: steps at which the stiffness was observable.
        valid_steps, degraded_steps, invalid_steps: steps by validity.
        invalid: invalid steps by reason.
        degraded: degraded steps by reason.
        gated: measurement rows refused by the filter's innovation gate, by row.
        nis_sum, nis_dof_sum, nis_steps, nis_high: sum of NIS, of its degrees of freedom,
            updates, and updates with NIS above its per-step chi-square NIS_QUANTILE.
        predicted_steps: prediction-only sub-steps run through trigger gaps.
        status: validity of the latest step.
        nis: recent (NIS, dof) pairs.
        step_time_s: recent wall-clock durations of estimator steps, s.
    """

    inputs: dict[str, InputStatistics] = field(
        default_factory=lambda: {name: InputStatistics() for name in ALL_INPUTS}
    )
    steps: int = 0
    held: Counter[str] = field(default_factory=Counter)
    resets: int = 0
    divergences: int = 0
    time_jumps: int = 0
    covariance_repairs: int = 0
    observable_steps: int = 0
    last_observable: bool = False
    last_stamp: float = math.nan
    valid_steps: int = 0
    degraded_steps: int = 0
    invalid_steps: int = 0
    invalid: Counter[str] = field(default_factory=Counter)
    degraded: Counter[str] = field(default_factory=Counter)
    gated: Counter[str] = field(default_factory=Counter)
    nis_sum: float = 0.0
    nis_dof_sum: int = 0
    nis_steps: int = 0
    nis_high: int = 0
    predicted_steps: int = 0
    status: StepStatus = field(default_factory=StepStatus)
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

    def __init__(
        self,
        config: Configuration,
        on_reject: RejectCallback | None = None,
        on_notice: NoticeCallback | None = None,
    ) -> None:
        """Build the estimator (compiling its kernels) and the assembler for ``config``.

        Raises:
            ValueError: ``config`` fails ``robustness.check_configuration``.
        """
        check_configuration(config)
        self._on_reject = on_reject
        self._on_notice = on_notice
        self.statistics = PipelineStatistics()
        backend = config.filter.backend
        if backend == "numba":
            self._notice(
                "info",
                "building",
                "building the numba UKF kernels (compiled on the first start of an install, "
                "20-40 s; loaded from the cache afterwards)",
            )
        started = time.perf_counter()
        self._estimator = Estimator(config.filter)
        self._notice(
            "info", "built", f"{backend} UKF ready in {time.perf_counter() - started:.1f} s"
        )
        self._robust = robustness_settings(config)
        self._assembler = StepAssembler(
            config.timing, expected_inputs(config), self._robust.streams
        )
        self._config = config
        self._derive(config)
        self._reset_requested = False
        self._last_reasons: tuple[str, ...] = ()
        self._outage: set[str] = set()  # inputs missing beyond max_step_dt (reset on return)

    def _derive(self, config: Configuration) -> None:
        """What the per-message and per-step paths read of the configuration."""
        robust = self._robust
        self._readers = sample_readers(config)
        periods = {name: round(1e9 / rate) for name, rate in robust.expected_rates.items()}
        self._periods_ns = {name: periods.get(name, 0) for name in ALL_INPUTS}
        # a stamp gap longer than 1.5 periods means messages missing
        self._gaps_ns = {
            name: period + (period >> 1) if period else 1 << 62
            for name, period in self._periods_ns.items()
        }
        self._hold_ns = round(robust.input_hold_time * 1e9)
        self._needs_speed = config.filter.model == "bicycle"
        self._expected = frozenset(expected_inputs(config))
        self._nominal_dt = config.timing.nominal_sample_time
        self._gap_dt = GAP_FACTOR * config.timing.nominal_sample_time

    @property
    def config(self) -> Configuration:
        """The configuration in force."""
        return self._config

    @property
    def robustness(self) -> RobustnessSettings:
        """The fault policy in force (for the diagnostics)."""
        return self._robust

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
            ValueError: the estimator or ``check_configuration`` refuses the change.
        """
        check_configuration(config)
        self._estimator.retune(config.filter)
        self._robust = robustness_settings(config)
        self._assembler.set_timing(config.timing, self._robust.streams)
        self._config = config
        self._derive(config)

    def reset(self) -> None:
        """Re-initialise the filter and forget buffered samples (counted once)."""
        self._estimator.reset()
        self._assembler.reset()
        self.statistics.resets += 1
        self._reset_requested = True  # the restart of the next step is this reset

    def report_lost(self, name: str, count: int) -> None:
        """The middleware reports ``count`` messages of ``name`` lost (counted, logged)."""
        if count > 0:
            self.statistics.inputs[name].lost += count
            self._notice("warn", f"lost.{name}", f"{name}: {count} message(s) lost in transport")

    def _reject(self, name: str, reason: str, detail: str) -> None:
        self.statistics.inputs[name].rejected[reason] += 1
        if self._on_reject is not None:
            self._on_reject(name, reason, detail)

    def _notice(self, level: str, key: str, text: str) -> None:
        if self._on_notice is not None:
            self._on_notice(level, key, text)

    def ingest(self, name: str, message: Any, now_ns: int = 0) -> list[Estimate]:
        """Feed one message of input ``name``; return the estimates it releases (often 0 or 1).

        ``now_ns``: the receiver's clock (0: unknown), for the ``stamp_ahead`` check.
        """
        return self.ingest_many(((name, message),), now_ns)

    def ingest_many(self, items: Iterable[tuple[str, Any]], now_ns: int = 0) -> list[Estimate]:
        """Feed ``(input name, message)`` pairs in order; return the estimates they release.

        Each pair goes through the adapter of its input and the assembler, with the
        statistics updated and the callbacks called after every message; the steps
        released run in order. An unknown input name raises ``KeyError`` (the estimates
        of the pairs before it are then not returned).
        """
        estimates: list[Estimate] = []
        inputs = self.statistics.inputs
        readers = self._readers
        assembler = self._assembler
        add = assembler.add
        run = self._run
        periods = self._periods_ns
        gaps = self._gaps_ns
        malformed = (AttributeError, TypeError, IndexError)
        for name, message in items:
            stats = inputs[name]
            stats.received += 1
            try:
                sample = readers[name](message)
                steps = add(name, sample, now_ns)
            except adapters.RejectedMessage as error:
                self._reject(name, error.reason, error.detail)
                if error.stamp_ns > 0:
                    assembler.mark_refused(name, error.stamp_ns)
                readers = self._readers  # the callback may have reconfigured
                continue
            except StampRejected as error:
                self._reject(name, error.reason, error.detail)
                readers = self._readers
                if assembler.events:
                    self._drain_events()
                continue
            except malformed as error:
                self._reject(name, "malformed", f"{type(error).__name__}: {error}")
                readers = self._readers
                continue
            stats.accepted += 1
            previous = stats.last_stamp_ns
            stats.last_stamp_ns = stamp = sample.stamp_ns
            if previous is None:
                stats.first_stamp_ns = stamp
            elif stamp - previous > gaps[name]:
                period = periods[name]
                stats.missed += (stamp - previous + (period >> 1)) // period - 1
            if assembler.events:
                self._drain_events()
            if steps:
                run(steps, estimates)
        return estimates

    def _drain_events(self) -> None:
        events = self._assembler.events
        for kind, detail in events:
            if kind == "time_jump":
                self.statistics.time_jumps += 1
            self._notice("warn", kind, detail)
        events.clear()

    def flush(self) -> list[Estimate]:
        """Run every step still waiting for inputs (end of a bag)."""
        return self._run(self._assembler.flush())

    def _run(
        self, steps: list[AssembledStep], estimates: list[Estimate] | None = None
    ) -> list[Estimate]:
        """Run ``steps``; their publishable estimates are appended to ``estimates``."""
        if estimates is None:
            estimates = []
        stats = self.statistics
        step_fn = self._estimator.step
        perf_counter = time.perf_counter
        record_time = stats.step_time_s.append
        isfinite = math.isfinite
        append = estimates.append
        high = _NIS_HIGH
        robust = self._robust
        max_speed, max_sideslip = robust.max_speed, robust.max_sideslip
        for step in steps:
            if step.restarted and stats.steps > 0 and not self._reset_requested:
                self._estimator.reset()
                stats.resets += 1
                self._notice(
                    "warn", "restart", "timing restarted (stamp gap or jump): filter re-initialised"
                )
            self._reset_requested = False
            signals = step.signals
            if self._outage:
                self._end_outage(step)
            if signals.dt > self._gap_dt and not step.restarted:
                signals = self._predict_through(signals)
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
                stats.divergences += 1
                self._notice("error", "diverged", "filter diverged (numerical): re-initialised")
            dof = health.nis_dof
            if dof > 0 and isfinite(health.nis):
                nis = health.nis
                stats.nis.append((nis, dof))
                stats.nis_sum += nis
                stats.nis_dof_sum += dof
                stats.nis_steps += 1
                if nis > high[dof if dof < 33 else 32]:
                    stats.nis_high += 1
            gated = getattr(health, "gated_rows", ())
            if gated:
                for row in gated:
                    stats.gated[row] += 1
            observable = health.stiffness_observable
            stats.last_observable = observable
            if observable:
                stats.observable_steps += 1
            if (
                step.stale_inputs
                or health.held
                or health.reset
                or health.covariance_repaired
                or gated
            ):
                level = self._judge(step, estimate, gated)
            else:
                absurd = implausible(estimate, max_speed, max_sideslip, False)
                level = self._absurd(estimate, absurd) if absurd else VALID
                if level is VALID:
                    stats.valid_steps += 1
                    if self._last_reasons:
                        self._set_status(VALID, (), estimate.stamp_ns)
                    else:
                        stats.status = _VALID_STATUS
            if level is not INVALID:
                append(estimate)
        return estimates

    def _end_outage(self, step: AssembledStep) -> None:
        """An input that was missing beyond max_step_dt is back: the state is stale, restart."""
        back = sorted(name for name in self._outage if name not in step.stale_inputs)
        if back:
            self._outage.difference_update(back)
            self._estimator.reset()
            self.statistics.resets += 1
            self._notice(
                "warn",
                "outage",
                f"{', '.join(back)} back after more than max_step_dt: filter re-initialised",
            )

    def _predict_through(self, signals: VehicleSignals) -> VehicleSignals:
        """A trigger gap (dt > GAP_FACTOR nominal steps): predict in nominal steps first.

        The sub-steps use this step's inputs and no measurement (the covariance grows);
        the step itself then runs over the remainder of the gap. One long Euler step of
        the process model would not be accurate.
        """
        nominal = self._nominal_dt
        count = int(signals.dt / nominal + 0.5) - 1
        nan4 = np.full(4, math.nan)
        blank = replace(
            signals,
            dt=nominal,
            yaw_rate=math.nan,
            fy=nan4,
            fz=nan4,
            sensor_vx=math.nan,
            sensor_vy=math.nan,
            speed=signals.speed if self._needs_speed else math.nan,
        )
        step = self._estimator.step
        for _ in range(count):
            step(blank)
        self.statistics.predicted_steps += count
        return replace(signals, dt=signals.dt - count * nominal)

    def _absurd(self, estimate: Estimate, reason: str) -> str:
        """An absurd estimate: never published; the filter restarts (ERROR)."""
        stats = self.statistics
        self._estimator.reset()
        stats.resets += 1
        stats.divergences += 1
        text = f"absurd estimate ({reason}): not published, filter re-initialised"
        self._notice("error", "absurd", text)
        stats.invalid_steps += 1
        stats.invalid["absurd estimate"] += 1
        self._set_status(INVALID, (text,), estimate.stamp_ns)
        return INVALID

    def _judge(self, step: AssembledStep, estimate: Estimate, gated: tuple[str, ...]) -> str:
        """Validity of a step that is not plainly valid; updates the status and counters."""
        stats = self.statistics
        health = estimate.health
        invalid: list[str] = []
        degraded: list[str] = []
        stamp = step.signals.stamp_ns
        if health.held:
            invalid.append(f"filter held: {health.hold_reason}")
        if health.reset:
            invalid.append("filter re-initialised (numerical divergence)")
        missing_wheels = 0
        for name in step.stale_inputs:
            inputs = stats.inputs[name]
            inputs.stale_steps += 1
            last = inputs.last_stamp_ns
            age = math.inf if last is None else (stamp - last) * 1e-9
            held_value = name in step.substituted
            if held_value:
                inputs.substituted_steps += 1
            if name in WHEEL_INPUTS:
                if last is None or stamp - last > self._hold_ns:
                    missing_wheels += 1
                degraded.append(f"{name} missing ({age:.3f} s): its rows dropped")
            elif name == TWIST and not held_value and not self._needs_speed:
                if last is None or stamp - last > self._hold_ns:
                    invalid.append(f"{name} missing for {age:.3f} s (> input_hold_time)")
                else:
                    degraded.append(f"{name} missing ({age:.3f} s): speed row dropped")
            elif held_value:
                if age > self._hold_ns * 1e-9:
                    invalid.append(
                        f"{name} missing for {age:.3f} s (> input_hold_time): the filter runs "
                        "on its last value, not published"
                    )
                else:
                    degraded.append(f"{name} missing ({age:.3f} s): last value held")
            elif name in (TWIST, STEERING):
                invalid.append(f"{name} missing for {age:.3f} s (> max_step_dt)")
                self._outage.add(name)
            elif name == VELOCITY_SENSOR:
                degraded.append(f"{name} missing ({age:.3f} s): its row dropped")
            else:
                degraded.append(f"{name} missing ({age:.3f} s)")
        if missing_wheels == len(WHEEL_INPUTS):
            invalid.append("every wheel missing for longer than input_hold_time")
        if health.covariance_repaired:
            degraded.append("covariance repaired")
        if gated:
            degraded.append(f"innovation gate refused {', '.join(gated)}")
        if not invalid:
            absurd = implausible(estimate, self._robust.max_speed, self._robust.max_sideslip)
            if absurd:
                return self._absurd(estimate, absurd)
        if invalid:
            stats.invalid_steps += 1
            for reason in invalid:
                stats.invalid[_reason_key(reason)] += 1
            self._set_status(INVALID, tuple(invalid + degraded), stamp)
            return INVALID
        stats.degraded_steps += 1
        for reason in degraded:
            stats.degraded[_reason_key(reason)] += 1
        self._set_status(DEGRADED, tuple(degraded), stamp)
        return DEGRADED

    def _set_status(self, level: str, reasons: tuple[str, ...], stamp_ns: int) -> None:
        stats = self.statistics
        previous = stats.status
        stats.status = StepStatus(level, reasons, stamp_ns)
        keys = tuple(_reason_key(r) for r in reasons)
        if level != previous.level or keys != self._last_reasons:
            text = f"estimate {level}" + (": " + "; ".join(reasons) if reasons else "")
            severity = {VALID: "info", DEGRADED: "warn", INVALID: "error"}[level]
            self._notice(severity, "status", text)
        self._last_reasons = keys


_VALID_STATUS = StepStatus(VALID, (), -1)


def _reason_key(reason: str) -> str:
    """A reason without its numbers (for counting and for change detection)."""
    return reason.split(" (", 1)[0].split(":", 1)[0]
