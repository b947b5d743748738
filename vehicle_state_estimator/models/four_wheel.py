"""Four-wheel (two-track) model of SPEC.md: state, input, measurements, f and h.

Body frame REP-103 (x forward, y left, z up), SI units, angles in rad. Wheel order
FL, FR, RL, RR at (lf, +Ef/2), (lf, -Ef/2), (-lr, +Er/2), (-lr, -Er/2).

- state x = [Vx, Vy, r, FyFL, FyFR, FyRL, FyRR, CFL, CFR, CRL, CRR]: CoG velocity
  (m/s), yaw rate (rad/s), tyre lateral forces in the wheel frame (N), tyre
  cornering stiffness (N/rad).
- input u = [dFL, dFR, dRL, dRR, FxFL, FxFR, FxRL, FxRR]: steer (rad), Fx wheel frame (N).
- measurements z = [Vx, r, Fy x4] or, with ``measure_velocity``, [Vx, Vy, r, Fy x4]
  (Vx the odometer speed, Vy the velocity sensor's): h(x) picks state entries.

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
Initialisation: Vx from the speed, Vy = 0, r from the yaw rate, Fy from the
measured forces (each where finite).
"""

from __future__ import annotations

import math

import numba

from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import (
    SIG_FX,
    SIG_FY,
    SIG_SENSOR_VY,
    SIG_SPEED,
    SIG_STEER,
    SIG_YAW_RATE,
    ModelSpec,
)
from vehicle_state_estimator.signals import WHEELS, FloatArray

# state indices (FY + i, C + i for wheel i of WHEELS)
VX = 0
VY = 1
R = 2
FY = 3
C = 7
MU = 11
"""State index of the road friction of the ``four_wheel_friction`` state (one past the C states)."""
# input indices (DELTA + i, FX + i)
DELTA = 0
FX = 4
FZ = 8
"""Input index of the first wheel load, N (the load-aware variant ``four_wheel_load`` only)."""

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
MEASURED_STATES: tuple[int, ...] = (VX, R, *(FY + i for i in range(4)))
"""State of each measurement row (h(x) = x[MEASURED_STATES])."""
MEASURED_STATES_VELOCITY: tuple[int, ...] = (VX, VY, R, *(FY + i for i in range(4)))
MEASURED_SIGNALS: tuple[int, ...] = (SIG_SPEED, SIG_YAW_RATE, *(SIG_FY + i for i in range(4)))
"""Packed signal (``models.base.SIG_*``) of each measurement row: z = sig[MEASURED_SIGNALS]."""
MEASURED_SIGNALS_VELOCITY: tuple[int, ...] = (
    SIG_SPEED,
    SIG_SENSOR_VY,
    SIG_YAW_RATE,
    *(SIG_FY + i for i in range(4)),
)
MEASUREMENT_UNITS: dict[str, str] = {
    "vx": "m/s",
    "vy": "m/s",
    "r": "rad/s",
    **{f"fy_{w}": "N" for w in WHEELS},
}


@numba.njit(cache=True, fastmath=False, inline="always")
def wheel_positions(p: FloatArray) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Wheel positions (x of FL FR RL RR, y of FL FR RL RR) relative to the CoG, m."""
    lf, lr = p[pv.LF], p[pv.LR]
    hf, hr = 0.5 * p[pv.TRACK_FRONT], 0.5 * p[pv.TRACK_REAR]
    return (lf, lf, -lr, -lr), (hf, -hf, hr, -hr)


@numba.njit(cache=True, fastmath=False, inline="always")
def wheel_slip(delta: float, vx: float, vy: float, r: float, xi: float, yi: float) -> float:
    """Slip angle of the wheel at (xi, yi), rad: delta - atan((Vy + xi r) / (Vx - yi r))."""
    return delta - math.atan((vy + xi * r) / (vx - yi * r))


@numba.njit(cache=True, fastmath=False)
def process_points(X: FloatArray, u: FloatArray, p: FloatArray, dt: float, out: FloatArray) -> None:
    """F for every row of X (sigma points, (N, 11)) into the rows of ``out``.

    Tyre target C alpha, or, when u carries the wheel loads u[FZ + i] (the
    ``four_wheel_load`` input layout), the force-peak tyre of ``load_tyre`` with
    state C read as the coefficient c. When X has a 12th column (the
    ``four_wheel_friction`` state), it is the road friction mu: each row's tyre uses
    its own mu (``load_tyre.friction_clipped``) and mu_k = mu; otherwise mu is
    ``vehicle.tyre_friction``. The steer cos/sin and the wheel positions are the
    same for every point, so they are computed once.
    """
    load = u.shape[0] > FZ
    friction_state = X.shape[1] > MU
    m, iz, sigma = p[pv.MASS], p[pv.YAW_INERTIA], p[pv.RELAXATION_LENGTH]
    mu, cs = p[pv.TYRE_FRICTION], p[pv.TYRE_SHAPE]
    xs, ys = wheel_positions(p)
    d = (u[DELTA], u[DELTA + 1], u[DELTA + 2], u[DELTA + 3])
    cd = (math.cos(d[0]), math.cos(d[1]), math.cos(d[2]), math.cos(d[3]))
    sd = (math.sin(d[0]), math.sin(d[1]), math.sin(d[2]), math.sin(d[3]))
    # The slip angles depend on (Vx, Vy, r) only: the rows with those of row 0 (the
    # sigma points that move only force or stiffness states) reuse row 0's.
    vx0, vy0, r0 = X[0, VX], X[0, VY], X[0, R]
    alpha0 = (
        wheel_slip(d[0], vx0, vy0, r0, xs[0], ys[0]),
        wheel_slip(d[1], vx0, vy0, r0, xs[1], ys[1]),
        wheel_slip(d[2], vx0, vy0, r0, xs[2], ys[2]),
        wheel_slip(d[3], vx0, vy0, r0, xs[3], ys[3]),
    )
    relax = sigma > 0.0
    for k in range(X.shape[0]):
        vx, vy, r = X[k, VX], X[k, VY], X[k, R]
        kinematic_as_row0 = vx == vx0 and vy == vy0 and r == r0
        sfx = 0.0
        sfy = 0.0
        mz = 0.0
        gain = 1.0
        if relax:
            gain = min(max(dt * vx / sigma, 0.0), 1.0)
        if friction_state:
            mu = lt.friction_clipped(X[k, MU])
            out[k, MU] = X[k, MU]
        for i in range(4):
            xi = xs[i]
            yi = ys[i]
            fy = X[k, FY + i]
            fxi = u[FX + i]
            fbx = fxi * cd[i] - fy * sd[i]
            fby = fxi * sd[i] + fy * cd[i]
            sfx += fbx
            sfy += fby
            mz += xi * fby - yi * fbx
            if kinematic_as_row0:
                alpha = alpha0[i]
            else:
                alpha = wheel_slip(d[i], vx, vy, r, xi, yi)
            if load:
                target = lt.force(alpha, u[FZ + i], X[k, C + i], mu, cs)
            else:
                target = X[k, C + i] * alpha
            if relax:
                out[k, FY + i] = fy + gain * (target - fy)
            else:
                out[k, FY + i] = target
            out[k, C + i] = X[k, C + i]
        out[k, VX] = vx + dt * (vy * r + sfx / m)
        out[k, VY] = vy + dt * (-vx * r + sfy / m)
        out[k, R] = r + dt * mz / iz


@numba.njit(cache=True, fastmath=False, inline="always")
def _select(
    v: FloatArray,
    measure_velocity: bool,
    rows: tuple[int, ...],
    rows_velocity: tuple[int, ...],
    out: FloatArray,
) -> None:
    """out[r] = v[rows[r]] for every row r of the variant (``rows_velocity`` with velocity)."""
    if measure_velocity:
        for r in range(len(rows_velocity)):
            out[r] = v[rows_velocity[r]]
    else:
        for r in range(len(rows)):
            out[r] = v[rows[r]]


@numba.njit(cache=True, fastmath=False)
def measure_point(
    x: FloatArray, u: FloatArray, p: FloatArray, measure_velocity: bool, out: FloatArray
) -> None:
    """H of one state into ``out``: [Vx, (Vy,) r, Fy x4] (the ``MEASURED_STATES`` entries)."""
    _select(x, measure_velocity, MEASURED_STATES, MEASURED_STATES_VELOCITY, out)


@numba.njit(cache=True, fastmath=False)
def step_inputs(sig: FloatArray, measure_velocity: bool, u: FloatArray, z: FloatArray) -> None:
    """Input u = [steer, Fx] and measurement z (NaN where missing) from the packed signals."""
    for i in range(4):
        u[DELTA + i] = sig[SIG_STEER + i]
        u[FX + i] = sig[SIG_FX + i]
    _select(sig, measure_velocity, MEASURED_SIGNALS, MEASURED_SIGNALS_VELOCITY, z)


@numba.njit(cache=True, fastmath=False)
def slip_point(x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray) -> None:
    """Axle slip angles (mean of the two wheels of the front, rear axle) into ``out``, rad."""
    xs, ys = wheel_positions(p)
    vx, vy, r = x[VX], x[VY], x[R]
    a0 = wheel_slip(u[DELTA], vx, vy, r, xs[0], ys[0])
    a1 = wheel_slip(u[DELTA + 1], vx, vy, r, xs[1], ys[1])
    a2 = wheel_slip(u[DELTA + 2], vx, vy, r, xs[2], ys[2])
    a3 = wheel_slip(u[DELTA + 3], vx, vy, r, xs[3], ys[3])
    out[0] = 0.5 * (a0 + a1)
    out[1] = 0.5 * (a2 + a3)


@numba.njit(cache=True, fastmath=False)
def init_point(x: FloatArray, sig: FloatArray, measure_velocity: bool) -> None:
    """Overwrite Vx, Vy (= 0), r and the Fy states of the initial state (where finite)."""
    yaw_rate, speed = sig[SIG_YAW_RATE], sig[SIG_SPEED]
    if math.isfinite(yaw_rate):
        x[R] = yaw_rate
    if math.isfinite(speed):
        x[VX] = speed
    x[VY] = 0.0
    for i in range(4):
        fy = sig[SIG_FY + i]
        if math.isfinite(fy):
            x[FY + i] = fy


@numba.njit(cache=True, fastmath=False)
def pack_estimate(
    x: FloatArray, P: FloatArray, speed: float, velocity: FloatArray, vcov: FloatArray
) -> tuple[float, float]:
    """Velocity (Vx, Vy, r), its 3x3 covariance and (sideslip, variance) of the posterior.

    beta = atan2(Vy, Vx), variance g P[:2, :2] g^T with g = (-Vy, Vx) / (Vx^2 + Vy^2).
    """
    vx, vy = x[VX], x[VY]
    for i in range(3):
        velocity[i] = x[VX + i]
        for k in range(3):
            vcov[i, k] = P[VX + i, VX + k]
    den = vx * vx + vy * vy
    g0 = 0.0
    g1 = 0.0
    if den > 0.0:
        g0 = -vy / den
        g1 = vx / den
    t0 = g0 * P[VX, VX] + g1 * P[VY, VX]
    t1 = g0 * P[VX, VY] + g1 * P[VY, VY]
    return math.atan2(vy, vx), t0 * g0 + t1 * g1


def _measurement_noise(measure_velocity: bool) -> tuple[float, ...]:
    force = (pv.FORCE_MEASUREMENT_VARIANCE,) * 4
    if measure_velocity:
        return (1e-3, pv.VY_MEASUREMENT_VARIANCE, 1e-3, *force)
    return (1e-3, 1e-3, *force)


@numba.njit(cache=True, fastmath=False)
def stiffness_point(
    x: FloatArray, u: FloatArray, p: FloatArray, out: FloatArray, scale: FloatArray
) -> None:
    """Published stiffness per tyre = the C states, N/rad (d out / d state = 1)."""
    for i in range(4):
        out[i] = x[C + i]
        scale[i] = 1.0


MODEL = ModelSpec.of_module(
    globals(),
    name="four_wheel",
    angle_states=(),
    angle_measurements_velocity=(),
    stiffness_states=tuple(C + i for i in range(4)),
    stiffness_keys=WHEELS,
    axle_of_stiffness=(0, 0, 1, 1),
    stiffness_per_tyre=1.0,
    speed_state=VX,
    measured_states_base=MEASURED_STATES,
    measured_states_velocity=MEASURED_STATES_VELOCITY,
    default_process_noise=(5.55e-5, 1e-13, 1.53e-5, *[1e-4] * 4, *[8.53e4] * 4),
    default_measurement_noise=_measurement_noise,
    default_initial_state=(20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *[pv.DEFAULT_TYRE_STIFFNESS] * 4),
    # Vx 1 m/s (overwritten by the first speed), Vy 0.5 m/s, r 0.1 rad/s, Fy 500 N,
    # tyre stiffness 3e4 N/rad (50 % of the 6e4 guess)
    default_initial_covariance=(1.0, 0.5**2, 0.1**2, *[500.0**2] * 4, *[3.0e4**2] * 4),
)
