"""Accuracy of a replay against the bag's ground truth.

Each truth sample at time t is compared with the newest estimate stamped at or
before t (within ``max_age``). Sideslip errors are RMS and max-abs in degrees, with
the RMS of the truth itself (the score of always answering zero) as their scale.
Cornering stiffness errors are relative RMS, sqrt(mean(((C_hat - C) / C)^2)), over
the samples where the truth is defined (the simulator writes NaN where |alpha| is
too small for a secant stiffness to mean anything).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC, STIFFNESS_TOPICS, TruthCollector
from vehicle_state_estimator.signals import WHEELS, FloatArray


def aligned(
    est_time: FloatArray, est_value: FloatArray, truth_time: FloatArray, max_age: float = 0.02
) -> FloatArray:
    """Estimate at each truth time: newest estimate stamped <= t + 1 us, NaN if none is recent."""
    if est_time.size == 0:
        return np.full(truth_time.shape, np.nan)
    index = np.searchsorted(est_time, truth_time + 1e-6, side="right") - 1
    valid = index >= 0
    out = np.full(truth_time.shape, np.nan)
    out[valid] = est_value[index[valid]]
    age = np.full(truth_time.shape, np.inf)
    age[valid] = truth_time[valid] - est_time[index[valid]]
    out[age > max_age] = np.nan
    return out


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def accuracy(estimates: dict[str, FloatArray], truth: TruthCollector) -> dict[str, Any]:
    """Sideslip and stiffness accuracy; an empty dict when the bag has no truth."""
    if not truth.has(SIDESLIP_TOPIC):
        return {}
    t_truth, beta_truth = truth.get(SIDESLIP_TOPIC)
    beta_hat = aligned(estimates["stamp"], estimates["sideslip"], t_truth)
    ok = np.isfinite(beta_hat) & np.isfinite(beta_truth)
    error_deg = np.degrees(beta_hat[ok] - beta_truth[ok])
    truth_deg = np.degrees(beta_truth[ok])
    report: dict[str, Any] = {
        "sideslip_rms_deg": _rms(error_deg),
        "sideslip_max_abs_deg": float(np.max(np.abs(error_deg))) if error_deg.size else math.nan,
        "sideslip_truth_rms_deg": _rms(truth_deg),
        "sideslip_truth_max_abs_deg": float(np.max(np.abs(truth_deg))) if truth_deg.size else 0.0,
        "sideslip_samples": int(ok.sum()),
    }
    report["sideslip_rms_ratio"] = (
        report["sideslip_rms_deg"] / report["sideslip_truth_rms_deg"]
        if report["sideslip_truth_rms_deg"] > 0
        else math.nan
    )
    stiffness: dict[str, dict[str, float]] = {}
    for tyre, topic in STIFFNESS_TOPICS.items():
        key = f"stiffness/{tyre}"
        if key not in estimates or not truth.has(topic):
            continue
        t_c, c_truth = truth.get(topic)
        c_hat = aligned(estimates["stamp"], estimates[key], t_c)
        ok = np.isfinite(c_hat) & np.isfinite(c_truth) & (np.abs(c_truth) > 0)
        relative = (c_hat[ok] - c_truth[ok]) / c_truth[ok]
        stiffness[tyre] = {
            "relative_rms": _rms(relative),
            "relative_mean": float(np.mean(relative)) if relative.size else math.nan,
            "truth_mean_n_per_rad": float(np.mean(c_truth[ok])) if relative.size else math.nan,
            "samples": int(ok.sum()),
        }
    report["cornering_stiffness"] = stiffness
    return report


def estimate_summary(estimates: dict[str, FloatArray]) -> dict[str, float]:
    """The published sideslip itself, with or without truth (REPORT.json fields).

    ``sideslip_estimate_rms_deg`` and ``sideslip_estimate_max_abs_deg``: RMS and largest
    |beta| of the estimates, deg (NaN without one): on a log without truth, what the
    filter said, to hold against what the car did.
    """
    beta = np.degrees(np.asarray(estimates.get("sideslip", np.zeros(0)), dtype=float))
    beta = beta[np.isfinite(beta)]
    return {
        "sideslip_estimate_rms_deg": _rms(beta),
        "sideslip_estimate_max_abs_deg": float(np.max(np.abs(beta))) if beta.size else math.nan,
    }


def adaptation_summary(estimates: dict[str, FloatArray]) -> dict[str, Any]:
    """Excitation and observability over a replay (REPORT.json fields).

    ``excitation_mean``: mean stiffness excitation level in [0, 1] (NaN when the
    estimator does not compute it, ``excitation_window`` 0);
    ``stiffness_observable_fraction``: share of the steps whose stiffness counted as
    observable (excitation at or above ``excitation_freeze_below``, or the slip test);
    ``steering_offset_deg``: the front steering offset taken off at the last step that
    ran the filter, deg (the configured one plus what was learnt);
    ``yaw_rate_bias_deg_s``: the yaw-rate bias taken off at that step, deg/s (the
    same); ``mass_kg``: the vehicle mass the process model used at that step, kg
    (``vehicle.mass``, or the measured loads' with ``mass_from_loads_time``);
    ``lateral_force_offsets_n``: the Fy zero errors taken off at that step, N, per
    wheel (``front_left`` ...; 0 unless ``lateral_force_offset_learning_time`` > 0).
    """
    exc = estimates.get("excitation", np.zeros(0))
    finite = exc[np.isfinite(exc)] if exc.size else exc
    observable = estimates.get("observable", np.zeros(0, dtype=bool))
    return {
        "excitation_mean": float(np.mean(finite)) if finite.size else math.nan,
        "stiffness_observable_fraction": (
            float(np.mean(observable)) if observable.size else math.nan
        ),
        "steering_offset_deg": _last_finite_deg(estimates.get("steering_offset", np.zeros(0))),
        "yaw_rate_bias_deg_s": _last_finite_deg(estimates.get("yaw_rate_bias", np.zeros(0))),
        "mass_kg": _last_finite(estimates.get("mass", np.zeros(0))),
        "lateral_force_offsets_n": _last_offsets(
            estimates.get("lateral_force_offset", np.zeros((0, 4)))
        ),
    }


def _last_offsets(values: FloatArray) -> dict[str, float]:
    """Wheel -> the last finite row of ``values`` (N, 4), NaN if none."""
    finite = values[np.isfinite(values[:, 0])] if values.size else values
    row = finite[-1] if len(finite) else np.full(4, math.nan)
    return {wheel: float(v) for wheel, v in zip(WHEELS, row, strict=True)}


def _last_finite(values: FloatArray) -> float:
    """The last finite entry of ``values``, NaN if none."""
    finite = values[np.isfinite(values)]
    return float(finite[-1]) if finite.size else math.nan


def _last_finite_deg(values: FloatArray) -> float:
    """The last finite entry of ``values`` (rad) in deg, NaN if none."""
    return math.degrees(_last_finite(values))
