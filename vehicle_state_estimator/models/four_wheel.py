"""Four-wheel (two-track) model of SPEC.md: state, input, measurements, f and h.

Body frame REP-103 (x forward, y left, z up), SI units, angles in rad. Wheel order
FL, FR, RL, RR at (lf, +Ef/2), (lf, -Ef/2), (-lr, +Er/2), (-lr, -Er/2).

- state x = [Vx, Vy, r, FyFL, FyFR, FyRL, FyRR, CFL, CFR, CRL, CRR]: CoG velocity
  (m/s), yaw rate (rad/s), tyre lateral forces in the wheel frame (N), tyre
  cornering stiffness (N/rad).
- input u = [dFL, dFR, dRL, dRR, FxFL, FxFR, FxRL, FxRR]: steer (rad), Fx wheel frame (N).
- measurements z = [Vx, r, Fy x4] or, with ``measure_velocity``, [Vx, Vy, r, Fy x4].

Body-frame force of wheel i: Fbx = Fx cos d - Fy sin d, Fby = Fx sin d + Fy cos d.
Process model (Euler, step dt, forces from the previous state, steer/Fx current):
  Vx_k = Vx + dt*(Vy r + sum Fbx / m)
  Vy_k = Vy + dt*(-Vx r + sum Fby / m)
  r_k  = r + dt*sum(xi Fby - yi Fbx)/Iz
  alpha_i = d_i - atan((Vy + xi r)/(Vx - yi r))
  Fy_k = C alpha (instantaneous tyre, relaxation length 0), or with relaxation
  length sigma > 0: Fy_k = Fy + min(dt Vx / sigma, 1) (C alpha - Fy)
  (first-order lag tau dFy/dt + Fy = C alpha, tau = sigma / Vx, Euler factor clipped to 1).
  C_k = C (random walk).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.signals import WHEELS, FloatArray

MODEL_ID = 1
STATE_NAMES: tuple[str, ...] = (
    "vx",
    "vy",
    "r",
    *(f"fy_{w}" for w in WHEELS),
    *(f"c_{w}" for w in WHEELS),
)
STATE_UNITS: tuple[str, ...] = ("m/s", "m/s", "rad/s", *("N",) * 4, *("N/rad",) * 4)
INPUT_NAMES: tuple[str, ...] = (*(f"delta_{w}" for w in WHEELS), *(f"fx_{w}" for w in WHEELS))
INPUT_UNITS: tuple[str, ...] = (*("rad",) * 4, *("N",) * 4)
MEASUREMENT_NAMES: tuple[str, ...] = ("vx", "r", *(f"fy_{w}" for w in WHEELS))
MEASUREMENT_NAMES_VELOCITY: tuple[str, ...] = ("vx", "vy", "r", *(f"fy_{w}" for w in WHEELS))
MEASUREMENT_UNITS: dict[str, str] = {
    "vx": "m/s",
    "vy": "m/s",
    "r": "rad/s",
    **{f"fy_{w}": "N" for w in WHEELS},
}
ANGLE_STATES: tuple[int, ...] = ()
STIFFNESS_STATES: tuple[int, ...] = (7, 8, 9, 10)
STIFFNESS_PER_TYRE: float = 1.0
N_STATE = 11
N_INPUT = 8


def wheel_positions(p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Wheel positions (xi, yi) relative to the CoG, m, order FL, FR, RL, RR."""
    lf, lr, ef, er = p[pv.LF], p[pv.LR], p[pv.TRACK_FRONT], p[pv.TRACK_REAR]
    return np.array([lf, lf, -lr, -lr]), np.array([ef / 2, -ef / 2, er / 2, -er / 2])


def process(x: FloatArray, u: FloatArray, p: FloatArray, dt: float) -> FloatArray:
    """Euler step of the process model for one state (n,) or many (N, n) (numpy)."""
    xi, yi = wheel_positions(p)
    m, iz, sigma = p[pv.MASS], p[pv.YAW_INERTIA], p[pv.RELAXATION_LENGTH]
    vx, vy, r = x[..., 0:1], x[..., 1:2], x[..., 2:3]
    fy, c = x[..., 3:7], x[..., 7:11]
    delta, fx = u[0:4], u[4:8]
    fbx = fx * np.cos(delta) - fy * np.sin(delta)
    fby = fx * np.sin(delta) + fy * np.cos(delta)
    alpha = delta - np.arctan((vy + xi * r) / (vx - yi * r))
    target = c * alpha
    if sigma > 0.0:
        gain = np.clip(dt * vx / sigma, 0.0, 1.0)
        fy_next = fy + gain * (target - fy)
    else:
        fy_next = target
    out = np.array(x, dtype=float, copy=True)
    out[..., 0] = x[..., 0] + dt * (x[..., 1] * x[..., 2] + fbx.sum(axis=-1) / m)
    out[..., 1] = x[..., 1] + dt * (-x[..., 0] * x[..., 2] + fby.sum(axis=-1) / m)
    out[..., 2] = x[..., 2] + dt * (xi * fby - yi * fbx).sum(axis=-1) / iz
    out[..., 3:7] = fy_next
    return out


def measure(x: FloatArray, u: FloatArray, p: FloatArray, measure_velocity: bool) -> FloatArray:
    """Measurement model h(x) (numpy): [Vx, (Vy,) r, Fy x4], states read directly."""
    idx = [0, 1, 2, 3, 4, 5, 6] if measure_velocity else [0, 2, 3, 4, 5, 6]
    return np.array(x[..., idx], dtype=float)


def axle_slip_angles(x: FloatArray, u: FloatArray, p: FloatArray) -> FloatArray:
    """Axle slip angles (mean of the two wheels of the front, rear axle) of one state, rad."""
    xi, yi = wheel_positions(p)
    alpha = u[0:4] - np.arctan((x[1] + xi * x[2]) / (x[0] - yi * x[2]))
    return np.array([0.5 * (alpha[0] + alpha[1]), 0.5 * (alpha[2] + alpha[3])])


@numba.njit(cache=True, fastmath=False)
def process_point(x: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """Numba version of ``process`` for one state, written into ``out``."""
    m, iz, lf, lr = p[0], p[1], p[2], p[3]
    hf, hr, sigma = 0.5 * p[4], 0.5 * p[5], p[6]
    vx, vy, r = x[0], x[1], x[2]
    sfx = 0.0
    sfy = 0.0
    mz = 0.0
    gain = 1.0
    if sigma > 0.0:
        gain = min(max(dt * vx / sigma, 0.0), 1.0)
    for i in range(4):
        if i < 2:
            xi = lf
            yi = hf if i == 0 else -hf
        else:
            xi = -lr
            yi = hr if i == 2 else -hr
        d = u[i]
        fy = x[3 + i]
        cd = math.cos(d)
        sd = math.sin(d)
        fbx = u[4 + i] * cd - fy * sd
        fby = u[4 + i] * sd + fy * cd
        sfx += fbx
        sfy += fby
        mz += xi * fby - yi * fbx
        alpha = d - math.atan((vy + xi * r) / (vx - yi * r))
        target = x[7 + i] * alpha
        if sigma > 0.0:
            out[3 + i] = fy + gain * (target - fy)
        else:
            out[3 + i] = target
        out[7 + i] = x[7 + i]
    out[0] = vx + dt * (vy * r + sfx / m)
    out[1] = vy + dt * (-vx * r + sfy / m)
    out[2] = r + dt * mz / iz


@numba.njit(cache=True, fastmath=False)
def process_points(X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """``process_point`` for every row of X (sigma points, (N, 11)) into the rows of ``out``.

    The steer cos/sin and the wheel positions are the same for every point, so they
    are computed once; the arithmetic per point is that of ``process_point``.
    """
    m, iz, lf, lr = p[0], p[1], p[2], p[3]
    hf, hr, sigma = 0.5 * p[4], 0.5 * p[5], p[6]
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
            target = x[7 + i] * alpha
            if relax:
                o[3 + i] = fy + gain * (target - fy)
            else:
                o[3 + i] = target
            o[7 + i] = x[7 + i]
        o[0] = vx + dt * (vy * r + sfx / m)
        o[1] = vy + dt * (-vx * r + sfy / m)
        o[2] = r + dt * mz / iz


@numba.njit(cache=True, fastmath=False)
def measure_point(
    x: FloatArray, u: FloatArray, p: FloatArray, measure_velocity: bool, out: FloatArray
) -> None:
    """Numba version of ``measure`` for one state, written into ``out``."""
    out[0] = x[0]
    k = 1
    if measure_velocity:
        out[1] = x[1]
        k = 2
    out[k] = x[2]
    for i in range(4):
        out[k + 1 + i] = x[3 + i]


@numba.njit(cache=True, fastmath=False)
def measurement_states(measure_velocity: bool, out: FloatArray) -> bool:
    """State index (as float) of each row of ``measure``, into ``out``; returns True.

    h(x) = x[out]: the measurement picks state entries, so it is linear in the state
    (the UKF update may then use the prior covariance directly, see ``numba_ukf``).
    """
    out[0] = 0.0
    k = 1
    if measure_velocity:
        out[1] = 1.0
        k = 2
    for i in range(5):
        out[k + i] = 2.0 + i
    return True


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
    """Input u = [steer, Fx] and measurement z (NaN where missing) of one step (numba)."""
    for i in range(4):
        u[i] = steer[i]
        u[4 + i] = fx[i]
    z[0] = speed
    k = 1
    if measure_velocity:
        z[1] = sensor_vy
        k = 2
    z[k] = yaw_rate
    for i in range(4):
        z[k + 1 + i] = fy[i]


@numba.njit(cache=True, fastmath=False)
def slip_point(x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray) -> None:
    """Numba version of ``axle_slip_angles``, written into ``out`` (2,), rad.

    libm atan here, numpy's (possibly SIMD) arctan there: equal to ~1 ulp.
    """
    lf, lr = p[2], p[3]
    hf, hr = p[4] / 2, p[5] / 2
    vx, vy, r = x[0], x[1], x[2]
    a0 = u[0] - math.atan((vy + lf * r) / (vx - hf * r))
    a1 = u[1] - math.atan((vy + lf * r) / (vx + hf * r))
    a2 = u[2] - math.atan((vy - lr * r) / (vx - hr * r))
    a3 = u[3] - math.atan((vy - lr * r) / (vx + hr * r))
    out[0] = 0.5 * (a0 + a1)
    out[1] = 0.5 * (a2 + a3)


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
        x[2] = yaw_rate
    if math.isfinite(speed):
        x[0] = speed
    x[1] = 0.0
    for i in range(4):
        if math.isfinite(fy[i]):
            x[3 + i] = fy[i]


@numba.njit(cache=True, fastmath=False)
def pack_estimate(
    x: FloatArray, P: FloatArray, speed: float, velocity: FloatArray, vcov: FloatArray
) -> tuple[float, float]:
    """Velocity (Vx, Vy, r), its 3x3 covariance and (sideslip, variance) of the posterior."""
    vx, vy = x[0], x[1]
    for i in range(3):
        velocity[i] = x[i]
        for k in range(3):
            vcov[i, k] = P[i, k]
    den = vx * vx + vy * vy
    g0 = 0.0
    g1 = 0.0
    if den > 0.0:
        g0 = -vy / den
        g1 = vx / den
    t0 = g0 * P[0, 0] + g1 * P[1, 0]
    t1 = g0 * P[0, 1] + g1 * P[1, 1]
    return math.atan2(vy, vx), t0 * g0 + t1 * g1
