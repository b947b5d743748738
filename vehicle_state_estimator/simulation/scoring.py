"""Score a replay of an accuracy-plan bag against its truth (the issue-9 target figures).

All figures compare each truth sample (100 Hz) with the newest estimate at or
before it (``replay.metrics.aligned``); times are from the first truth sample.

- ``rms_deg`` / ``ratio``: sideslip RMS error over the whole run, deg, and its ratio
  to the RMS of the truth (the score of always answering zero);
- ``steady_rms_deg`` / ``steady_ratio``: the same from the scenario's
  ``steady_from`` on (steady and limit scenarios; NaN for transients);
- ``stiffness_rel_rms``: the largest over the tyres of the relative RMS error of
  the published cornering stiffness against the plant's secant Fy/alpha where it
  is defined (|alpha| >= 0.25 deg, "where excited");
- ``stiffness_drift``: over the steady phase, the largest over the tyres of
  |mean relative error over its last 1 s - mean over its first 1 s|;
- ``stiffness_ratio_min`` / ``_max``: the extreme ratios estimate / truth (a
  stiffness at its clamp shows as a ratio far from 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vehicle_state_estimator.replay.metrics import aligned
from vehicle_state_estimator.replay.run import ReplayResult
from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC, STIFFNESS_TOPICS
from vehicle_state_estimator.simulation.accuracy_suite import Scenario


@dataclass(frozen=True)
class Score:
    """The figures of one replay (module docstring); NaN where not applicable."""

    rms_deg: float
    ratio: float
    steady_rms_deg: float
    steady_ratio: float
    stiffness_rel_rms: float
    stiffness_drift: float
    stiffness_ratio_min: float
    stiffness_ratio_max: float
    excitation_mean: float


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v**2))) if v.size else math.nan


def score(result: ReplayResult, scenario: Scenario) -> Score:
    """Score ``result`` (a replay of ``scenario``'s bag)."""
    est = result.estimates
    t_truth, beta = result.truth.get(SIDESLIP_TOPIC)
    t0 = t_truth[0]
    beta_hat = aligned(est["stamp"], est["sideslip"], t_truth)
    ok = np.isfinite(beta_hat)
    err = np.degrees(beta_hat - beta)
    truth_deg = np.degrees(beta)
    rms = _rms(err[ok])
    ratio = rms / _rms(truth_deg[ok])
    steady_rms = steady_ratio = math.nan
    steady = None
    if scenario.steady_from is not None:
        steady = ok & (t_truth - t0 >= scenario.steady_from)
        steady_rms = _rms(err[steady])
        steady_ratio = steady_rms / _rms(truth_deg[steady])
    rel_rms, drift, lo, hi = [], [], [], []
    for tyre, topic in STIFFNESS_TOPICS.items():
        key = f"stiffness/{tyre}"
        if key not in est or not result.truth.has(topic):
            continue
        t_c, c_truth = result.truth.get(topic)
        c_hat = aligned(est["stamp"], est[key], t_c)
        defined = np.isfinite(c_hat) & np.isfinite(c_truth) & (np.abs(c_truth) > 0)
        rel = np.full(c_truth.shape, np.nan)
        rel[defined] = (c_hat[defined] - c_truth[defined]) / c_truth[defined]
        rel_rms.append(_rms(rel[defined]))
        lo.append(float(np.min(1.0 + rel[defined])) if defined.any() else math.nan)
        hi.append(float(np.max(1.0 + rel[defined])) if defined.any() else math.nan)
        if scenario.steady_from is not None:
            window = defined & (t_c - t0 >= scenario.steady_from)
            tw = t_c[window]
            if tw.size and tw[-1] - tw[0] >= 2.0:
                first = rel[window][tw <= tw[0] + 1.0]
                last = rel[window][tw >= tw[-1] - 1.0]
                drift.append(abs(float(np.mean(last) - np.mean(first))))
    excitation = est.get("excitation")
    return Score(
        rms_deg=rms,
        ratio=ratio,
        steady_rms_deg=steady_rms,
        steady_ratio=steady_ratio,
        stiffness_rel_rms=max(rel_rms) if rel_rms else math.nan,
        stiffness_drift=max(drift) if drift else math.nan,
        stiffness_ratio_min=float(np.nanmin(lo)) if lo else math.nan,
        stiffness_ratio_max=float(np.nanmax(hi)) if hi else math.nan,
        excitation_mean=(
            float(np.nanmean(excitation))
            if excitation is not None and np.isfinite(excitation).any()
            else math.nan
        ),
    )
