"""The load-aware tyre with a force peak, shared by ``bicycle_load`` and ``four_wheel_load``.

A tyre (or an axle) with vertical load Fz (N) and cornering-stiffness coefficient
c (1/rad, the state: C = c Fz is the cornering stiffness at zero slip, N/rad)
gives, at slip angle alpha (rad), with friction coefficient mu and shape Cs (a
sine-arctan "Magic-Formula-like" curve, D = mu Fz, B = c / (Cs mu)):

    Fy(alpha) = mu Fz sin(Cs atan(B alpha))                                (N)
    dFy/dalpha = c Fz cos(Cs atan(B alpha)) / (1 + (B alpha)^2)            (N/rad)

so dFy/dalpha = c Fz at alpha = 0 (lateral load transfer is followed by the
measured Fz, not by a random walk) and the force peaks at mu Fz where
Cs atan(B alpha) = pi/2. Cs = 1.35 is a typical passenger-car lateral shape factor.
Saturation indicator: 1 - (dFy/dalpha) / (c Fz), 0 in the linear range, 1 at the peak.
The published cornering stiffness is the secant Fy/alpha (c Fz for |alpha| -> 0),
which is what a linear tyre's C stands for.

``NOMINAL_LOAD``: the stiffness limits of the settings are per tyre in N/rad; for a
coefficient state they apply at this load (c_min = stiffness_min / NOMINAL_LOAD).
"""

from __future__ import annotations

import math

import numba

from vehicle_state_estimator.signals import FloatArray

FRICTION_MIN = 0.1
"""Smallest road friction a sigma point of a ``*_friction`` model evaluates the tyre with."""
FRICTION_MAX = 2.0
"""Largest road friction a sigma point of a ``*_friction`` model evaluates the tyre with."""
NOMINAL_LOAD = 3000.0
"""Load at which the per-tyre stiffness limits (N/rad) are turned into limits on c, N."""
GRAVITY = 9.81


@numba.njit(cache=True, fastmath=False)
def friction_clipped(mu: float) -> float:
    """Mu clipped to [FRICTION_MIN, FRICTION_MAX] (a sigma point cannot divide by zero)."""
    return min(max(mu, FRICTION_MIN), FRICTION_MAX)


@numba.njit(cache=True, fastmath=False)
def force(alpha: float, fz: float, c: float, mu: float, cs: float) -> float:
    """Fy = mu Fz sin(Cs atan(c alpha / (Cs mu))), N (module docstring)."""
    if fz <= 0.0:
        return 0.0
    return mu * fz * math.sin(cs * math.atan(c * alpha / (cs * mu)))


@numba.njit(cache=True, fastmath=False)
def slope(alpha: float, fz: float, c: float, mu: float, cs: float) -> float:
    """Instantaneous cornering stiffness dFy/dalpha, N/rad."""
    if fz <= 0.0:
        return 0.0
    ba = c * alpha / (cs * mu)
    return c * fz * math.cos(cs * math.atan(ba)) / (1.0 + ba * ba)


@numba.njit(cache=True, fastmath=False)
def secant(alpha: float, fz: float, c: float, mu: float, cs: float) -> float:
    """Secant cornering stiffness Fy/alpha, N/rad (c Fz for |alpha| < 1e-6 rad)."""
    if abs(alpha) < 1e-6:
        return c * max(fz, 0.0)
    return force(alpha, fz, c, mu, cs) / alpha


@numba.njit(cache=True, fastmath=False)
def static_loads(m: float, lf: float, lr: float, out: FloatArray) -> None:
    """Static wheel loads (FL, FR, RL, RR), N: the fallback for a missing Fz."""
    front = 0.5 * m * GRAVITY * lr / (lf + lr)
    rear = 0.5 * m * GRAVITY * lf / (lf + lr)
    out[0] = front
    out[1] = front
    out[2] = rear
    out[3] = rear


@numba.njit(cache=True, fastmath=False)
def saturation(alpha: float, fz: float, c: float, mu: float, cs: float) -> float:
    """Saturation indicator 1 - (dFy/dalpha) / (c Fz): 0 linear, 1 at the force peak.

    Beyond the peak the slope is negative and the indicator exceeds 1; 0 without load.
    """
    if fz <= 0.0 or c <= 0.0:
        return 0.0
    return 1.0 - slope(alpha, fz, c, mu, cs) / (c * fz)
