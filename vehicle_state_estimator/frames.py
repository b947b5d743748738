"""Rigid-body transfer of the planar CoG velocity to another body-fixed point.

REP-103 body axes (x forward, y left, z up). The filter estimates the velocity of the
centre of gravity (CoG); ``base_link`` (REP-105) is usually another fixed body point,
e.g. the rear-axle centre. For a point P at ``(x_p, y_p)`` and the CoG at
``(x_cog, y_cog)``, both in base_link, a rigid body moving in the plane has

    v_P = v_cog + r * z x (p - p_cog),

and for P the base_link origin (p = 0):

    Vx_bl = Vx + r * y_cog,  Vy_bl = Vy - r * x_cog,  r_bl = r.

The package assumes the CoG on the centre line (y_cog = 0), so only Vy changes.
"""

from __future__ import annotations

import numpy as np

from vehicle_state_estimator.signals import FloatArray


def transfer_matrix(cog_x: float) -> FloatArray:
    """T with (Vx, Vy, r)_base_link = T @ (Vx, Vy, r)_cog for the CoG at x = cog_x (m)."""
    return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -cog_x], [0.0, 0.0, 1.0]])


def cog_to_base_link(
    velocity: FloatArray, covariance: FloatArray, cog_x: float
) -> tuple[FloatArray, FloatArray]:
    """CoG (Vx, Vy, r) [m/s, m/s, rad/s] and 3x3 covariance -> the same at base_link.

    Vy_bl = Vy - r * cog_x; the covariance is T P T^T (exact: the map is linear).
    """
    if cog_x == 0.0:
        return velocity, covariance
    t = transfer_matrix(cog_x)
    return t @ velocity, t @ covariance @ t.T
