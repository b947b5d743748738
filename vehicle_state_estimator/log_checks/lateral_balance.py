"""Whether a log's speed, yaw rate and tyre forces close the lateral balance.

In steady cornering the body's lateral acceleration is Vx r (dVy/dt ~ 0), and the
tyres make it: m Vx r = sum Fy_body, with the mass weighed by the loads,
m = sum Fz / g. So

    k = Vx r / (g sum_i (Fy_i cos(delta_i) + Fx_i sin(delta_i)) / sum_i Fz_i)

is 1 on a consistent log, whatever the car's mass. A speed reading 3 % high (a wheel
radius off), a gyro scale error, forces reading low (a bearing calibration, an
accelerometer offset in forces derived from accelerations) all move it, and the
filter closes that balance by moving the sideslip: a 3 % open balance took the
sample 90 km/h circle 1.4 deg off (docs/accuracy.md, The vehicle mass). Nothing in
the log says which of them is wrong; this module only measures k, with no ground
truth.

Method: both sides low-passed (first order, ``FILTER_TIME``), the samples kept where
the car corners steadily (|a| above ``MIN_ACCELERATION`` and |da/dt| of a
``RATE_FILTER_TIME`` low-pass of a, itself low-passed, below
``MAX_ACCELERATION_RATE``: in transients dVy/dt is 5-10 % of Vx r), k the
least-squares slope of Vx r on the force side through 0. Determined with at least
``MIN_STEADY_S`` of such samples. On the Ford's simulated runs with a steady phase
(steps, brake in a turn, circles, the limit, a road lap, 1.2 g runs; 1 kHz and 100 Hz)
k is 0.994-1.013 with bearing forces, 0.970-0.997 with forces derived from
accelerations (their accelerometer's +0.1 m/s^2 offset) and 0.93-0.95 with a wheel's
Fy 300 N off; lane changes and sines have no steady phase.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

GRAVITY = 9.81
"""m/s^2."""
FILTER_TIME = 0.2
"""Time constant of the low-passes, s."""
RATE_FILTER_TIME = 0.5
"""Time constant of the low-passes around the steadiness test's da/dt, s."""
MIN_ACCELERATION = 2.0
"""Smallest |lateral acceleration| of a steady sample (the force side), m/s^2."""
MAX_ACCELERATION_RATE = 0.5
"""Largest low-passed |da/dt| of a steady sample, m/s^3."""
MIN_SPEED = 5.0
"""Smallest speed of a steady sample, m/s."""
MIN_STEADY_S = 1.0
"""Least time of steady samples for a determined ratio, s."""
NOTE_ABOVE = 0.02
"""A determined |k - 1| above this is worth a note from ``vse-replay``."""


@dataclass(frozen=True)
class LateralBalance:
    """The measured lateral balance of a log.

    Attributes:
        ratio: k = Vx r over the forces' lateral acceleration (NaN: not measurable).
        steady_s: time of steady cornering it was measured over, s.
        determined: enough steady cornering (``MIN_STEADY_S``).
        reason: why not, when not determined ("" when determined).
    """

    ratio: float
    steady_s: float
    determined: bool
    reason: str

    def report(self) -> dict[str, Any]:
        """The REPORT.json entry (``lateral_balance``)."""
        out = asdict(self)
        if not math.isfinite(out["ratio"]):
            out["ratio"] = None
        return out


def _low_pass(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order low-pass at a fixed step ``dt``, started at the first sample."""
    g = min(dt / tau, 1.0)
    y, _ = lfilter([g], [1.0, g - 1.0], x, zi=[(1.0 - g) * x[0]])
    return y


def measure_lateral_balance(
    stamp_s: np.ndarray,
    speed: np.ndarray,
    yaw_rate: np.ndarray,
    steer: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    fz: np.ndarray,
) -> LateralBalance:
    """Measure k (module docstring) over the steps that carry every signal.

    Args:
        stamp_s: step stamps, s (increasing).
        speed: measured Vx, m/s (NaN: missing).
        yaw_rate: gyro yaw rate, rad/s (NaN: missing).
        steer: (n, 4) road-wheel angles FL FR RL RR, rad.
        fx: (n, 4) wheel-frame Fx, N.
        fy: (n, 4) wheel-frame Fy, N.
        fz: (n, 4) wheel loads, N.
    """
    side = np.sum(fy * np.cos(steer) + fx * np.sin(steer), axis=1)
    load = np.sum(fz, axis=1)
    t = np.asarray(stamp_s, dtype=float)
    ok = np.isfinite(side) & np.isfinite(load) & (load > 0.0)
    ok &= np.isfinite(speed) & np.isfinite(yaw_rate) & np.isfinite(t)
    if np.count_nonzero(ok) < 3:
        return LateralBalance(math.nan, 0.0, False, "no steps with speed, yaw rate and forces")
    t = t[ok]
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        return LateralBalance(math.nan, 0.0, False, "step stamps do not increase")
    forces = _low_pass(GRAVITY * side[ok] / load[ok], dt, FILTER_TIME)
    kinematic = _low_pass(np.asarray(speed)[ok] * np.asarray(yaw_rate)[ok], dt, FILTER_TIME)
    smooth = _low_pass(forces, dt, RATE_FILTER_TIME)
    rate = _low_pass(np.abs(np.gradient(smooth, t)), dt, RATE_FILTER_TIME)
    steady = (np.abs(forces) > MIN_ACCELERATION) & (rate < MAX_ACCELERATION_RATE)
    steady &= np.asarray(speed)[ok] > MIN_SPEED
    steady_s = float(np.count_nonzero(steady)) * dt
    if steady_s < MIN_STEADY_S:
        return LateralBalance(
            math.nan, steady_s, False, f"{steady_s:.1f} s of steady cornering (needs 1 s)"
        )
    a = forces[steady]
    ratio = float(np.dot(kinematic[steady], a) / np.dot(a, a))
    return LateralBalance(ratio, steady_s, True, "")


def balance_advice(ratio: float, steady_s: float) -> str:
    """The advice on a determined balance open by more than ``NOTE_ABOVE`` ("" if not).

    The text ``vse-replay``'s note and the node's diagnostics share.
    """
    if not abs(ratio - 1.0) > NOTE_ABOVE:
        return ""
    high, low = ("high", "low") if ratio > 1.0 else ("low", "high")
    return (
        f"in {steady_s:.0f} s of steady cornering Vx r is {100 * (ratio - 1.0):+.1f} % off "
        "the lateral acceleration the tyre forces make (g sum Fy / sum Fz): the speed or the "
        f"yaw rate reads {high}, or the forces {low}; a balance open by 3 % moves a steady "
        "sideslip by about 1 deg. Check the speed's wheel radius, the gyro's scale and the "
        "force calibration"
    )
