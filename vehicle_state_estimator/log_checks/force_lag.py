"""How far a log's wheel forces lag its yaw rate: the ``wheel_force_delay`` a log needs.

Wheel forces that a logger derives from low-passed accelerations (no load-sensing
bearings) describe the tyres some tens of milliseconds before their header stamp (a
2nd-order Butterworth of cutoff fc delays by about sqrt(2) / (2 pi fc), 22 ms at 10 Hz).
The filter then pairs each step's yaw rate and steering with forces from the past,
which costs more than half of its accuracy in transients (docs/accuracy.md). This
module measures that lag from the log alone, with no ground truth.

Method (filter-free, ROS-free): the yaw moment of the axle forces about the CoG,

    M(t) = lf (Fy_f cos(delta) + Fx_f sin(delta)) - lr Fy_r      (N m, body frame)

with Fy_f, Fx_f the summed front wheel-frame forces, Fy_r the summed rear lateral
force and delta the mean front road-wheel angle, drives the yaw rate,
Iz dr/dt = M. So the integral of M is Iz r, delayed by whatever delays the forces.
Both the integral of M and the gyro's r pass the same zero-phase band-pass
(0.2-5 Hz, which leaves their relative timing as it is and removes the integral's
drift); the lag d maximising their normalised cross-correlation rho over
[-50, 200] ms (parabolic interpolation between samples) is the lag of the forces in
the arrays given. The arrays of a replay already carry the configured delay, so the
log's delay is the configured one plus d.

It is *determined* only when the yaw rate is excited (lane changes, sines: band-passed
r at least ``MIN_YAW_RATE_STD``), the peak is inside the lag range and rho >= 0.99.
Forces computed from the gyro and the accelerometer then show their filter's delay
(the simulator's ``derived`` forces: 22-25 ms for its 10 Hz filter, rho >= 0.999).
Bearing forces measure the tyres, whose moment also carries the body's roll coupling
and the aligning torques: the simulator's bearing bags show 5-10 ms at rho >= 0.999,
which is not a sensor delay (setting it helps the lane changes and hurts the circles,
and the innovation likelihood rejects it: docs/accuracy.md). What is done with a
measured lag (taken from 10 ms, scored between 5 and 10 ms) is ``delay_choice``'s.
The correlation does not depend on the scale of M, so only lf and lr enter, not Iz;
the same fit's gain (``fit_yaw_balance``) is the Iz the forces imply, which
``log_checks.yaw_inertia`` checks against the vehicle block.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.signal import butter, sosfiltfilt

BAND_HZ = (0.2, 5.0)
"""Band-pass of both signals, Hz (yaw transients; not the integral's drift, not noise)."""
LAG_RANGE_S = (-0.05, 0.2)
"""Lags searched, s (negative: the forces lead the yaw rate)."""
MIN_CORRELATION = 0.99
"""Smallest peak correlation for a determined lag."""
MIN_YAW_RATE_STD = 0.05
"""Smallest band-passed yaw-rate standard deviation, rad/s (below: not excited: a
step steer or a circle entry, 0.01-0.02 rad/s, is too slow to time the forces by;
lane changes and sines are 0.15-0.25)."""
EDGE_S = 1.0
"""Trimmed at each end after filtering (the zero-phase filter's start-up), s."""
SUGGEST_ABOVE_S = 0.005
"""A determined delay this far from the configured one is worth trying, s."""
NOTE_ABOVE_S = 0.010
"""... and this far is worth a note from ``vse-replay``, s (bearing forces of the
simulator lag the rigid-body yaw balance by 5-10 ms: roll coupling, not a delay)."""


@dataclass(frozen=True)
class ForceLag:
    """The measured lag of the wheel forces behind the yaw rate.

    Attributes:
        lag_s: lag of the forces in the arrays measured, s (NaN: not measurable).
        correlation: peak normalised cross-correlation (NaN: not measurable).
        determined: the lag can be trusted (module docstring).
        reason: why not, when not determined ("" when determined).
        configured_s: the ``wheel_force_delay`` the arrays were decoded with, s.
    """

    lag_s: float
    correlation: float
    determined: bool
    reason: str
    configured_s: float

    @property
    def delay_s(self) -> float:
        """The log's force delay: the configured one plus the lag measured, s."""
        return self.configured_s + self.lag_s

    @property
    def suggested_s(self) -> float | None:
        """The ``wheel_force_delay`` to set (None: keep the configured one)."""
        if not self.determined or abs(self.lag_s) < SUGGEST_ABOVE_S:
            return None
        return round(max(0.0, self.delay_s), 4)

    def report(self) -> dict[str, Any]:
        """The REPORT.json entry (``wheel_force_lag``)."""
        out = asdict(self)
        out["delay_s"] = self.delay_s if math.isfinite(self.lag_s) else None
        out["suggested_s"] = self.suggested_s
        for key in ("lag_s", "correlation"):
            if not math.isfinite(out[key]):
                out[key] = None
        return out


def _undetermined(reason: str, configured_s: float) -> ForceLag:
    return ForceLag(math.nan, math.nan, False, reason, configured_s)


@dataclass(frozen=True)
class YawBalanceFit:
    """The integral of a yaw moment against the yaw rate, both band-passed (module docstring).

    Attributes:
        lag_s: lag of the moment behind the yaw rate at the correlation's peak, s (NaN:
            no fit).
        correlation: the peak normalised cross-correlation (NaN: no fit).
        gain: least-squares gain of the band-passed integral of the moment on the
            band-passed yaw rate at the peak's sample lag: the yaw inertia Iz the moment
            implies, kg m^2 (NaN: no fit).
        reason: why there is no fit, or why the peak cannot be trusted ("" when it can;
            the lag and gain are then of a peak inside the range with ``MIN_CORRELATION``).
    """

    lag_s: float
    correlation: float
    gain: float
    reason: str


def _no_fit(reason: str) -> YawBalanceFit:
    return YawBalanceFit(math.nan, math.nan, math.nan, reason)


def fit_yaw_balance(stamp_s: np.ndarray, yaw_rate: np.ndarray, moment: np.ndarray) -> YawBalanceFit:
    """Fit Iz r(t) = integral of M(t - lag) over the log (module docstring, "Method").

    Args:
        stamp_s: step stamps, s (increasing).
        yaw_rate: gyro yaw rate at the steps, rad/s (NaN: missing).
        moment: yaw moment of the tyre forces about the CoG at the steps, N m (NaN:
            missing).
    """
    t = np.asarray(stamp_s, dtype=float)
    moment = np.asarray(moment, dtype=float)
    ok = np.isfinite(moment) & np.isfinite(yaw_rate) & np.isfinite(t)
    if np.count_nonzero(ok) < 3:
        return _no_fit("no steps with forces and yaw rate")
    t, moment, r = t[ok], moment[ok], np.asarray(yaw_rate, dtype=float)[ok]
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        return _no_fit("step stamps not increasing")
    lo_lag, hi_lag = round(LAG_RANGE_S[0] / dt), round(LAG_RANGE_S[1] / dt)
    edge = round(EDGE_S / dt)
    grid = np.arange(t[0], t[-1], dt)
    n = grid.size
    if n - 2 * edge - (hi_lag - lo_lag) < round(2.0 / dt):
        return _no_fit("log too short (needs 2 s beyond the lag range and the edges)")
    high = min(BAND_HZ[1], 0.4 / dt)
    sos = butter(2, [BAND_HZ[0], high], btype="band", fs=1.0 / dt, output="sos")
    r_band = sosfiltfilt(sos, np.interp(grid, t, r))
    m_band = sosfiltfilt(sos, np.cumsum(np.interp(grid, t, moment)) * dt)
    begin, end = edge - lo_lag, n - edge - hi_lag
    ref = r_band[begin:end]
    if float(np.std(ref)) < MIN_YAW_RATE_STD:
        return _no_fit("not enough yaw excitation (a steady or straight log)")
    lags = np.arange(lo_lag, hi_lag + 1)
    ref_sq = float(ref @ ref)
    ref_norm = math.sqrt(ref_sq)
    corr = np.empty(lags.size)
    for i, lag in enumerate(lags):
        other = m_band[begin + lag : end + lag]
        corr[i] = float(ref @ other) / (ref_norm * math.sqrt(float(other @ other)) + 1e-300)
    k = int(np.argmax(corr))
    peak = float(corr[k])
    gain = float(ref @ m_band[begin + lags[k] : end + lags[k]]) / ref_sq
    if k == 0 or k == lags.size - 1:
        return YawBalanceFit(lags[k] * dt, peak, gain, "no peak inside the lag range")
    curvature = corr[k - 1] - 2.0 * corr[k] + corr[k + 1]
    offset = 0.5 * (corr[k - 1] - corr[k + 1]) / curvature if curvature < 0.0 else 0.0
    lag_s = float((lags[k] + offset) * dt)
    if peak < MIN_CORRELATION:
        reason = f"correlation {peak:.2f} < {MIN_CORRELATION} (forces not from the yaw balance)"
        return YawBalanceFit(lag_s, peak, gain, reason)
    return YawBalanceFit(lag_s, peak, gain, "")


def measure_force_lag(
    stamp_s: np.ndarray,
    yaw_rate: np.ndarray,
    steer: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    lf: float,
    lr: float,
    configured_s: float = 0.0,
) -> ForceLag:
    """Measure the lag of the wheel forces behind the yaw rate (module docstring).

    Args:
        stamp_s: step stamps, s (increasing).
        yaw_rate: gyro yaw rate at the steps, rad/s (NaN: missing).
        steer: (n, 4) road-wheel angles FL FR RL RR, rad.
        fx: (n, 4) wheel-frame Fx, N.
        fy: (n, 4) wheel-frame Fy, N.
        lf: CoG to front axle, m.
        lr: CoG to rear axle, m.
        configured_s: the ``wheel_force_delay`` the arrays carry, s.
    """
    delta = 0.5 * (steer[:, 0] + steer[:, 1])
    moment = lf * ((fy[:, 0] + fy[:, 1]) * np.cos(delta) + (fx[:, 0] + fx[:, 1]) * np.sin(delta))
    moment = moment - lr * (fy[:, 2] + fy[:, 3])
    fit = fit_yaw_balance(stamp_s, yaw_rate, moment)
    if math.isnan(fit.lag_s):
        return _undetermined(fit.reason, configured_s)
    return ForceLag(fit.lag_s, fit.correlation, not fit.reason, fit.reason, configured_s)


def lag_advice(lag_s: float, correlation: float, configured_s: float, suggested_s: float) -> str:
    """The advice on a determined lag of ``NOTE_ABOVE_S`` or more ("" below it).

    The text ``vse-replay``'s note and the node's diagnostics share (times in s).
    """
    if not abs(lag_s) >= NOTE_ABOVE_S:
        return ""
    return (
        f"the wheel forces lag the yaw-moment balance by {1e3 * lag_s:.1f} ms (correlation "
        f"{correlation:.3f}) beyond wheel_force_delay {configured_s:g} s; if they are "
        f"derived from filtered accelerations, set wheel_force_delay: {suggested_s:g}"
    )
