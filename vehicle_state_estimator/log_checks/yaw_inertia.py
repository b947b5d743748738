"""The yaw inertia the wheel forces imply: ``vehicle.yaw_inertia`` checked from the log.

Few teams know their car's yaw inertia Iz (a swing test is rare; a guess such as m lf lr
is common), and the four-wheel filter needs it: the sample lane changes and sine of
the BMW scored 0.08-0.11 deg with its Iz and 0.11-0.21 deg with 0.7 of it (0.09-0.11
with 1.3 of it; the bicycle 0.08-0.11 either way). Load-sensing bearings measure what
turns the car, so the log says what Iz is.

Method (filter-free, ROS-free): the yaw moment of the four tyre forces about the CoG,
body frame REP-103 (x forward, y left), wheels at (lf, +Ef/2), (lf, -Ef/2), (-lr, +Er/2),
(-lr, -Er/2),

    M = sum_i (x_i Fby_i - y_i Fbx_i),  Fbx = Fx cos d - Fy sin d,  Fby = Fx sin d + Fy cos d

(N m; Fx, Fy wheel frame, d the wheel's road angle), drives the yaw rate, Iz dr/dt = M.
``force_lag.fit_yaw_balance`` band-passes the integral of M and the gyro's r alike
(0.2-5 Hz, zero phase), finds the lag of the best correlation and the least-squares
gain there: Iz. It is determined where that fit is (yaw transients: lane changes,
sines; band-passed r at least ``force_lag.MIN_YAW_RATE_STD``; correlation >= 0.99);
a step steer or a circle is too slow.

On the simulator's bags (commonroad multibody plant, its own I_z; the test plan of the
three cars, ``scripts/yaw_inertia_table.py --plan``) the ratio to the plant's Iz is
0.990-1.001 with bearing forces at the published noise, 0.944-1.053 with 10x force
noise and one wheel biased, and 0.993-0.997 with forces derived from the IMU (a
logger that derives forces from accelerations uses an Iz of its own, which this then
returns). Hence ``NOTE_ABOVE``. The moment arms are the configured CoG's: check it
first (``load_split``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from vehicle_state_estimator.log_checks.force_lag import fit_yaw_balance

NOTE_ABOVE = 0.10
"""A determined Iz this far (relative) from the configured one is worth a note (the
plan's logs with the right Iz: at most 0.056 off, with 10x force noise and a biased
wheel)."""


@dataclass(frozen=True)
class YawInertia:
    """The yaw inertia a log's forces and yaw rate imply.

    Attributes:
        value: Iz, kg m^2 (NaN: no fit).
        correlation: the yaw balance's peak correlation (NaN: no fit).
        determined: the value can be trusted (module docstring).
        reason: why not, when not determined ("" when determined).
    """

    value: float
    correlation: float
    determined: bool
    reason: str

    def advice(self, configured: float) -> str:
        """``inertia_advice`` against a configured Iz (kg m^2); "" if not determined."""
        if not self.determined:
            return ""
        return inertia_advice(self.value, self.correlation, configured)

    def report(self) -> dict[str, Any]:
        """The REPORT.json entry (``yaw_inertia``)."""
        out = asdict(self)
        for key in ("value", "correlation"):
            if not math.isfinite(out[key]):
                out[key] = None
        return out


def yaw_moment(
    steer: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    lf: float,
    lr: float,
    track_front: float,
    track_rear: float,
) -> np.ndarray:
    """M = sum_i (x_i Fby_i - y_i Fbx_i) per step (module docstring), N m.

    Args:
        steer: (n, 4) road-wheel angles FL FR RL RR, rad.
        fx: (n, 4) wheel-frame Fx, N.
        fy: (n, 4) wheel-frame Fy, N.
        lf: CoG to front axle, m.
        lr: CoG to rear axle, m.
        track_front: front track width Ef, m.
        track_rear: rear track width Er, m.
    """
    x = np.array([lf, lf, -lr, -lr])
    y = 0.5 * np.array([track_front, -track_front, track_rear, -track_rear])
    cos, sin = np.cos(steer), np.sin(steer)
    fbx = fx * cos - fy * sin
    fby = fx * sin + fy * cos
    return np.sum(x * fby - y * fbx, axis=1)


def measure_yaw_inertia(
    stamp_s: np.ndarray,
    yaw_rate: np.ndarray,
    steer: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    lf: float,
    lr: float,
    track_front: float,
    track_rear: float,
) -> YawInertia:
    """Measure Iz (module docstring) from the gyro and the tyre forces.

    Args:
        stamp_s: step stamps, s (increasing).
        yaw_rate: gyro yaw rate at the steps, rad/s (NaN: missing).
        steer: (n, 4) road-wheel angles FL FR RL RR, rad.
        fx: (n, 4) wheel-frame Fx, N.
        fy: (n, 4) wheel-frame Fy, N.
        lf: CoG to front axle, m.
        lr: CoG to rear axle, m.
        track_front: front track width Ef, m.
        track_rear: rear track width Er, m.
    """
    moment = yaw_moment(
        np.asarray(steer, dtype=float),
        np.asarray(fx, dtype=float),
        np.asarray(fy, dtype=float),
        lf,
        lr,
        track_front,
        track_rear,
    )
    fit = fit_yaw_balance(stamp_s, yaw_rate, moment)
    # a determined fit has a correlation >= 0.99, so its gain is positive
    return YawInertia(fit.gain, fit.correlation, not fit.reason, fit.reason)


def inertia_advice(value: float, correlation: float, configured: float) -> str:
    """The advice on a determined Iz more than ``NOTE_ABOVE`` off the configured one.

    ``configured``: ``vehicle.yaw_inertia``, kg m^2. "" when they agree. The text
    ``vse-replay``'s note, ``vse-tune``'s warning and the node's diagnostics share.
    """
    if not abs(value / configured - 1.0) > NOTE_ABOVE:
        return ""
    off = abs(configured / value - 1.0)
    return (
        f"the wheel forces and the yaw rate give a yaw inertia of {value:.0f} kg m^2 "
        f"(yaw balance correlation {correlation:.3f}) where vehicle.yaw_inertia is "
        f"{configured:.0f}, {100 * off:.0f} % {'below' if configured < value else 'above'} "
        "it (the sample lane changes went from 0.08 to 0.16 deg with 0.7 of the right one). Set "
        f"vehicle.yaw_inertia: {value:.0f}, after checking the CoG (the moment arms are "
        "vehicle.cog_to_front_axle / cog_to_rear_axle)"
    )
