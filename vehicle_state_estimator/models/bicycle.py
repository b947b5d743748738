"""Bicycle (single-track) model of SPEC.md: state, input, measurements, f and h.

Body frame REP-103 (x forward, y left, z up), SI units, angles in rad.

- state x = [beta, r, Caf, Car]: CoG sideslip (rad), yaw rate (rad/s), front and
  rear axle cornering stiffness (N/rad, positive).
- input u = [delta_f, delta_r, Fxf, Fxr]: axle road-wheel steer (rad, positive
  left) and axle longitudinal force in the wheel frame (N).
- parameter Vx: the step's measured longitudinal speed (m/s), ``parameters.SPEED``.
- measurements z = [r, Fyf, Fyr] or, with ``measure_velocity``, [beta, r, Fyf, Fyr];
  Fy is the axle lateral force in the WHEEL frame (SPEC Decision: h = Ca*alpha).

Slip angles: alpha_f = delta_f - beta - lf*r/Vx, alpha_r = delta_r - beta + lr*r/Vx.
Process model (Euler, step dt):
  beta_k = beta + dt*((Fyf cos df + Fxf sin df + Fyr cos dr + Fxr sin dr)/(m Vx) - r)
  r_k    = r + dt*(lf (Fyf cos df + Fxf sin df) - lr (Fyr cos dr + Fxr sin dr))/Iz
  Caf_k = Caf, Car_k = Car (random walk).
Each function exists twice: a vectorised numpy version (readable reference,
numpy and filterpy backends) and a numba per-point version (the fast backend).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.signals import FloatArray

MODEL_ID = 0
STATE_NAMES: tuple[str, ...] = ("beta", "r", "c_front", "c_rear")
STATE_UNITS: tuple[str, ...] = ("rad", "rad/s", "N/rad", "N/rad")
INPUT_NAMES: tuple[str, ...] = ("delta_front", "delta_rear", "fx_front", "fx_rear")
INPUT_UNITS: tuple[str, ...] = ("rad", "rad", "N", "N")
MEASUREMENT_NAMES: tuple[str, ...] = ("r", "fy_front", "fy_rear")
MEASUREMENT_NAMES_VELOCITY: tuple[str, ...] = ("beta", "r", "fy_front", "fy_rear")
MEASUREMENT_UNITS: dict[str, str] = {"beta": "rad", "r": "rad/s", "fy_front": "N", "fy_rear": "N"}
ANGLE_STATES: tuple[int, ...] = (0,)
"""State indices wrapped to (-pi, pi]."""
STIFFNESS_STATES: tuple[int, ...] = (2, 3)
STIFFNESS_PER_TYRE: float = 2.0
"""An axle stiffness state is two tyres: limits per tyre are multiplied by this."""
N_STATE = 4
N_INPUT = 4


def process(x: FloatArray, u: FloatArray, p: FloatArray, dt: float) -> FloatArray:
    """Euler step of the process model for one state (n,) or many (N, n) (numpy)."""
    beta, r, caf, car = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    df, dr, fxf, fxr = u[0], u[1], u[2], u[3]
    m, iz, lf, lr, vx = p[pv.MASS], p[pv.YAW_INERTIA], p[pv.LF], p[pv.LR], p[pv.SPEED]
    fyf = caf * (df - beta - lf * r / vx)
    fyr = car * (dr - beta + lr * r / vx)
    ff = fyf * np.cos(df) + fxf * np.sin(df)
    fr = fyr * np.cos(dr) + fxr * np.sin(dr)
    out = np.array(x, dtype=float, copy=True)
    out[..., 0] = beta + dt * ((ff + fr) / (m * vx) - r)
    out[..., 1] = r + dt * (lf * ff - lr * fr) / iz
    return out


def measure(x: FloatArray, u: FloatArray, p: FloatArray, measure_velocity: bool) -> FloatArray:
    """Measurement model h(x) for (n,) or (N, n) states (numpy): [beta,] r, Fyf, Fyr."""
    beta, r, caf, car = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    lf, lr, vx = p[pv.LF], p[pv.LR], p[pv.SPEED]
    rows = [r, caf * (u[0] - beta - lf * r / vx), car * (u[1] - beta + lr * r / vx)]
    if measure_velocity:
        rows.insert(0, beta)
    return np.stack(rows, axis=-1)


def axle_slip_angles(x: FloatArray, u: FloatArray, p: FloatArray) -> FloatArray:
    """Slip angles (alpha_f, alpha_r) of one state, rad."""
    beta, r = x[0], x[1]
    lf, lr, vx = p[pv.LF], p[pv.LR], p[pv.SPEED]
    return np.array([u[0] - beta - lf * r / vx, u[1] - beta + lr * r / vx])


@numba.njit(cache=True, fastmath=False)
def process_point(x: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """Numba version of ``process`` for one state, written into ``out``."""
    beta, r, caf, car = x[0], x[1], x[2], x[3]
    df, dr = u[0], u[1]
    m, iz, lf, lr, vx = p[0], p[1], p[2], p[3], p[7]
    fyf = caf * (df - beta - lf * r / vx)
    fyr = car * (dr - beta + lr * r / vx)
    ff = fyf * math.cos(df) + u[2] * math.sin(df)
    fr = fyr * math.cos(dr) + u[3] * math.sin(dr)
    out[0] = beta + dt * ((ff + fr) / (m * vx) - r)
    out[1] = r + dt * (lf * ff - lr * fr) / iz
    out[2] = caf
    out[3] = car


@numba.njit(cache=True, fastmath=False)
def process_points(X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """``process_point`` for every row of X (sigma points, (N, 4)) into the rows of ``out``.

    The steer cos/sin are the same for every point, so they are computed once; the
    arithmetic per point is that of ``process_point``.
    """
    df, dr = u[0], u[1]
    m, iz, lf, lr, vx = p[0], p[1], p[2], p[3], p[7]
    cf, sf = math.cos(df), math.sin(df)
    cr, sr = math.cos(dr), math.sin(dr)
    mvx = m * vx
    for k in range(X.shape[0]):
        beta, r, caf, car = X[k, 0], X[k, 1], X[k, 2], X[k, 3]
        fyf = caf * (df - beta - lf * r / vx)
        fyr = car * (dr - beta + lr * r / vx)
        ff = fyf * cf + u[2] * sf
        fr = fyr * cr + u[3] * sr
        out[k, 0] = beta + dt * ((ff + fr) / mvx - r)
        out[k, 1] = r + dt * (lf * ff - lr * fr) / iz
        out[k, 2] = caf
        out[k, 3] = car


@numba.njit(cache=True, fastmath=False)
def measure_point(
    x: FloatArray, u: FloatArray, p: FloatArray, measure_velocity: bool, out: FloatArray
) -> None:
    """Numba version of ``measure`` for one state, written into ``out``."""
    beta, r = x[0], x[1]
    lf, lr, vx = p[2], p[3], p[7]
    k = 0
    if measure_velocity:
        out[0] = beta
        k = 1
    out[k] = r
    out[k + 1] = x[2] * (u[0] - beta - lf * r / vx)
    out[k + 2] = x[3] * (u[1] - beta + lr * r / vx)


@numba.njit(cache=True, fastmath=False)
def measurement_states(measure_velocity: bool, out: FloatArray) -> bool:
    """False: h is not a selection of states (Fy = C alpha is bilinear); ``out`` untouched."""
    return False


# --- per-step helpers of the fused estimator step (numba_ukf.estimator_step); each
# mirrors the estimator's numpy/Python code operation by operation (same rounding).
@numba.njit(cache=True, fastmath=False)
def step_inputs(
    steer: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    measure_velocity: bool,
    u: FloatArray,
    z: FloatArray,
) -> None:
    """Axle input u and measurement z (NaN where missing) from per-wheel signals (numba)."""
    u[0] = 0.5 * (steer[0] + steer[1])
    u[1] = 0.5 * (steer[2] + steer[3])
    u[2] = fx[0] + fx[1]
    u[3] = fx[2] + fx[3]
    k = 0
    if measure_velocity:
        z[0] = math.atan2(sensor_vy, sensor_vx)
        k = 1
    z[k] = yaw_rate
    z[k + 1] = fy[0] + fy[1]
    z[k + 2] = fy[2] + fy[3]


@numba.njit(cache=True, fastmath=False)
def slip_point(x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray) -> None:
    """Numba version of ``axle_slip_angles``, written into ``out`` (2,), rad."""
    beta, r = x[0], x[1]
    lf, lr, vx = p[2], p[3], p[7]
    out[0] = u[0] - beta - lf * r / vx
    out[1] = u[1] - beta + lr * r / vx


@numba.njit(cache=True, fastmath=False)
def init_point(
    x: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    fy: FloatArray,
    measure_velocity: bool,
) -> None:
    """Overwrite the speed-like states of the initial state ``x`` from the measurements."""
    if math.isfinite(yaw_rate):
        x[1] = yaw_rate
    if measure_velocity:
        beta = math.atan2(sensor_vy, sensor_vx)
        if math.isfinite(beta):
            x[0] = beta


@numba.njit(cache=True, fastmath=False)
def pack_estimate(
    x: FloatArray, P: FloatArray, speed: float, velocity: FloatArray, vcov: FloatArray
) -> tuple[float, float]:
    """Velocity (Vx, Vy, r), its 3x3 covariance and (sideslip, variance) of the posterior.

    Vx is the measured speed (a parameter): d(Vy)/d(beta) = Vx sec^2 beta.
    """
    beta, r = x[0], x[1]
    vx = speed if math.isfinite(speed) else math.nan
    velocity[0] = vx
    velocity[1] = vx * math.tan(beta)
    velocity[2] = r
    c = math.cos(beta)
    j10 = vx / (c * c)
    # J @ P[:2, :2] @ J.T with J = [[0, 0], [j10, 0], [0, 1]], summed as numpy does
    jr = ((0.0, 0.0), (j10, 0.0), (0.0, 1.0))
    for i in range(3):
        a0 = jr[i][0] * P[0, 0] + jr[i][1] * P[1, 0]
        a1 = jr[i][0] * P[0, 1] + jr[i][1] * P[1, 1]
        for k in range(3):
            vcov[i, k] = a0 * jr[k][0] + a1 * jr[k][1]
    return beta, P[0, 0]
