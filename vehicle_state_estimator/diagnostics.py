"""Pipeline statistics -> diagnostic statuses (level, name, message, hardware id, values).

ROS-free: ``msg_adapters.outputs.diagnostic_array_message`` turns the tuples into a
diagnostic_msgs/DiagnosticArray. Conventions of ROS ``diagnostic_updater``: status
names ``"<node name>: <task>"``, one hardware_id for all, and per input a frequency
window as its ``FrequencyStatus`` (the rate over the last ``rate_window`` periods
against ``expected_rate * (1 +- rate_tolerance)``).

Levels: OK; WARN = degraded (a stale, refused, late or dropped input;
degraded or invalid steps, resets or an inconsistent NIS within the window); ERROR =
no valid estimate now (the latest step invalid, or no step since the previous
diagnostics); STALE = nothing yet.
Everything counted is judged over the window, so a status returns to OK once the
fault is over.

Filter consistency: a consistent filter's NIS of an update with k rows is chi-square
with k degrees of freedom, so 1 % of updates exceed chi2.ppf(0.99, k). The status is
WARN when, within the window, more than ``NIS_HIGH_FRACTION`` of the updates do
(each judged with its own k), or when the window's mean NIS per degree of freedom,
sum(NIS) / sum(k), is outside ``NIS_MEAN_BAND``. Both tolerances allow the model
error of the sample bags (four-wheel: 0.6-0.8 % high, mean 0.92-0.96; bicycle:
6-8 % high, mean 1.5-1.7) and flag a filter that trusts itself several times too much
or too little.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from vehicle_state_estimator.pipeline import INVALID, PipelineStatistics
from vehicle_state_estimator.robustness import RATE_PARAMETER, RobustnessSettings, rate_band

WHEEL_TAGS: tuple[str, str, str, str] = ("fl", "fr", "rl", "rr")
"""Short wheel names of the per-wheel diagnostics keys (``fy_offset_fl_n`` ...)."""

OK, WARN, ERROR, STALE = 0, 1, 2, 3

NIS_HIGH_FRACTION = 0.15
"""Largest fraction of updates above their chi-square 99 % quantile within a window (OK)."""

NIS_MEAN_BAND = (0.2, 5.0)
"""Band of the window's mean NIS per degree of freedom that is OK."""

Status = tuple[int, str, str, str, Mapping[str, str]]


@dataclass(frozen=True)
class _InputTick:
    received: int
    accepted: int
    last_stamp_ns: int | None
    rejected: int
    missed: int
    lost: int


@dataclass(frozen=True)
class _Tick:
    now: float
    inputs: dict[str, _InputTick]
    steps: int
    valid: int
    degraded: int
    invalid: int
    resets: int
    divergences: int
    nis_sum: float
    nis_dof_sum: int
    nis_steps: int
    nis_high: int
    gated: int


def _tick(statistics: PipelineStatistics, now: float) -> _Tick:
    return _Tick(
        now=now,
        inputs={
            name: _InputTick(
                s.received,
                s.accepted,
                s.last_stamp_ns,
                sum(s.rejected.values()),
                s.missed,
                s.lost,
            )
            for name, s in statistics.inputs.items()
        },
        steps=statistics.steps,
        valid=statistics.valid_steps,
        degraded=statistics.degraded_steps,
        invalid=statistics.invalid_steps,
        resets=statistics.resets,
        divergences=statistics.divergences,
        nis_sum=statistics.nis_sum,
        nis_dof_sum=statistics.nis_dof_sum,
        nis_steps=statistics.nis_steps,
        nis_high=statistics.nis_high,
        gated=sum(statistics.gated.values()),
    )


def nis_judgement(
    nis_sum: float, dof_sum: int, updates: int, high: int
) -> tuple[bool, float, float]:
    """(consistent?, mean NIS per dof, fraction of updates above their 99 % quantile)."""
    if updates <= 0 or dof_sum <= 0:
        return True, math.nan, math.nan
    mean = nis_sum / dof_sum
    fraction = high / updates
    low, upper = NIS_MEAN_BAND
    return (low <= mean <= upper and fraction <= NIS_HIGH_FRACTION), mean, fraction


SIGN_PAIRS = ("steering_yaw_rate", "steering_forces", "yaw_rate_forces")
"""Key suffixes of the sign check's correlations in the filter status."""


@dataclass
class DiagnosticsWindow:
    """The last ``size`` diagnostics ticks; builds the statuses judged over them."""

    size: int = 5
    _ticks: deque[_Tick] = field(default_factory=deque)

    def statuses(
        self,
        statistics: PipelineStatistics,
        now: float,
        expected_inputs: tuple[str, ...],
        topics: Mapping[str, str],
        sensor_timeout: float,
        robust: RobustnessSettings,
        node_name: str,
        hardware_id: str,
    ) -> list[Status]:
        """One status per input and one for the filter, judged over the window.

        Args:
            statistics: the pipeline's counters.
            now: current time (the node's ROS clock), s.
            expected_inputs: inputs the model needs.
            topics: input name -> resolved topic name.
            sensor_timeout: age beyond which an input is stale, s.
            robust: expected rates, tolerance and window size.
            node_name: prefix of the status names (the node's own name).
            hardware_id: hardware_id of every status.
        """
        ticks = self._ticks
        if ticks and (now < ticks[-1].now or ticks[-1].now <= 0.0 < now):
            # the clock went back (sim time restarted), or sim time has just begun: ticks
            # taken at time 0, before the first /clock, would make a window of decades
            ticks.clear()
        current = _tick(statistics, now)
        ticks.append(current)
        while len(ticks) > max(self.size, robust.rate_window) + 1:
            ticks.popleft()
        oldest = ticks[0]
        span = current.now - oldest.now
        statuses = [
            self._input_status(
                name, statistics, current, oldest, span, now, topics, sensor_timeout, robust
            )
            for name in expected_inputs
        ]
        statuses = [
            (lvl, f"{node_name}: {task}", msg, hardware_id, v) for lvl, task, msg, v in statuses
        ]
        previous = ticks[-2] if len(ticks) > 1 else current
        level, message, values = self._filter_status(
            statistics, current, oldest, previous, span, sensor_timeout
        )
        statuses.append((level, f"{node_name}: filter", message, hardware_id, values))
        return statuses

    @staticmethod
    def _input_status(
        name: str,
        statistics: PipelineStatistics,
        current: _Tick,
        oldest: _Tick,
        span: float,
        now: float,
        topics: Mapping[str, str],
        sensor_timeout: float,
        robust: RobustnessSettings,
    ) -> tuple[int, str, str, dict[str, str]]:
        s = statistics.inputs[name]
        new, old = current.inputs[name], oldest.inputs[name]
        age = now - s.last_stamp if math.isfinite(s.last_stamp) else math.inf
        received = new.received - old.received
        # Message-time rate over the window (as replay and sim time see it): accepted
        # samples per second of their stamps; before a window exists, since the first.
        rate = s.rate_hz()
        if new.last_stamp_ns is not None and old.last_stamp_ns is not None:
            stamps = (new.last_stamp_ns - old.last_stamp_ns) * 1e-9
            if stamps > 0:
                rate = (new.accepted - old.accepted) / stamps
        expected = robust.expected_rates.get(name, math.nan)
        low, high = rate_band(expected, robust.rate_tolerance)
        refused = new.rejected - old.rejected
        missing = (new.missed - old.missed) + (new.lost - old.lost)
        if s.received == 0:
            level, message = STALE, "no message yet"
        elif now <= 0.0:
            # sim time before the first /clock: the node's clock reads 0
            level, message = WARN, "no clock yet (use_sim_time: waiting for /clock)"
        elif age < -sensor_timeout:
            # accepted stamps are never that far ahead of the clock: the clock went back
            # (a player restarted) and this input's samples since are not yet accepted
            level, message = WARN, f"clock went back: last message stamped {-age:.3f} s ahead"
        elif age > sensor_timeout or (span > 0 and received == 0):
            level, message = WARN, f"stale: last message {age:.3f} s ago"
        elif refused:
            reasons = ", ".join(sorted(s.rejected))
            level, message = WARN, f"{refused} message(s) refused in {span:.1f} s ({reasons})"
        elif math.isfinite(rate) and not low <= rate <= high:
            # before the gap count: an input steadily slower than expected_rate has "gaps"
            # at every sample, which are not losses
            level, message = WARN, f"rate {rate:.1f} Hz outside [{low:.1f}, {high:.1f}] Hz"
            parameter = RATE_PARAMETER.get(name)
            if parameter:
                message += f" ({parameter} {expected:g} Hz: set it if the input runs at this rate)"
            if missing:
                message += f"; {missing} message(s) missing or lost against it in {span:.1f} s"
        elif missing:
            level, message = WARN, f"{missing} message(s) missing or lost in {span:.1f} s"
        else:
            level, message = OK, "ok"
        values = {
            "topic": topics.get(name, ""),
            "received": str(s.received),
            "accepted": str(s.accepted),
            "rejected": str(sum(s.rejected.values())),
            "rejected_in_window": str(refused),
            "rate_hz": f"{rate:.1f}",
            "expected_rate_hz": f"{expected:.1f}",
            "window_s": f"{span:.2f}",
            "age_s": f"{age:.4f}",
            "stale_steps": str(s.stale_steps),
            "substituted_steps": str(s.substituted_steps),
            "missed": str(s.missed),
            "lost": str(s.lost),
            **{f"rejected.{reason}": str(count) for reason, count in sorted(s.rejected.items())},
        }
        return level, f"input {name}", message, values

    @staticmethod
    def _filter_status(
        statistics: PipelineStatistics,
        current: _Tick,
        oldest: _Tick,
        previous: _Tick,
        span: float,
        sensor_timeout: float,
    ) -> tuple[int, str, dict[str, str]]:
        status = statistics.status
        consistent, mean, fraction = nis_judgement(
            current.nis_sum - oldest.nis_sum,
            current.nis_dof_sum - oldest.nis_dof_sum,
            current.nis_steps - oldest.nis_steps,
            current.nis_high - oldest.nis_high,
        )
        degraded = current.degraded - oldest.degraded
        invalid = current.invalid - oldest.invalid
        divergences = current.divergences - oldest.divergences
        # under sim time two reports can share a clock reading (the player's /clock stood
        # still while the node worked through queued messages): no "in 0.0 s"
        window = f"in {span:.1f} s" if span >= 0.05 else "since the previous report"
        if statistics.steps == 0:
            level, message = STALE, "no filter step yet"
        elif status.level == INVALID:
            level, message = ERROR, "no valid estimate: " + "; ".join(status.reasons)
        elif current.now > previous.now and current.steps == previous.steps:
            silent = current.now - previous.now
            level, message = ERROR, f"no valid estimate: no filter step in {silent:.1f} s"
        elif divergences:
            level, message = WARN, f"filter diverged and was re-initialised {divergences}x {window}"
        elif status.reasons:
            level, message = WARN, "degraded: " + "; ".join(status.reasons)
        elif invalid or degraded:
            level, message = WARN, f"{invalid} invalid, {degraded} degraded step(s) {window}"
        elif not consistent:
            level, message = (
                WARN,
                (
                    f"NIS inconsistent {window}: mean per dof {mean:.2f} (OK in "
                    f"[{NIS_MEAN_BAND[0]:g}, {NIS_MEAN_BAND[1]:g}]), {100 * fraction:.1f} % of "
                    f"updates above their 99 % quantile (OK <= {100 * NIS_HIGH_FRACTION:g} %)"
                ),
            )
        elif statistics.log_hints:
            level, message = WARN, "; ".join(text for _, text in statistics.log_hints)
        else:
            level, message = OK, "ok"
        lag, balance = statistics.force_lag, statistics.lateral_balance
        split, inertia = statistics.load_split, statistics.yaw_inertia
        step_times = (
            np.array(statistics.step_time_s) if statistics.step_time_s else np.array([np.nan])
        )
        held = sum(statistics.held.values())
        values = {
            "validity": status.level,
            "steps": str(statistics.steps),
            "valid_steps": str(statistics.valid_steps),
            "degraded_steps": str(statistics.degraded_steps),
            "invalid_steps": str(statistics.invalid_steps),
            **{f"invalid.{reason}": str(n) for reason, n in sorted(statistics.invalid.items())},
            **{f"degraded.{reason}": str(n) for reason, n in sorted(statistics.degraded.items())},
            "held_steps": str(held),
            **{f"held.{reason}": str(count) for reason, count in sorted(statistics.held.items())},
            "resets": str(statistics.resets),
            "divergences": str(statistics.divergences),
            "time_jumps": str(statistics.time_jumps),
            "covariance_repairs": str(statistics.covariance_repairs),
            "rejected_messages": str(statistics.total_rejected()),
            "gated_rows": str(sum(statistics.gated.values())),
            **{f"gated.{row}": str(n) for row, n in sorted(statistics.gated.items())},
            "nis_mean_per_dof": f"{mean:.3f}",
            "nis_high_fraction": f"{fraction:.4f}",
            "nis_band_low": f"{NIS_MEAN_BAND[0]:.3f}",
            "nis_band_high": f"{NIS_MEAN_BAND[1]:.3f}",
            "step_time_us_p50": f"{1e6 * float(np.median(step_times)):.1f}",
            "step_time_us_max": f"{1e6 * float(np.max(step_times)):.1f}",
            "stiffness_observable": str(statistics.last_observable).lower(),
            "observable_fraction": f"{statistics.observable_steps / max(statistics.steps, 1):.3f}",
            "excitation": f"{statistics.last_excitation:.3f}",
            "excitation_mean": (
                f"{statistics.excitation_sum / statistics.excitation_steps:.3f}"
                if statistics.excitation_steps
                else "nan"
            ),
            "steering_offset_deg": f"{math.degrees(statistics.last_steering_offset):.3f}",
            "yaw_rate_bias_deg_s": f"{math.degrees(statistics.last_yaw_rate_bias):.3f}",
            "mass_kg": f"{statistics.last_mass:.1f}",
            **{
                f"fy_offset_{wheel}_n": f"{value:.1f}"
                for wheel, value in zip(
                    WHEEL_TAGS, statistics.last_lateral_force_offsets, strict=True
                )
            },
            # how near a healthy car runs to max_wheel_force_gain and to the sign check
            "wheel_force_gain_front": f"{statistics.wheel_force_gains[0]:.3f}",
            "wheel_force_gain_rear": f"{statistics.wheel_force_gains[1]:.3f}",
            **{
                f"sign_correlation_{pair}": f"{value:.3f}"
                for pair, value in zip(SIGN_PAIRS, statistics.sign_correlations, strict=True)
            },
            # the recent log checks (vse-replay's, over the last minute): nan until determined
            "wheel_force_lag_ms": f"{1e3 * lag.lag_s:.1f}" if lag else "nan",
            "wheel_force_lag_correlation": f"{lag.correlation:.4f}" if lag else "nan",
            "lateral_balance": f"{balance.ratio:.4f}" if balance else "nan",
            "lateral_balance_steady_s": f"{balance.steady_s:.1f}" if balance else "nan",
            "front_load_share": f"{split.front_share:.4f}" if split else "nan",
            "yaw_inertia_from_forces": f"{inertia.value:.0f}" if inertia else "nan",
        }
        return level, message, values
