"""Derived ground truth: secant and instantaneous cornering stiffness, N/rad.

Secant (what the SPEC's linear tyre ``Fy = C*alpha`` stands for):

- per tyre: ``C_i = Fy_i / alpha_i``;
- per axle: ``C_axle = (Fy_L + Fy_R) / ((alpha_L + alpha_R)/2)`` -- the axle force
  over the mean slip angle, matching the SPEC's bicycle-model axle values
  (``Fy_axle = Fy_L + Fy_R``).

Both are NaN where the slip angle magnitude (the mean one for an axle) is below
``MIN_SLIP_ANGLE`` = 0.25 deg: there Fy/alpha is noise over almost nothing (and
the camber/ply offset ``S_vy`` makes it blow up as alpha -> 0).

Instantaneous: ``dFy/dalpha`` of the plant's combined-slip lateral tyre at the
current load, slip and camber (central difference, ``tyres.lateral_force_slope``);
per axle it is the sum of the two tyres. It falls towards 0 at the friction limit.
"""

from __future__ import annotations

import math

import numpy as np

from vehicle_state_estimator.simulation.runner import SimulationResult

MIN_SLIP_ANGLE = math.radians(0.25)
"""Below this |alpha| (rad) the secant stiffness is NaN."""

TYRES: tuple[str, ...] = ("front_left", "front_right", "rear_left", "rear_right", "front", "rear")
"""Order of the columns returned here: the four wheels, then the two axles."""


def secant_stiffness(result: SimulationResult) -> np.ndarray:
    """Return (N, 6) secant cornering stiffness in ``TYRES`` order, N/rad (NaN if small alpha)."""
    fy, alpha = result.fy, result.alpha
    out = np.full((fy.shape[0], 6), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        wheel = fy / alpha
        out[:, :4] = np.where(np.abs(alpha) >= MIN_SLIP_ANGLE, wheel, np.nan)
        for col, (left, right) in ((4, (0, 1)), (5, (2, 3))):
            mean_alpha = 0.5 * (alpha[:, left] + alpha[:, right])
            axle = (fy[:, left] + fy[:, right]) / mean_alpha
            out[:, col] = np.where(np.abs(mean_alpha) >= MIN_SLIP_ANGLE, axle, np.nan)
    return out


def instantaneous_stiffness(result: SimulationResult) -> np.ndarray:
    """Return (N, 6) dFy/dalpha in ``TYRES`` order, N/rad (axle = sum of its two tyres)."""
    s = result.slope
    return np.column_stack([s, s[:, 0] + s[:, 1], s[:, 2] + s[:, 3]])
