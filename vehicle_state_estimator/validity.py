"""Validity of a filter step: VALID, DEGRADED or INVALID, with its reasons.

* INVALID (not published): an input mirrored (``sign_check``); the estimator held
  (speed below the minimum, an input of
  the model missing); the speed missing beyond ``input_hold_time`` (a model that
  measures it), a held steering (or bicycle speed) value older than
  ``input_hold_time``, every wheel missing beyond ``input_hold_time``; a numerical
  reset; an absurd estimate (``robustness.implausible``: the filter is reset, ERROR).
* DEGRADED (published, flagged): an input stale or held (its rows dropped, its last
  value standing in), the wheel loads implausible (static loads used), an axle's
  lateral forces disagreeing left/right (its Fy rows dropped), the covariance
  repaired, a row refused by the innovation gate.
* VALID otherwise.

Every judgement updates ``PipelineStatistics`` (counts by level and reason, the
status of the latest step) and gives a notice when the level or its reasons change.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from vehicle_state_estimator.pipeline_statistics import (
    DEGRADED,
    INVALID,
    VALID,
    VALID_STATUS,
    PipelineStatistics,
    StepStatus,
    reason_key,
)
from vehicle_state_estimator.robustness import RobustnessSettings, implausible
from vehicle_state_estimator.signals import Estimate
from vehicle_state_estimator.step_assembler import AssembledStep
from vehicle_state_estimator.step_timing import STEERING, TWIST, VELOCITY_SENSOR, WHEEL_INPUTS

_SEVERITY = {VALID: "info", DEGRADED: "warn", INVALID: "error"}


class StepValidity:
    """Judges each step's estimate and keeps the pipeline's status up to date."""

    def __init__(
        self,
        statistics: PipelineStatistics,
        reset_filter: Callable[[], None],
        notice: Callable[[str, str, str], None],
    ) -> None:
        """Judge into ``statistics``.

        Args:
            statistics: the pipeline's counters (updated in place).
            reset_filter: re-initialises the estimator (after an absurd estimate).
            notice: called as (level, key, text) when the status changes or on a reset.
        """
        self._stats = statistics
        self._reset_filter = reset_filter
        self._notice = notice
        self._last_reasons: tuple[str, ...] = ()
        self.outage: set[str] = set()
        """Inputs missing beyond max_step_dt (the caller restarts the filter on their return)."""

    def configure(self, robust: RobustnessSettings, needs_speed: bool) -> None:
        """The limits and hold time of ``robust``; ``needs_speed``: speed is a model input."""
        self._max_speed = robust.max_speed
        self._max_sideslip = robust.max_sideslip
        self._hold_ns = round(robust.input_hold_time * 1e9)
        self._needs_speed = needs_speed

    def plain(self, estimate: Estimate) -> str:
        """Level of a step with nothing stale, held, reset, repaired or gated."""
        absurd = implausible(estimate, self._max_speed, self._max_sideslip, False)
        if absurd:
            return self._absurd(estimate, absurd)
        self._stats.valid_steps += 1
        if self._last_reasons:
            self._set_status(VALID, (), estimate.stamp_ns)
        else:
            self._stats.status = VALID_STATUS
        return VALID

    def judge(
        self,
        step: AssembledStep,
        estimate: Estimate,
        input_notes: tuple[str, ...] = (),
        invalid_notes: tuple[str, ...] = (),
    ) -> str:
        """Level of a step that is not plainly valid; updates the status and counters.

        ``input_notes``: what the pipeline's checks of the step's values changed, each a
        degraded reason: the wheel loads implausible and replaced by the static ones
        (``robustness.implausible_loads``), an axle's lateral forces disagreeing left/right
        and dropped (``wheel_force_check``). ``invalid_notes``: what they found that
        makes the estimate wrong, each an invalid reason: an input mirrored
        (``sign_check``).
        """
        stats = self._stats
        health = estimate.health
        invalid: list[str] = list(invalid_notes)
        degraded: list[str] = []
        stamp = step.signals.stamp_ns
        hold_ns = self._hold_ns
        if health.held:
            invalid.append(f"filter held: {health.hold_reason}")
        if health.reset:
            invalid.append("filter re-initialised (numerical divergence)")
        missing_wheels = 0
        for name, last in zip(step.stale_inputs, step.stale_since, strict=True):
            inputs = stats.inputs[name]
            inputs.stale_steps += 1
            age = math.inf if last is None else (stamp - last) * 1e-9
            held_value = name in step.substituted
            if held_value:
                inputs.substituted_steps += 1
            if name in WHEEL_INPUTS:
                if last is None or stamp - last > hold_ns:
                    missing_wheels += 1
                degraded.append(f"{name} missing ({age:.3f} s): its rows dropped")
            elif name == TWIST and not held_value and not self._needs_speed:
                if last is None or stamp - last > hold_ns:
                    invalid.append(f"{name} missing ({age:.3f} s > input_hold_time)")
                else:
                    degraded.append(f"{name} missing ({age:.3f} s): speed row dropped")
            elif held_value:
                if age > hold_ns * 1e-9:
                    invalid.append(
                        f"{name} missing ({age:.3f} s > input_hold_time): the filter runs "
                        "on its last value, not published"
                    )
                else:
                    degraded.append(f"{name} missing ({age:.3f} s): last value held")
            elif name in (TWIST, STEERING):
                invalid.append(f"{name} missing ({age:.3f} s > max_step_dt)")
                self.outage.add(name)
            elif name == VELOCITY_SENSOR:
                degraded.append(f"{name} missing ({age:.3f} s): its row dropped")
            else:
                degraded.append(f"{name} missing ({age:.3f} s)")
        if missing_wheels == len(WHEEL_INPUTS):
            invalid.append("every wheel missing for longer than input_hold_time")
        degraded.extend(input_notes)
        if health.covariance_repaired:
            degraded.append("covariance repaired")
        if health.gated_rows:
            degraded.append(f"innovation gate refused {', '.join(health.gated_rows)}")
        if not invalid:
            absurd = implausible(estimate, self._max_speed, self._max_sideslip)
            if absurd:
                return self._absurd(estimate, absurd)
        if invalid:
            stats.invalid_steps += 1
            for reason in invalid:
                stats.invalid[reason_key(reason)] += 1
            self._set_status(INVALID, tuple(invalid + degraded), stamp)
            return INVALID
        stats.degraded_steps += 1
        for reason in degraded:
            stats.degraded[reason_key(reason)] += 1
        self._set_status(DEGRADED, tuple(degraded), stamp)
        return DEGRADED

    def _absurd(self, estimate: Estimate, reason: str) -> str:
        """An absurd estimate: never published; the filter restarts (ERROR)."""
        stats = self._stats
        self._reset_filter()
        stats.resets += 1
        stats.divergences += 1
        text = f"absurd estimate ({reason}): not published, filter re-initialised"
        self._notice("error", "absurd", text)
        stats.invalid_steps += 1
        stats.invalid["absurd estimate"] += 1
        self._set_status(INVALID, (text,), estimate.stamp_ns)
        return INVALID

    def _set_status(self, level: str, reasons: tuple[str, ...], stamp_ns: int) -> None:
        stats = self._stats
        previous = stats.status
        stats.status = StepStatus(level, reasons, stamp_ns)
        keys = tuple(reason_key(r) for r in reasons)
        if level != previous.level or keys != self._last_reasons:
            text = f"estimate {level}" + (": " + "; ".join(reasons) if reasons else "")
            self._notice(_SEVERITY[level], "status", text)
        self._last_reasons = keys
