"""Load-aware four-wheel model with a force-peak tyre (``model: four_wheel_load``).

The four-wheel model of SPEC.md with each tyre's stiffness following its measured
load (the study's recommended load sensitivity) and saturating at mu Fz
(``models.load_tyre``). Body frame REP-103, SI units, wheel order FL FR RL RR.

- state x = [Vx, Vy, r, FyFL, FyFR, FyRL, FyRR, cFL, cFR, cRL, cRR]: as
  ``four_wheel`` except that the last four are cornering-stiffness *coefficients*
  c_i (1/rad): C_i = c_i Fz_i at zero slip, a slowly varying random walk.
- input u = [d x4, Fx x4, Fz x4]: steer (rad), Fx (N, wheel frame) and the
  measured wheel loads Fz (N, positive up; a missing load is replaced by the
  static load m g lr / (2 l) front, m g lf / (2 l) rear).
- measurements as ``four_wheel``: [Vx, (Vy,) r, Fy x4], h(x) = x[sel].

Process model as ``four_wheel`` with the tyre
  Fy_i,k = mu Fz_i sin(Cs atan(c_i alpha_i / (Cs mu)))   (``load_tyre.force``)
(with relaxation length sigma > 0: Fy_k = Fy + min(dt Vx / sigma, 1)(target - Fy)),
c_k = c. mu = ``vehicle.tyre_friction``, Cs = ``vehicle.tyre_shape``.
Published cornering stiffness: the secant Fy_i(alpha_i)/alpha_i of the estimate, N/rad.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numba
import numpy as np

from vehicle_state_estimator.models import four_wheel as fw
from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import SIG_FZ
from vehicle_state_estimator.signals import WHEELS, FloatArray

C, FZ = fw.C, fw.FZ

DEFAULT_COEFFICIENT = 20.0
"""Initial c, 1/rad (C/Fz of a passenger-car tyre is typically 15-30 1/rad)."""


@numba.njit(cache=True, fastmath=False)
def step_inputs(sig: FloatArray, measure_velocity: bool, u: FloatArray, z: FloatArray) -> None:
    """``four_wheel.step_inputs`` plus the wheel loads in u[8:12] (static where missing)."""
    fw.step_inputs(sig, measure_velocity, u, z)
    for i in range(4):
        u[FZ + i] = sig[SIG_FZ + i]


@numba.njit(cache=True, fastmath=False)
def _loads(u: FloatArray, p: FloatArray, out: FloatArray) -> None:
    lt.static_loads(p[pv.MASS], p[pv.LF], p[pv.LR], out)
    for i in range(4):
        if math.isfinite(u[FZ + i]):
            out[i] = u[FZ + i]


@numba.njit(cache=True, fastmath=False)
def process_points_loads(
    X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray
) -> None:
    """F of every row of X, force-peak tyre, missing loads replaced by the static ones."""
    if (
        math.isfinite(u[FZ])
        and math.isfinite(u[FZ + 1])
        and math.isfinite(u[FZ + 2])
        and math.isfinite(u[FZ + 3])
    ):
        fw.process_points(X, u, p, dt, out)
        return
    v = u.copy()
    loads = np.empty(4)
    _loads(u, p, loads)
    for i in range(4):
        v[FZ + i] = loads[i]
    fw.process_points(X, v, p, dt, out)


@numba.njit(cache=True, fastmath=False)
def stiffness_point(
    x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray, scale: FloatArray
) -> None:
    """Published stiffness per tyre: the secant Fy/alpha of the estimate, N/rad; scale = it / c.

    Mu from a 12th state entry (``four_wheel_friction``, clipped as in f) when x has
    one, else ``vehicle.tyre_friction``.
    """
    mu = lt.friction_clipped(x[fw.MU]) if x.shape[0] > fw.MU else p[pv.TYRE_FRICTION]
    xs, ys = fw.wheel_positions(p)
    loads = np.empty(4)
    _loads(u, p, loads)
    for i in range(4):
        alpha = fw.wheel_slip(u[fw.DELTA + i], x[fw.VX], x[fw.VY], x[fw.R], xs[i], ys[i])
        c = x[C + i]
        out[i] = lt.secant(alpha, loads[i], c, mu, p[pv.TYRE_SHAPE])
        scale[i] = out[i] / c if c != 0.0 else loads[i]


MODEL = replace(
    fw.MODEL,
    name="four_wheel_load",
    state_units=("m/s", "m/s", "rad/s", *("N",) * 4, *("1/rad",) * 4),
    input_names=(*fw.INPUT_NAMES, *(f"fz_{w}" for w in WHEELS)),
    input_units=(*fw.INPUT_UNITS, *("N",) * 4),
    stiffness_per_tyre=1.0 / lt.NOMINAL_LOAD,
    process_points=process_points_loads,
    step_inputs=step_inputs,
    stiffness_point=stiffness_point,
    # SPEC Q except r (x0.01) and c: 1e-2 (1/rad)^2 per
    # ms, ~ the SPEC 8.53e4 (N/rad)^2 at a 3 kN load (chosen on the Ford Escort runs).
    default_process_noise=(5.55e-5, 1e-13, 1.53e-7, *[1e-4] * 4, *[1e-2] * 4),
    default_initial_state=(20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *[DEFAULT_COEFFICIENT] * 4),
    # as four_wheel; c sigma 5 1/rad (25 % of the guess)
    default_initial_covariance=(1.0, 0.5**2, 0.1**2, *[500.0**2] * 4, *[5.0**2] * 4),
)
