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

import numba
import numpy as np

from vehicle_state_estimator.models import four_wheel as fw
from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import ModelSpec
from vehicle_state_estimator.signals import WHEELS, FloatArray

C = fw.C
FZ = 8
"""Input index of the first wheel load."""

STATE_NAMES: tuple[str, ...] = fw.STATE_NAMES
STATE_UNITS: tuple[str, ...] = ("m/s", "m/s", "rad/s", *("N",) * 4, *("1/rad",) * 4)
INPUT_NAMES: tuple[str, ...] = (*fw.INPUT_NAMES, *(f"fz_{w}" for w in WHEELS))
INPUT_UNITS: tuple[str, ...] = (*fw.INPUT_UNITS, *("N",) * 4)

DEFAULT_COEFFICIENT = 20.0
"""Initial c, 1/rad (C/Fz of a passenger-car tyre is typically 15-30 1/rad)."""


@numba.njit(cache=True, fastmath=False)
def process_points(X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """F for every row of X (sigma points, (N, 11)) into the rows of ``out``."""
    m, iz, lf, lr = p[pv.MASS], p[pv.YAW_INERTIA], p[pv.LF], p[pv.LR]
    hf, hr, sigma = 0.5 * p[pv.TRACK_FRONT], 0.5 * p[pv.TRACK_REAR], p[pv.RELAXATION_LENGTH]
    mu, cs = p[pv.TYRE_FRICTION], p[pv.TYRE_SHAPE]
    xs = (lf, lf, -lr, -lr)
    ys = (hf, -hf, hr, -hr)
    cd = np.empty(4)
    sd = np.empty(4)
    for i in range(4):
        cd[i] = math.cos(u[i])
        sd[i] = math.sin(u[i])
    relax = sigma > 0.0
    for k in range(X.shape[0]):
        x = X[k]
        o = out[k]
        vx, vy, r = x[0], x[1], x[2]
        sfx = 0.0
        sfy = 0.0
        mz = 0.0
        gain = 1.0
        if relax:
            gain = min(max(dt * vx / sigma, 0.0), 1.0)
        for i in range(4):
            xi = xs[i]
            yi = ys[i]
            fy = x[3 + i]
            fxi = u[4 + i]
            fbx = fxi * cd[i] - fy * sd[i]
            fby = fxi * sd[i] + fy * cd[i]
            sfx += fbx
            sfy += fby
            mz += xi * fby - yi * fbx
            alpha = u[i] - math.atan((vy + xi * r) / (vx - yi * r))
            target = lt.force(alpha, u[FZ + i], x[C + i], mu, cs)
            if relax:
                o[3 + i] = fy + gain * (target - fy)
            else:
                o[3 + i] = target
            o[C + i] = x[C + i]
        o[0] = vx + dt * (vy * r + sfx / m)
        o[1] = vy + dt * (-vx * r + sfy / m)
        o[2] = r + dt * mz / iz


@numba.njit(cache=True, fastmath=False)
def step_inputs(
    steer: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    fz: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    measure_velocity: bool,
    u: FloatArray,
    z: FloatArray,
) -> None:
    """``four_wheel.step_inputs`` plus the wheel loads in u[8:12] (static where missing)."""
    fw.step_inputs(steer, fx, fy, fz, speed, yaw_rate, sensor_vx, sensor_vy, measure_velocity, u, z)
    for i in range(4):
        u[FZ + i] = fz[i]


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
    """``process_points`` with missing loads replaced by the static ones."""
    v = u.copy()
    loads = np.empty(4)
    _loads(u, p, loads)
    for i in range(4):
        v[FZ + i] = loads[i]
    process_points(X, v, p, dt, out)


@numba.njit(cache=True, fastmath=False)
def stiffness_point(
    x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray, scale: FloatArray
) -> None:
    """Published stiffness per tyre: the secant Fy/alpha of the estimate, N/rad; scale = it / c."""
    lf, lr = p[pv.LF], p[pv.LR]
    hf, hr = 0.5 * p[pv.TRACK_FRONT], 0.5 * p[pv.TRACK_REAR]
    xs = (lf, lf, -lr, -lr)
    ys = (hf, -hf, hr, -hr)
    loads = np.empty(4)
    _loads(u, p, loads)
    for i in range(4):
        alpha = u[i] - math.atan((x[1] + xs[i] * x[2]) / (x[0] - ys[i] * x[2]))
        c = x[C + i]
        out[i] = lt.secant(alpha, loads[i], c, p[pv.TYRE_FRICTION], p[pv.TYRE_SHAPE])
        scale[i] = out[i] / c if c != 0.0 else loads[i]


MODEL = ModelSpec(
    name="four_wheel_load",
    state_names=STATE_NAMES,
    state_units=STATE_UNITS,
    input_names=INPUT_NAMES,
    input_units=INPUT_UNITS,
    measurement_names_base=fw.MEASUREMENT_NAMES,
    measurement_names_velocity=fw.MEASUREMENT_NAMES_VELOCITY,
    measurement_units=fw.MEASUREMENT_UNITS,
    angle_states=(),
    angle_measurements_velocity=(),
    stiffness_states=tuple(C + i for i in range(4)),
    stiffness_keys=WHEELS,
    axle_of_stiffness=(0, 0, 1, 1),
    stiffness_per_tyre=1.0 / lt.NOMINAL_LOAD,
    speed_state=fw.VX,
    measured_states_base=fw.MODEL.measured_states_base,
    measured_states_velocity=fw.MODEL.measured_states_velocity,
    process_points=process_points_loads,
    measure_point=fw.measure_point,
    step_inputs=step_inputs,
    init_point=fw.init_point,
    slip_point=fw.slip_point,
    pack_estimate=fw.pack_estimate,
    stiffness_point=stiffness_point,
    # SPEC Q except r (x0.01) and c: 1e-2 (1/rad)^2 per
    # ms, ~ the SPEC 8.53e4 (N/rad)^2 at a 3 kN load (chosen on the Ford Escort runs).
    default_process_noise=(5.55e-5, 1e-13, 1.53e-7, *[1e-4] * 4, *[1e-2] * 4),
    default_measurement_noise=fw.MODEL.default_measurement_noise,
    default_initial_state=(20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *[DEFAULT_COEFFICIENT] * 4),
    # as four_wheel; c sigma 5 1/rad (25 % of the guess)
    default_initial_covariance=(1.0, 0.5**2, 0.1**2, *[500.0**2] * 4, *[5.0**2] * 4),
)
