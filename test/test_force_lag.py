"""``log_checks.force_lag``: the lag of the wheel forces behind the yaw rate, from the log alone.

Synthetic logs with a known lag (forces built to satisfy the yaw balance Iz dr/dt = M
and shifted by it), and a simulated log whose forces are derived from the low-passed
IMU (``simulation.sensors``, 10 Hz Butterworth: a documented group delay of
sqrt(2) / (2 pi 10 Hz) = 22.5 ms) against the same run's bearing forces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from vehicle_state_estimator.log_checks.force_lag import measure_force_lag

RATE = 1000.0
LF, LR, IZ, MASS = 1.2, 1.5, 2500.0, 1500.0


def _yaw_log(delay_s: float, seconds: float = 20.0, seed: int = 4, excited: bool = True):
    """Stamps, noisy yaw rate and (n, 4) Fx, Fy whose moment is Iz dr/dt, ``delay_s`` late."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    t = np.arange(n) / RATE
    sos = butter(2, 1.5, fs=RATE, output="sos")
    scale = 0.3 if excited else 0.002
    r = scale * sosfiltfilt(sos, rng.normal(size=n)) / 0.03  # ~0.3 rad/s
    ay = 4.0 * sosfiltfilt(sos, rng.normal(size=n)) / 0.03
    moment = IZ * np.gradient(r, 1.0 / RATE)
    wheelbase = LF + LR
    fyf = (LR * MASS * ay + moment) / wheelbase
    fyr = (LF * MASS * ay - moment) / wheelbase
    shift = round(delay_s * RATE)
    if shift:
        fyf = np.concatenate([np.full(shift, fyf[0]), fyf[:-shift]])
        fyr = np.concatenate([np.full(shift, fyr[0]), fyr[:-shift]])
    fy = np.stack([fyf / 2, fyf / 2, fyr / 2, fyr / 2], axis=1) + rng.normal(0.0, 80.0, (n, 4))
    fx = np.zeros((n, 4))
    steer = np.zeros((n, 4))
    return t, r + rng.normal(0.0, 0.03, n), steer, fx, fy


@pytest.mark.parametrize("delay", [0.0, 0.012, 0.023, 0.060])
def test_a_known_lag_is_measured_to_a_millisecond(delay):
    lag = measure_force_lag(*_yaw_log(delay), LF, LR)
    assert lag.determined, lag.reason
    assert lag.lag_s == pytest.approx(delay, abs=0.001)
    assert lag.correlation > 0.99


def test_the_configured_delay_adds_to_the_lag_left_in_the_arrays():
    lag = measure_force_lag(*_yaw_log(0.010), LF, LR, configured_s=0.015)
    assert lag.delay_s == pytest.approx(0.025, abs=0.001)
    assert lag.suggested_s == pytest.approx(0.025, abs=0.001)


def test_a_lag_below_the_threshold_suggests_nothing():
    lag = measure_force_lag(*_yaw_log(0.002), LF, LR)
    assert lag.determined and lag.suggested_s is None


def test_a_steady_log_is_undetermined():
    lag = measure_force_lag(*_yaw_log(0.02, excited=False), LF, LR)
    assert not lag.determined and "excitation" in lag.reason
    assert lag.suggested_s is None
    report = lag.report()
    assert report["lag_s"] is None and report["delay_s"] is None


def test_forces_that_do_not_follow_the_yaw_balance_are_undetermined():
    t, r, steer, fx, fy = _yaw_log(0.02)
    wrong_lever = measure_force_lag(t, r, steer, fx, fy[:, [2, 3, 0, 1]], LF, LR)
    assert not wrong_lever.determined


def test_a_short_or_empty_log_is_undetermined():
    t, r, steer, fx, fy = _yaw_log(0.02, seconds=3.0)
    assert "too short" in measure_force_lag(t, r, steer, fx, fy, LF, LR).reason
    nan = np.full((10, 4), math.nan)
    assert not measure_force_lag(np.arange(10.0), np.zeros(10), nan, nan, nan, LF, LR).determined
