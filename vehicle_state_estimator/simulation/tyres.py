"""The plant's Pacejka tyre, with the camber sign smoothed.

``vehiclemodels.utils.tire_model.formula_lateral`` shifts the curve by
``S_hy = sign(gamma)*(p_hy1 + p_hy3*|gamma|)`` and ``S_vy = sign(gamma)*Fz*(p_vy1 +
p_vy3*|gamma|)``. When the camber gamma crosses zero the sign jumps and Fy chatters
by about 100 N. ``formula_lateral_smooth`` is the same formula with ``sign(gamma)``
replaced by ``tanh(gamma / 1e-3)`` (gamma in rad); nothing else changes.

Optional load degression (a plant variant whose cornering stiffness is *not*
proportional to Fz, so that a test plant does not share a load-proportional
estimator's assumption): when the tyre parameters carry ``vse_load_degression``
= d > 0 and ``vse_nominal_load`` = Fz0 (N), the slip stiffness becomes
``K_y = p_ky1 Fz (1 - d (Fz/Fz0 - 1))`` (floored at 0.2 p_ky1 Fz), i.e. the
stiffness per newton of load falls by d per nominal load added. d = 0 (the
default, attribute absent) is the package's tyre exactly. See
``vehicles.plant_parameters(load_degression=...)``.

``smoothed_tyre_model()`` makes ``vehicle_dynamics_mb`` use it for the duration of a
``with`` block by swapping the module reference it calls through (site-packages is
never edited). All other tyre functions are the package's own.

All quantities here are in the plant's own SAE frame (see ``plant.py``).
"""

from __future__ import annotations

import math
import types
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import vehiclemodels.utils.tire_model as package_tyre
import vehiclemodels.vehicle_dynamics_mb as package_mb

CAMBER_SIGN_SMOOTHING = 1.0e-3
"""Camber scale of the smoothed sign, rad: sign(gamma) -> tanh(gamma / this)."""


def smooth_sign(value: float) -> float:
    """Return ``tanh(value / CAMBER_SIGN_SMOOTHING)``, a smooth sign for camber in rad."""
    return math.tanh(value / CAMBER_SIGN_SMOOTHING)


def formula_lateral_smooth(alpha: float, gamma: float, F_z: float, p: Any) -> list[float]:
    """Pure-slip lateral magic formula of the package with a smooth camber sign.

    Fy = D sin(C atan(B a - E (B a - atan(B a)))) + S_vy, a = alpha + S_hy,
    D = p_dy1 (1 - p_dy3 gamma^2) Fz, B = K_y / (C D), K_y = p_ky1 Fz ``load_factor``
    (``load_factor`` = 1 unless the parameters carry a load degression, see the
    module docstring).

    Args:
        alpha: slip angle, rad (plant frame).
        gamma: camber angle, rad.
        F_z: vertical load, N.
        p: the package's tyre parameters (``p.tire``).

    Returns:
        ``[Fy, mu_y]``: pure-slip lateral force (N, plant frame) and peak friction.
    """
    s = smooth_sign(gamma)
    S_hy = s * (p.p_hy1 + p.p_hy3 * math.fabs(gamma))
    S_vy = s * F_z * (p.p_vy1 + p.p_vy3 * math.fabs(gamma))
    alpha_y = alpha + S_hy
    mu_y = p.p_dy1 * (1 - p.p_dy3 * gamma**2)
    C_y = p.p_cy1
    D_y = mu_y * F_z
    E_y = p.p_ey1
    K_y = F_z * p.p_ky1 * load_factor(F_z, p)
    B_y = K_y / (C_y * D_y)
    F_y = (
        D_y
        * math.sin(
            C_y * math.atan(B_y * alpha_y - E_y * (B_y * alpha_y - math.atan(B_y * alpha_y)))
        )
        + S_vy
    )
    return [F_y, mu_y]


def load_factor(F_z: float, p: Any) -> float:
    """Return ``max(1 - d (Fz/Fz0 - 1), 0.2)`` of a degressive tyre, 1.0 for the package's.

    Args:
        F_z: vertical load, N.
        p: the tyre parameters; ``vse_load_degression`` (d, -) and ``vse_nominal_load``
            (Fz0, N) are read when present.
    """
    d = getattr(p, "vse_load_degression", 0.0)
    if d == 0.0:
        return 1.0
    return max(1.0 - d * (F_z / p.vse_nominal_load - 1.0), 0.2)


SMOOTH_TYRE_MODEL = types.SimpleNamespace(
    formula_longitudinal=package_tyre.formula_longitudinal,
    formula_lateral=formula_lateral_smooth,
    formula_longitudinal_comb=package_tyre.formula_longitudinal_comb,
    formula_lateral_comb=package_tyre.formula_lateral_comb,
)
"""Drop-in for the ``tireModel`` module that ``vehicle_dynamics_mb`` calls through."""


@contextmanager
def smoothed_tyre_model() -> Iterator[None]:
    """Within the block, ``vehicle_dynamics_mb`` uses ``formula_lateral_smooth``.

    The previous reference is restored on exit (also on error); nesting is safe.
    """
    previous = package_mb.tireModel
    package_mb.tireModel = SMOOTH_TYRE_MODEL
    try:
        yield
    finally:
        package_mb.tireModel = previous


def lateral_force(kappa: float, alpha: float, gamma: float, F_z: float, p: Any) -> float:
    """Combined-slip lateral tyre force as the plant computes it, N (plant frame).

    Args:
        kappa: longitudinal slip, -.
        alpha: slip angle, rad (plant frame).
        gamma: camber, rad.
        F_z: vertical load, N.
        p: the package's tyre parameters.
    """
    F0_y, mu_y = formula_lateral_smooth(alpha, gamma, F_z, p)
    return package_tyre.formula_lateral_comb(kappa, alpha, gamma, mu_y, F_z, F0_y, p)


def longitudinal_force(kappa: float, alpha: float, gamma: float, F_z: float, p: Any) -> float:
    """Combined-slip longitudinal tyre force as the plant computes it, N (wheel x)."""
    F0_x = package_tyre.formula_longitudinal(kappa, gamma, F_z, p)
    return package_tyre.formula_longitudinal_comb(kappa, alpha, F0_x, p)


def lateral_force_slope(
    kappa: float, alpha: float, gamma: float, F_z: float, p: Any, step: float = 1.0e-5
) -> float:
    """Instantaneous cornering stiffness dFy/dalpha of the plant's tyre, N/rad (plant frame).

    Central difference of ``lateral_force`` in alpha with step ``step`` (rad), all
    other inputs held.
    """
    up = lateral_force(kappa, alpha + step, gamma, F_z, p)
    down = lateral_force(kappa, alpha - step, gamma, F_z, p)
    return (up - down) / (2.0 * step)
