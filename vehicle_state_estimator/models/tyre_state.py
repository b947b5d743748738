"""Each tyre's instantaneous cornering stiffness dFy/dalpha and saturation indicator.

For the models with the force-peak tyre of ``models.load_tyre`` (``*_load`` and
``*_friction``), at the estimate's slip angle alpha (rad), the measured load Fz (N;
the static load where missing), the tyre's coefficient c (1/rad) and the friction mu
(the ``*_friction`` state, else ``vehicle.tyre_friction``), with B = c / (Cs mu):

    slope      = dFy/dalpha = c Fz cos(Cs atan(B alpha)) / (1 + (B alpha)^2)   (N/rad)
    saturation = 1 - slope / (c Fz)          0 in the linear range, 1 at the force peak

(above 1 past the peak). Per wheel FL FR RL RR (four-wheel, body frame REP-103,
alpha_i = delta_i - atan((Vy + x_i r) / (Vx - y_i r))) or per axle (bicycle,
alpha as ``bicycle.slip_point``, Fz the axle load): the keys of
``Estimate.cornering_stiffness``. The published cornering stiffness stays the secant
Fy/alpha; the slope is what a linearised controller needs near the limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np

from vehicle_state_estimator.models import bicycle_load as bl
from vehicle_state_estimator.models import four_wheel_load as fl
from vehicle_state_estimator.models import friction_state as fs
from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import ModelSpec
from vehicle_state_estimator.signals import FloatArray

_BICYCLE_SLIPS = bl.MODEL.slip_point


@numba.njit(cache=True, fastmath=False)
def four_wheel_tyres(
    x: FloatArray, u: FloatArray, p: FloatArray, mu_state: int, slope: FloatArray,
    saturation: FloatArray,
) -> None:  # fmt: skip
    """Slope (N/rad) and saturation of the four tyres into ``slope``/``saturation`` (4,).

    ``x``/``u`` in the ``four_wheel_load`` layout; mu = x[mu_state] when mu_state >= 0.
    """
    mu = p[pv.TYRE_FRICTION] if mu_state < 0 else fs.clipped(x[mu_state])
    cs = p[pv.TYRE_SHAPE]
    lf, lr = p[pv.LF], p[pv.LR]
    hf, hr = 0.5 * p[pv.TRACK_FRONT], 0.5 * p[pv.TRACK_REAR]
    xs = (lf, lf, -lr, -lr)
    ys = (hf, -hf, hr, -hr)
    loads = np.empty(4)
    lt.static_loads(p[pv.MASS], lf, lr, loads)
    vx, vy, r = x[0], x[1], x[2]
    for i in range(4):
        fz = u[fl.FZ + i] if math.isfinite(u[fl.FZ + i]) else loads[i]
        alpha = u[i] - math.atan((vy + xs[i] * r) / (vx - ys[i] * r))
        c = x[fl.C + i]
        slope[i] = lt.slope(alpha, fz, c, mu, cs)
        saturation[i] = lt.saturation(alpha, fz, c, mu, cs)


@numba.njit(cache=True, fastmath=False)
def bicycle_tyres(
    x: FloatArray, u: FloatArray, p: FloatArray, mu_state: int, slope: FloatArray,
    saturation: FloatArray,
) -> None:  # fmt: skip
    """Slope (N/rad) and saturation of the two axles (``bicycle_load`` layout, p[SPEED] = Vx)."""
    mu = p[pv.TYRE_FRICTION] if mu_state < 0 else fs.clipped(x[mu_state])
    cs = p[pv.TYRE_SHAPE]
    loads = np.empty(4)
    lt.static_loads(p[pv.MASS], p[pv.LF], p[pv.LR], loads)
    fz = (u[bl.FZ_FRONT], u[bl.FZ_REAR])
    static = (loads[0] + loads[1], loads[2] + loads[3])
    alphas = np.empty(2)
    _BICYCLE_SLIPS(x, u, p, alphas)
    for k in range(2):
        load = fz[k] if math.isfinite(fz[k]) else static[k]
        c = x[bl.C_FRONT + k]
        slope[k] = lt.slope(alphas[k], load, c, mu, cs)
        saturation[k] = lt.saturation(alphas[k], load, c, mu, cs)


TYRE_FUNCTIONS = {
    "four_wheel_load": (four_wheel_tyres, -1),
    "four_wheel_friction": (four_wheel_tyres, fs.MU_FW),
    "bicycle_load": (bicycle_tyres, -1),
    "bicycle_friction": (bicycle_tyres, fs.MU_BI),
}
"""Model name -> (tyre function, index of the mu state or -1): the models with a force peak."""


def tyre_state(
    model: str, x: FloatArray, u: FloatArray, p: FloatArray
) -> tuple[FloatArray, FloatArray] | None:
    """(slope N/rad, saturation) per tyre of ``model`` at state x, input u, parameters p.

    None for a model without a force-peak tyre (the linear tyre's slope is its stiffness).
    """
    entry = TYRE_FUNCTIONS.get(model)
    if entry is None:
        return None
    function, mu_state = entry
    n = 4 if function is four_wheel_tyres else 2
    slope, saturation = np.empty(n), np.empty(n)
    function(x, u, p, mu_state, slope, saturation)
    return slope, saturation


def _no_tyre_fields(x: FloatArray) -> dict[str, dict[str, float]]:
    return {}


def tyre_dicts_function(
    model: ModelSpec, u: FloatArray, p: FloatArray
) -> Callable[[FloatArray], dict[str, dict[str, float]]]:
    """The function state -> ``Estimate`` fields ``tyre_slope``, ``tyre_saturation`` of ``model``.

    ``u`` and ``p`` are the step's input and parameter vectors (the estimator's step
    memory, read at the call); a model without a force-peak tyre gives {} (the fields
    keep their None default).
    """
    entry = TYRE_FUNCTIONS.get(model.name)
    if entry is None:
        return _no_tyre_fields
    function, mu_state = entry
    keys = model.stiffness_keys
    n = len(keys)

    def fields(x: FloatArray) -> dict[str, dict[str, float]]:
        slope, saturation = np.empty(n), np.empty(n)
        function(x, u, p, mu_state, slope, saturation)
        return {
            "tyre_slope": dict(zip(keys, slope.tolist(), strict=True)),
            "tyre_saturation": dict(zip(keys, saturation.tolist(), strict=True)),
        }

    return fields
