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
``MIN_STEADY_S`` of such samples.

The same slope over every cornering sample, steady or not (``cornering_ratio``), is
off by the transients' dVy/dt (0.92-1.14 on every simulated run, lane changes to laps) but
measurable on any log that corners; a unit error moves it by a factor (the speed in
km/h 3.6, the yaw rate in deg/s 57, the forces in kN 1/1000), which
``unit_advice`` says. On the Ford's simulated runs with a steady phase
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
MIN_CORNERING_S = 0.5
"""Least time of cornering samples for the cornering ratio, s."""
UNIT_FACTOR = 1.5
"""A cornering ratio beyond this factor from 1 (either way) is a unit error, not a bias."""


@dataclass(frozen=True)
class LateralBalance:
    """The measured lateral balance of a log.

    Attributes:
        ratio: k = Vx r over the forces' lateral acceleration (NaN: not measurable).
        steady_s: time of steady cornering it was measured over, s.
        determined: enough steady cornering (``MIN_STEADY_S``).
        reason: why not, when not determined ("" when determined).
        cornering_ratio: k over every cornering sample, steady or not (NaN: less than
            ``MIN_CORNERING_S`` of them).
        cornering_s: time of those samples, s.
    """

    ratio: float
    steady_s: float
    determined: bool
    reason: str
    cornering_ratio: float = math.nan
    cornering_s: float = 0.0

    def report(self) -> dict[str, Any]:
        """The REPORT.json entry (``lateral_balance``)."""
        out = asdict(self)
        for key in ("ratio", "cornering_ratio"):
            if not math.isfinite(out[key]):
                out[key] = None
        return out


def low_pass(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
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
    forces = low_pass(GRAVITY * side[ok] / load[ok], dt, FILTER_TIME)
    kinematic = low_pass(np.asarray(speed)[ok] * np.asarray(yaw_rate)[ok], dt, FILTER_TIME)
    smooth = low_pass(forces, dt, RATE_FILTER_TIME)
    rate = low_pass(np.abs(np.gradient(smooth, t)), dt, RATE_FILTER_TIME)
    cornering = (np.abs(forces) > MIN_ACCELERATION) & (np.asarray(speed)[ok] > MIN_SPEED)
    steady = cornering & (rate < MAX_ACCELERATION_RATE)
    cornering_s = float(np.count_nonzero(cornering)) * dt
    cornering_ratio = _slope(kinematic[cornering], forces[cornering])
    if cornering_s < MIN_CORNERING_S:
        cornering_ratio = math.nan
    steady_s = float(np.count_nonzero(steady)) * dt
    if steady_s < MIN_STEADY_S:
        return LateralBalance(
            math.nan,
            steady_s,
            False,
            f"{steady_s:.1f} s of steady cornering (needs 1 s)",
            cornering_ratio,
            cornering_s,
        )
    ratio = _slope(kinematic[steady], forces[steady])
    return LateralBalance(ratio, steady_s, True, "", cornering_ratio, cornering_s)


def _slope(y: np.ndarray, x: np.ndarray) -> float:
    """Least-squares slope of y on x through 0 (NaN without samples)."""
    scale = float(np.dot(x, x))
    return float(np.dot(y, x) / scale) if scale > 0.0 else math.nan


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


def unit_advice(cornering_ratio: float, cornering_s: float) -> str:
    """The advice when the cornering ratio says a unit is wrong ("" if not, or NaN).

    The text ``vse-replay``'s note and the node's diagnostics share.
    """
    if math.isnan(cornering_ratio) or 1.0 / UNIT_FACTOR <= cornering_ratio <= UNIT_FACTOR:
        return ""
    return (
        f"in {cornering_s:.1f} s of cornering Vx r is {cornering_ratio:.3g} times the lateral "
        "acceleration the tyre forces make (g sum Fy / sum Fz; 0.9-1.15 on a consistent "
        "log): a unit or sign is wrong (the speed in km/h reads 3.6x, the yaw rate in deg/s "
        "57x, the forces in kN 1/1000x; below 0 the yaw rate or the forces have the other "
        "sign); the sideslip estimate cannot be trusted"
    )
