"""Bicycle (single-track) model of SPEC.md: state, input, measurements, f and h.

Body frame REP-103 (x forward, y left, z up), SI units, angles in rad.

- state x = [beta, r, Caf, Car]: CoG sideslip (rad), yaw rate (rad/s), front and
  rear axle cornering stiffness (N/rad, positive).
- input u = [delta_f, delta_r, Fxf, Fxr]: axle road-wheel steer (rad, positive
  left; mean of the two wheels) and axle longitudinal force in the wheel frame
  (N; left + right).
- parameter Vx: the step's measured longitudinal speed (m/s), ``parameters.SPEED``.
- measurements z = [r, Fyf, Fyr] or, with ``measure_velocity``, [beta, r, Fyf, Fyr]
  with beta = atan2(sensor_vy, sensor_vx); Fy is the axle lateral force in the WHEEL
  frame (left + right; SPEC Decision: h = Ca*alpha).

Slip angles: alpha_f = delta_f - beta - lf*r/Vx, alpha_r = delta_r - beta + lr*r/Vx.
Process model (Euler, step dt):
  beta_k = beta + dt*((Fyf cos df + Fxf sin df + Fyr cos dr + Fxr sin dr)/(m Vx) - r)
  r_k    = r + dt*(lf (Fyf cos df + Fxf sin df) - lr (Fyr cos dr + Fxr sin dr))/Iz
  Caf_k = Caf, Car_k = Car (random walk).
Initialisation: r from the yaw rate and, in the velocity variant, beta from the sensor.
Published velocity: (Vx, Vx tan beta, r), Vx the measured speed (no variance here).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import (
    SIG_FX,
    SIG_FY,
    SIG_SENSOR_VX,
    SIG_SENSOR_VY,
    SIG_STEER,
    SIG_YAW_RATE,
    ModelSpec,
)
from vehicle_state_estimator.signals import AXLES, FloatArray

# state indices
BETA = 0
R = 1
C_FRONT = 2
C_REAR = 3
MU = 4
"""State index of the road friction of the ``bicycle_friction`` state (one past Car)."""
# input indices
DELTA_FRONT = 0
DELTA_REAR = 1
FX_FRONT = 2
FX_REAR = 3
# input indices of the axle loads, N (the load-aware variant ``bicycle_load`` only)
FZ_FRONT = 4
FZ_REAR = 5

STATE_NAMES: tuple[str, ...] = ("beta", "r", "c_front", "c_rear")
STATE_UNITS: tuple[str, ...] = ("rad", "rad/s", "N/rad", "N/rad")
INPUT_NAMES: tuple[str, ...] = ("delta_front", "delta_rear", "fx_front", "fx_rear")
INPUT_UNITS: tuple[str, ...] = ("rad", "rad", "N", "N")
MEASUREMENT_NAMES: tuple[str, ...] = ("r", "fy_front", "fy_rear")
MEASUREMENT_NAMES_VELOCITY: tuple[str, ...] = ("beta", "r", "fy_front", "fy_rear")
MEASUREMENT_UNITS: dict[str, str] = {"beta": "rad", "r": "rad/s", "fy_front": "N", "fy_rear": "N"}


@numba.njit(cache=True, fastmath=False, inline="always")
def axle_forces(
    beta: float, r: float, c_front: float, c_rear: float, mu: float, u: FloatArray, p: FloatArray
) -> tuple[float, float]:
    """Axle lateral forces (Fyf, Fyr), N, wheel frame, of one state.

    Linear tyre Fy = C alpha or, when u carries the axle loads u[FZ_FRONT],
    u[FZ_REAR] (the ``bicycle_load`` input layout), the force-peak tyre of
    ``load_tyre`` with the C states read as the coefficients c and road friction mu.
    """
    lf, lr, vx = p[pv.LF], p[pv.LR], p[pv.SPEED]
    alpha_f = u[DELTA_FRONT] - beta - lf * r / vx
    alpha_r = u[DELTA_REAR] - beta + lr * r / vx
    if u.shape[0] > FZ_REAR:
        cs = p[pv.TYRE_SHAPE]
        return (
            lt.force(alpha_f, u[FZ_FRONT], c_front, mu, cs),
            lt.force(alpha_r, u[FZ_REAR], c_rear, mu, cs),
        )
    return c_front * alpha_f, c_rear * alpha_r


@numba.njit(cache=True, fastmath=False)
def process_points(X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """F for every row of X (sigma points, (N, 4)) into the rows of ``out`` (``axle_forces``).

    When X has a 5th column (the ``bicycle_friction`` state), it is the road friction
    mu: each row's tyres use its own mu (``load_tyre.friction_clipped``) and mu_k = mu;
    otherwise mu is ``vehicle.tyre_friction``. The steer cos/sin are the same for
    every point, so they are computed once.
    """
    friction_state = X.shape[1] > MU
    mu = p[pv.TYRE_FRICTION]
    df, dr = u[DELTA_FRONT], u[DELTA_REAR]
    m, iz, lf, lr, vx = p[pv.MASS], p[pv.YAW_INERTIA], p[pv.LF], p[pv.LR], p[pv.SPEED]
    cf, sf = math.cos(df), math.sin(df)
    cr, sr = math.cos(dr), math.sin(dr)
    mvx = m * vx
    for k in range(X.shape[0]):
        beta, r, caf, car = X[k, BETA], X[k, R], X[k, C_FRONT], X[k, C_REAR]
        if friction_state:
            mu = lt.friction_clipped(X[k, MU])
            out[k, MU] = X[k, MU]
        fyf, fyr = axle_forces(beta, r, caf, car, mu, u, p)
        ff = fyf * cf + u[FX_FRONT] * sf
        fr = fyr * cr + u[FX_REAR] * sr
        out[k, BETA] = beta + dt * ((ff + fr) / mvx - r)
        out[k, R] = r + dt * (lf * ff - lr * fr) / iz
        out[k, C_FRONT] = caf
        out[k, C_REAR] = car


@numba.njit(cache=True, fastmath=False)
def measure_point(
    x: FloatArray, u: FloatArray, p: FloatArray, measure_velocity: bool, out: FloatArray
) -> None:
    """H of one state into ``out``: [beta,] r, Fyf, Fyr (tyre as ``axle_forces``).

    Mu from a 5th state entry (``bicycle_friction``) as in ``process_points``.
    """
    beta, r = x[BETA], x[R]
    mu = lt.friction_clipped(x[MU]) if x.shape[0] > MU else p[pv.TYRE_FRICTION]
    k = 0
    if measure_velocity:
        out[0] = beta
        k = 1
    out[k] = r
    out[k + 1], out[k + 2] = axle_forces(beta, r, x[C_FRONT], x[C_REAR], mu, u, p)


@numba.njit(cache=True, fastmath=False)
def step_inputs(sig: FloatArray, measure_velocity: bool, u: FloatArray, z: FloatArray) -> None:
    """Axle input u and measurement z (NaN where missing) from the packed signals."""
    steer, fx, fy = SIG_STEER, SIG_FX, SIG_FY
    u[DELTA_FRONT] = 0.5 * (sig[steer] + sig[steer + 1])
    u[DELTA_REAR] = 0.5 * (sig[steer + 2] + sig[steer + 3])
    u[FX_FRONT] = sig[fx] + sig[fx + 1]
    u[FX_REAR] = sig[fx + 2] + sig[fx + 3]
    k = 0
    if measure_velocity:
        z[0] = math.atan2(sig[SIG_SENSOR_VY], sig[SIG_SENSOR_VX])
        k = 1
    z[k] = sig[SIG_YAW_RATE]
    z[k + 1] = sig[fy] + sig[fy + 1]
    z[k + 2] = sig[fy + 2] + sig[fy + 3]


@numba.njit(cache=True, fastmath=False)
def slip_point(x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray) -> None:
    """Slip angles (alpha_f, alpha_r) of one state into ``out`` (2,), rad."""
    beta, r = x[BETA], x[R]
    lf, lr, vx = p[pv.LF], p[pv.LR], p[pv.SPEED]
    out[0] = u[DELTA_FRONT] - beta - lf * r / vx
    out[1] = u[DELTA_REAR] - beta + lr * r / vx


@numba.njit(cache=True, fastmath=False)
def init_point(x: FloatArray, sig: FloatArray, measure_velocity: bool) -> None:
    """Overwrite r (and beta in the velocity variant) of the initial state where finite."""
    yaw_rate = sig[SIG_YAW_RATE]
    if math.isfinite(yaw_rate):
        x[R] = yaw_rate
    if measure_velocity:
        beta = math.atan2(sig[SIG_SENSOR_VY], sig[SIG_SENSOR_VX])
        if math.isfinite(beta):
            x[BETA] = beta


@numba.njit(cache=True, fastmath=False)
def pack_estimate(
    x: FloatArray, P: FloatArray, speed: float, velocity: FloatArray, vcov: FloatArray
) -> tuple[float, float]:
    """Velocity (Vx, Vy, r), its 3x3 covariance and (sideslip, variance) of the posterior.

    Vx is the measured speed (a parameter): d(Vy)/d(beta) = Vx sec^2 beta.
    """
    beta, r = x[BETA], x[R]
    vx = speed if math.isfinite(speed) else math.nan
    velocity[0] = vx
    velocity[1] = vx * math.tan(beta)
    velocity[2] = r
    c = math.cos(beta)
    j10 = vx / (c * c)
    # J @ P[:2, :2] @ J.T with J = [[0, 0], [j10, 0], [0, 1]] (state order beta, r)
    jr = ((0.0, 0.0), (j10, 0.0), (0.0, 1.0))
    for i in range(3):
        a0 = jr[i][0] * P[BETA, BETA] + jr[i][1] * P[R, BETA]
        a1 = jr[i][0] * P[BETA, R] + jr[i][1] * P[R, R]
        for k in range(3):
            vcov[i, k] = a0 * jr[k][0] + a1 * jr[k][1]
    return beta, P[BETA, BETA]


def _measurement_noise(measure_velocity: bool) -> tuple[float, ...]:
    force = pv.FORCE_MEASUREMENT_VARIANCE
    base = (1e-3, force, force)
    return (pv.BETA_MEASUREMENT_VARIANCE, *base) if measure_velocity else base


@numba.njit(cache=True, fastmath=False)
def stiffness_point(
    x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray, scale: FloatArray
) -> None:
    """Published stiffness per axle = the C states, N/rad (d out / d state = 1)."""
    out[0] = x[C_FRONT]
    out[1] = x[C_REAR]
    scale[0] = 1.0
    scale[1] = 1.0


MODEL = ModelSpec.of_module(
    globals(),
    name="bicycle",
    angle_states=(BETA,),
    angle_measurements_velocity=(0,),
    stiffness_states=(C_FRONT, C_REAR),
    stiffness_keys=AXLES,
    axle_of_stiffness=(0, 1),
    stiffness_per_tyre=2.0,
    speed_state=-1,
    measured_states_base=None,
    measured_states_velocity=None,
    default_process_noise=(1e-12, 1.53e-6, 1.5e5, 1.1e5),
    default_measurement_noise=_measurement_noise,
    default_initial_state=(0.0, 0.0, 2 * pv.DEFAULT_TYRE_STIFFNESS, 2 * pv.DEFAULT_TYRE_STIFFNESS),
    # beta 1 deg, r 0.1 rad/s, axle stiffness 6e4 N/rad (50 % of the 1.2e5 guess)
    default_initial_covariance=(float(np.deg2rad(1.0) ** 2), 0.1**2, 6.0e4**2, 6.0e4**2),
)
