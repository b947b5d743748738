"""Load-aware bicycle model with a force-peak tyre (``model: bicycle_load``).

The bicycle model of SPEC.md with each axle's stiffness following its measured
load and saturating at mu Fz (``models.load_tyre``). Body frame REP-103, SI units.

- state x = [beta, r, cf, cr]: sideslip (rad), yaw rate (rad/s) and the axle
  cornering-stiffness *coefficients* (1/rad): C_axle = c Fz_axle at zero slip.
- input u = [delta_f, delta_r, Fxf, Fxr, Fzf, Fzr]: as ``bicycle`` plus the axle
  loads (N; left + right measured wheel loads; a missing wheel load is replaced by
  its static load).
- parameter Vx: the step's measured speed; measurements as ``bicycle``.

Tyre (per axle, alpha as ``bicycle``): Fy = mu Fz sin(Cs atan(c alpha / (Cs mu)))
(``load_tyre.force``), used in the process model and in h:
  beta_k = beta + dt*((Fyf cos df + Fxf sin df + Fyr cos dr + Fxr sin dr)/(m Vx) - r)
  r_k    = r + dt*(lf (Fyf cos df + Fxf sin df) - lr (Fyr cos dr + Fxr sin dr))/Iz
  c_k = c;   h = [(beta,) r, Fyf, Fyr].
Published cornering stiffness: the secant Fy(alpha)/alpha per axle, N/rad.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numba
import numpy as np

from vehicle_state_estimator.models import bicycle as bi
from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import SIG_FZ
from vehicle_state_estimator.signals import FloatArray

BETA, R, C_FRONT, C_REAR = bi.BETA, bi.R, bi.C_FRONT, bi.C_REAR
DELTA_FRONT, DELTA_REAR, FZ_FRONT, FZ_REAR = bi.DELTA_FRONT, bi.DELTA_REAR, bi.FZ_FRONT, bi.FZ_REAR


@numba.njit(cache=True, fastmath=False)
def step_inputs(sig: FloatArray, measure_velocity: bool, u: FloatArray, z: FloatArray) -> None:
    """``bicycle.step_inputs`` plus the axle loads u[4:6] (NaN wheel loads: filled in f/h)."""
    bi.step_inputs(sig, measure_velocity, u, z)
    fz = SIG_FZ
    u[FZ_FRONT] = sig[fz] + sig[fz + 1]
    u[FZ_REAR] = sig[fz + 2] + sig[fz + 3]
    # a missing wheel load: keep the wheel-load fallback for the kernel (marked NaN here,
    # replaced by the static load in ``_with_loads``)
    for i in range(4):
        if not math.isfinite(sig[fz + i]):
            u[FZ_FRONT if i < 2 else FZ_REAR] = math.nan


@numba.njit(cache=True, fastmath=False)
def _with_loads(u: FloatArray, p: FloatArray) -> FloatArray:
    """U with a non-finite axle load replaced by the static one (a copy; u itself if none is)."""
    if math.isfinite(u[FZ_FRONT]) and math.isfinite(u[FZ_REAR]):
        return u
    v = u.copy()
    loads = np.empty(4)
    lt.static_loads(p[pv.MASS], p[pv.LF], p[pv.LR], loads)
    if not math.isfinite(v[FZ_FRONT]):
        v[FZ_FRONT] = loads[0] + loads[1]
    if not math.isfinite(v[FZ_REAR]):
        v[FZ_REAR] = loads[2] + loads[3]
    return v


@numba.njit(cache=True, fastmath=False)
def process_points_loads(
    X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray
) -> None:
    """F of every row of X, force-peak tyre, missing loads replaced by the static ones."""
    bi.process_points(X, _with_loads(u, p), p, dt, out)


@numba.njit(cache=True, fastmath=False)
def measure_point_loads(
    x: FloatArray, u: FloatArray, p: FloatArray, measure_velocity: bool, out: FloatArray
) -> None:
    """H of one state, force-peak tyre, missing loads replaced by the static ones."""
    bi.measure_point(x, _with_loads(u, p), p, measure_velocity, out)


@numba.njit(cache=True, fastmath=False)
def stiffness_point(
    x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray, scale: FloatArray
) -> None:
    """Published stiffness per axle: the secant Fy/alpha of the estimate, N/rad; scale = it / c.

    Mu from a 5th state entry (``bicycle_friction``, clipped as in f and h) when x has
    one, else ``vehicle.tyre_friction``.
    """
    v = _with_loads(u, p)
    lf, lr, vx = p[pv.LF], p[pv.LR], p[pv.SPEED]
    mu = lt.friction_clipped(x[bi.MU]) if x.shape[0] > bi.MU else p[pv.TYRE_FRICTION]
    cs = p[pv.TYRE_SHAPE]
    beta, r = x[BETA], x[R]
    af = v[DELTA_FRONT] - beta - lf * r / vx
    ar = v[DELTA_REAR] - beta + lr * r / vx
    out[0] = lt.secant(af, v[FZ_FRONT], x[C_FRONT], mu, cs)
    out[1] = lt.secant(ar, v[FZ_REAR], x[C_REAR], mu, cs)
    scale[0] = out[0] / x[C_FRONT] if x[C_FRONT] != 0.0 else v[FZ_FRONT]
    scale[1] = out[1] / x[C_REAR] if x[C_REAR] != 0.0 else v[FZ_REAR]


MODEL = replace(
    bi.MODEL,
    name="bicycle_load",
    state_units=("rad", "rad/s", "1/rad", "1/rad"),
    input_names=(*bi.INPUT_NAMES, "fz_front", "fz_rear"),
    input_units=(*bi.INPUT_UNITS, "N", "N"),
    # the per-tyre limits (N/rad) at the nominal load; an axle coefficient is per
    # newton of axle load like a tyre's, so the same limits apply
    stiffness_per_tyre=1.0 / lt.NOMINAL_LOAD,
    process_points=process_points_loads,
    measure_point=measure_point_loads,
    step_inputs=step_inputs,
    stiffness_point=stiffness_point,
    # SPEC Q (r: 1.53e-7 was better on the steady phases but recovers slowly after a
    # 0.5 s speed or yaw-rate outage) and c: 1e-2 (1/rad)^2 per ms
    # (chosen on the Ford Escort runs).
    default_process_noise=(1e-12, 1.53e-6, 1e-2, 1e-2),
    default_initial_state=(0.0, 0.0, 20.0, 20.0),
    # beta 1 deg, r 0.1 rad/s, c sigma 5 1/rad (25 % of the guess)
    default_initial_covariance=(float(np.deg2rad(1.0) ** 2), 0.1**2, 5.0**2, 5.0**2),
)
