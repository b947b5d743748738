"""Pipeline statistics -> diagnostic statuses (level, name, message, hardware id, values).

ROS-free: ``msg_adapters.outputs.diagnostic_array_message`` turns the tuples into a
diagnostic_msgs/DiagnosticArray.

Filter consistency: over the last N updates the mean normalised innovation squared
(NIS) of a consistent filter is chi-square distributed, sum(NIS) ~ chi2(sum(dof)); the
status reports the mean NIS per degree of freedom against the two-sided 95 % band
[chi2.ppf(0.025, D) / D, chi2.ppf(0.975, D) / D] with D = sum(dof).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy.stats import chi2

from vehicle_state_estimator.pipeline import PipelineStatistics

OK, WARN, ERROR, STALE = 0, 1, 2, 3

Status = tuple[int, str, str, str, Mapping[str, str]]


def nis_band(statistics: PipelineStatistics) -> tuple[float, float, float]:
    """(mean NIS per dof, lower, upper) of the recent updates; NaNs when there are none."""
    if not statistics.nis:
        return math.nan, math.nan, math.nan
    values = np.array(statistics.nis)
    dof = float(values[:, 1].sum())
    mean = float(values[:, 0].sum()) / dof
    return mean, float(chi2.ppf(0.025, dof)) / dof, float(chi2.ppf(0.975, dof)) / dof


def diagnostic_statuses(
    statistics: PipelineStatistics,
    now: float,
    expected_inputs: tuple[str, ...],
    topics: Mapping[str, str],
    sensor_timeout: float,
    hardware_id: str = "vehicle_state_estimator",
) -> list[Status]:
    """Build one status per input and one for the filter.

    Args:
        statistics: the pipeline's counters.
        now: current time (message time: ROS clock), s.
        expected_inputs: inputs the model needs.
        topics: input name -> topic name.
        sensor_timeout: age beyond which an input is reported stale, s.
        hardware_id: hardware_id of every status.
    """
    statuses: list[Status] = []
    for name in expected_inputs:
        s = statistics.inputs[name]
        age = now - s.last_stamp if math.isfinite(s.last_stamp) else math.inf
        rejected = sum(s.rejected.values())
        if not math.isfinite(age):
            level, message = STALE, "no message yet"
        elif age > sensor_timeout:
            level, message = WARN, f"stale: last message {age:.3f} s ago"
        elif rejected:
            level, message = WARN, f"{rejected} message(s) rejected"
        else:
            level, message = OK, "ok"
        values = {
            "topic": topics.get(name, ""),
            "received": str(s.received),
            "accepted": str(s.accepted),
            "rejected": str(rejected),
            "rate_hz": f"{s.rate_hz():.1f}",
            "age_s": f"{age:.4f}",
            "stale_steps": str(s.stale_steps),
            **{f"rejected.{reason}": str(count) for reason, count in sorted(s.rejected.items())},
        }
        statuses.append(
            (level, f"vehicle_state_estimator: input {name}", message, hardware_id, values)
        )

    mean_nis, low, high = nis_band(statistics)
    step_times = np.array(statistics.step_time_s) if statistics.step_time_s else np.array([np.nan])
    held = sum(statistics.held.values())
    if statistics.steps == 0:
        level, message = STALE, "no filter step yet"
    elif (
        statistics.held
        and statistics.held.most_common(1)[0][1] == held
        and held == statistics.steps
    ):
        level, message = WARN, f"holding: {statistics.held.most_common(1)[0][0]}"
    elif math.isfinite(mean_nis) and not (low <= mean_nis <= high):
        level, message = WARN, f"NIS {mean_nis:.2f} outside its 95% band [{low:.2f}, {high:.2f}]"
    else:
        level, message = OK, "ok"
    values = {
        "steps": str(statistics.steps),
        "held_steps": str(held),
        **{f"held.{reason}": str(count) for reason, count in sorted(statistics.held.items())},
        "resets": str(statistics.resets),
        "covariance_repairs": str(statistics.covariance_repairs),
        "rejected_messages": str(statistics.total_rejected()),
        "nis_mean_per_dof": f"{mean_nis:.3f}",
        "nis_band_low": f"{low:.3f}",
        "nis_band_high": f"{high:.3f}",
        "step_time_us_p50": f"{1e6 * float(np.median(step_times)):.1f}",
        "step_time_us_max": f"{1e6 * float(np.max(step_times)):.1f}",
        "stiffness_observable": str(statistics.last_observable).lower(),
        "observable_fraction": f"{statistics.observable_steps / max(statistics.steps, 1):.3f}",
    }
    statuses.append((level, "vehicle_state_estimator: filter", message, hardware_id, values))
    return statuses
