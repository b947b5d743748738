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
(its rows dropped, its last value standing in), an axle's lateral forces disagreeing
left/right (``wheel_force_check``: a wheel's wrong Fy calibration; that axle's Fy rows
dropped, the filter restarted when it is found), or the covariance was repaired. An
input whose sign disagrees with the others (``sign_check``: a mirrored steering, gyro
or set of force sensors) makes every step invalid until it agrees again.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import replace
from typing import Any

import numpy as np

from msg_adapters.inputs import RejectedMessage
from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.input_readers import expected_inputs, sample_readers
from vehicle_state_estimator.log_checks.recent import CheckedVehicle, RecentLogChecks
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.pipeline_statistics import (
    DEGRADED,
    INVALID,
    VALID,
    InputStatistics,
    PipelineStatistics,
    StepStatus,
)
from vehicle_state_estimator.robustness import (
    RobustnessSettings,
    check_configuration,
    implausible_loads,
    robustness_settings,
    speed_is_input,
)
from vehicle_state_estimator.sign_check import InputSignCheck
from vehicle_state_estimator.signals import Estimate, VehicleSignals
from vehicle_state_estimator.step_assembler import AssembledStep, StepAssembler
from vehicle_state_estimator.step_timing import ALL_INPUTS, StampRejected
from vehicle_state_estimator.validity import StepValidity
from vehicle_state_estimator.wheel_force_check import AxleVerdict, WheelForceCheck

__all__ = [  # the statistics live in pipeline_statistics; importable from here too
    "DEGRADED",
    "INVALID",
    "VALID",
    "EstimationPipeline",
    "InputStatistics",
    "PipelineStatistics",
    "StepStatus",
    "expected_inputs",
    "sample_readers",
]

RejectCallback = Callable[[str, str, str], None]
"""Called as (input name, reason code, human detail) for every refused message."""

NoticeCallback = Callable[[str, str, str], None]
"""Called as (level "info" | "warn" | "error", key, text) for events worth a log line:
time jumps, filter resets, validity changes, kernel building."""

GAP_FACTOR = 1.5
"""A step whose dt exceeds this many nominal sample times is a gap: predicted through."""


def _log_check_settings(config: Configuration) -> CheckedVehicle:
    """What ``RecentLogChecks`` measures and judges with, from ``config``."""
    vehicle = config.filter.vehicle
    return CheckedVehicle(
        vehicle.cog_to_front_axle,
        vehicle.cog_to_rear_axle,
        float(config.values["wheel_force_delay"]),
        vehicle.track_front,
        vehicle.track_rear,
        vehicle.yaw_inertia,
    )


class EstimationPipeline:
    """Adapters, step assembler and estimator of one vehicle, fed message by message."""

    def __init__(
        self,
        config: Configuration,
        on_reject: RejectCallback | None = None,
        on_notice: NoticeCallback | None = None,
        recent_log_checks: bool = False,
    ) -> None:
        """Build the estimator (compiling its kernels) and the assembler for ``config``.

        ``recent_log_checks``: measure the forces' lag and the lateral balance of the
        recent steps (``log_checks.recent``; the node, which has no whole bag to measure).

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
                "up to about a minute; loaded from the cache afterwards)",
            )
        started = time.perf_counter()
        self._estimator = Estimator(config.filter)
        self._notice(
            "info", "built", f"{backend} UKF ready in {time.perf_counter() - started:.1f} s"
        )
        self._robust = robustness_settings(config)
        self._validity = StepValidity(self.statistics, self._estimator.reset, self._notice)
        self._assembler = StepAssembler(
            config.timing, expected_inputs(config), self._robust.streams
        )
        self._config = config
        self._force_check = WheelForceCheck(self._robust.max_force_gain)
        self._sign_check = InputSignCheck(self._robust.sign_check, self._robust.vehicle_weight)
        self._log_checks = (
            RecentLogChecks(_log_check_settings(config)) if recent_log_checks else None
        )
        self._show_checks()
        self._derive(config)
        self._reset_requested = False
        self._disagreeing: frozenset[str] = frozenset()
        """Axles whose forces disagreed at the last step (``wheel_force_check``)."""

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
        self._needs_speed = speed_is_input(config)
        self._validity.configure(robust, self._needs_speed)
        self._expected = frozenset(expected_inputs(config))
        self._nominal_dt = config.timing.nominal_sample_time
        self._gap_dt = GAP_FACTOR * config.timing.nominal_sample_time

    @property
    def config(self) -> Configuration:
        """The configuration in force."""
        return self._config

    @property
    def runs_recent_log_checks(self) -> bool:
        """The forces' lag and the lateral balance are measured live (``log_checks.recent``)."""
        return self._log_checks is not None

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
        if self._robust.max_force_gain != self._force_check.max_gain:
            self._force_check = WheelForceCheck(self._robust.max_force_gain)
        robust = self._robust
        if (robust.sign_check, robust.vehicle_weight) != self._sign_check.settings:
            self._sign_check = InputSignCheck(robust.sign_check, robust.vehicle_weight)
        if self._log_checks is not None and _log_check_settings(config) != _log_check_settings(
            self._config
        ):
            self._log_checks.configure(_log_check_settings(config))
        self._show_checks()
        self._config = config
        self._derive(config)

    def reset(self) -> None:
        """Re-initialise the filter and forget buffered samples (counted once)."""
        self._estimator.reset()
        self._assembler.reset()
        self._force_check.reset()
        self._sign_check.reset()
        if self._log_checks is not None:
            self._log_checks.reset()
        self._disagreeing = frozenset()
        self.statistics.resets += 1
        self._reset_requested = True  # the restart of the next step is this reset

    def report_lost(self, name: str, count: int) -> None:
        """The middleware reports ``count`` messages of ``name`` lost (counted, logged)."""
        if count > 0:
            self.statistics.inputs[name].lost += count
            self._notice("warn", f"lost.{name}", f"{name}: {count} message(s) lost in transport")

    def _reject(self, name: str, reason: str, detail: str) -> None:
        stats = self.statistics.inputs[name]
        stats.rejected[reason] += 1
        if reason not in stats.first_rejection:
            stats.first_rejection[reason] = detail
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
            except RejectedMessage as error:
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
            if previous is None or stamp < previous:  # the first, or after a jump back
                stats.first_stamp_ns = stamp
                stats.accepted_at_first_stamp = stats.accepted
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
        estimates = self._run(self._assembler.flush())
        if self._log_checks is not None and self._log_checks.finish():
            self._show_log_checks(self._log_checks)
        return estimates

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
        append = estimates.append
        count_health = stats.count_health
        zero_errors = self._estimator.zero_errors_in_use
        validity = self._validity
        weight = self._robust.vehicle_weight
        force_check = self._force_check
        sign_check = self._sign_check
        log_checks = self._log_checks
        for step in steps:
            if step.restarted:
                force_check.restart()
                sign_check.restart()
                if log_checks is not None:
                    log_checks.reset()
                if stats.steps > 0 and not self._reset_requested:
                    self._estimator.reset()
                    stats.resets += 1
                    self._notice(
                        "warn",
                        "restart",
                        "timing restarted (stamp gap or jump): filter re-initialised",
                    )
            self._reset_requested = False
            signals = step.signals
            if log_checks is not None and log_checks.add(signals):
                self._show_log_checks(log_checks)
            input_notes: tuple[str, ...] = ()
            invalid_notes: tuple[str, ...] = ()
            was_mirrored = sign_check.mirrored
            if sign_check.update(
                signals.steer, signals.yaw_rate, signals.fy, signals.speed, signals.dt
            ):
                invalid_notes = (sign_check.reason(),)
            elif was_mirrored:  # what the filter learnt from the mirrored input is wrong
                self._estimator.reset()
                stats.resets += 1
                self._notice(
                    "warn", "sign_agreement", f"{was_mirrored} agrees again: filter re-initialised"
                )
            disagreeing = force_check.update(signals.fy, signals.fz, signals.dt)
            if disagreeing:  # their Fy rows dropped
                signals = replace(signals, fy=force_check.without(signals.fy, disagreeing))
                input_notes = tuple(verdict.reason() for verdict in disagreeing)
                if any(verdict.axle not in self._disagreeing for verdict in disagreeing):
                    self._restart_on_disagreement(disagreeing)
            self._disagreeing = frozenset(verdict.axle for verdict in disagreeing)
            loads_note = implausible_loads(signals.fz, weight)
            if loads_note:  # the models use the static loads
                signals = replace(signals, fz=np.full(4, math.nan))
                input_notes += (loads_note,)
            if validity.outage:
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
            count_health(health)
            if health.held:  # the zero errors in use, which a standstill goes on learning
                stats.last_steering_offset, stats.last_yaw_rate_bias = zero_errors()
            if health.reset:
                self._notice("error", "diverged", "filter diverged (numerical): re-initialised")
            if (
                step.stale_inputs
                or health.held
                or health.reset
                or health.covariance_repaired
                or health.gated_rows
                or input_notes
                or invalid_notes
            ):
                level = validity.judge(step, estimate, input_notes, invalid_notes)
            else:
                level = validity.plain(estimate)
            if level is not INVALID:
                append(estimate)
        return estimates

    def _show_log_checks(self, checks: RecentLogChecks) -> None:
        """The statistics show the recent log checks' results; a new hint is logged."""
        stats = self.statistics
        stats.force_lag = checks.force_lag
        stats.lateral_balance = checks.lateral_balance
        stats.load_split = checks.load_split
        stats.yaw_inertia = checks.yaw_inertia
        hints = checks.hints()
        shown = {key for key, _ in stats.log_hints}
        for key, text in hints:
            if key not in shown:
                self._notice("warn", key, text)
        stats.log_hints = hints

    def _show_checks(self) -> None:
        """The statistics (the diagnostics) show the value checks' last judgements."""
        self.statistics.wheel_force_gains = self._force_check.gains
        self.statistics.sign_correlations = self._sign_check.correlations

    def _restart_on_disagreement(self, disagreeing: tuple[AxleVerdict, ...]) -> None:
        """An axle's forces newly disagree: what the filter learnt from them is suspect.

        The check needs up to a second and a half of excitation to judge, and in that
        time the wrong forces drive the stiffnesses and the friction toward their
        clamps, so the filter restarts: on the sample lane change with a mirrored
        front-left Fy, the bicycle filter's largest sideslip error from 0.5 s after the
        finding on was 1.6 deg going on and 0.3 deg restarted.
        """
        self._estimator.reset()
        self.statistics.resets += 1
        reasons = "; ".join(verdict.reason() for verdict in disagreeing)
        self._notice("warn", "force_disagreement", f"{reasons}: filter re-initialised")

    def _end_outage(self, step: AssembledStep) -> None:
        """An input that was missing beyond max_step_dt is back: the state is stale, restart."""
        outage = self._validity.outage
        back = sorted(name for name in outage if name not in step.stale_inputs)
        if back:
            outage.difference_update(back)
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
