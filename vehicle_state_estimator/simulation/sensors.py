"""Sensor models: the truth plus seeded white Gaussian noise, REP-103, SI.

Standard deviations (the SPEC's R where it has one, documented choices otherwise):

============================  ==============================  =========================
signal                        sigma                           source
============================  ==============================  =========================
gyro x/y/z (roll/pitch/yaw)   sqrt(1e-3) = 0.0316 rad/s       SPEC R (yaw rate)
odometer Vx                   sqrt(1e-3) = 0.0316 m/s         SPEC R (four-wheel Vx)
wheel force Fx, Fy, Fz        sqrt(6.3458e3) = 79.66 N        SPEC R (tyre forces)
velocity sensor Vx, Vy        0.02 m/s                        choice (optical / INS)
steer angles                  1e-4 rad                        choice (angle encoder)
accelerometer x/y/z           0.05 m/s^2                      choice (automotive MEMS)
============================  ==============================  =========================

What each sensor measures:

- gyro: body rates of the sprung mass (roll rate, pitch rate, yaw rate);
- accelerometer: specific force at the CoG in the sprung-body frame, gravity
  included (REP-145: +9.81 m/s^2 on z at rest), so body roll tilts gravity into y:
  ``f = R(roll, pitch)^T (ax, ay, g)`` with (ax, ay) the road-plane acceleration;
- odometer: ``R_w/4*((w_FL + w_FR) cos(delta) + w_RL + w_RR)`` from the wheel spins
  (so it includes tyre slip), as ``/vehicle/twist``;
- wheel forces: the tyre forces in the wheel frame (load-sensing bearings);
- velocity sensor: true Vx, Vy at the sprung-mass CoG.

Presets (``NOISE_PRESETS``, ``vse-simulate --noise``): ``spec`` = the table above;
``force10x_bias`` = wheel-force noise 10x the SPEC sigma (796.6 N on Fx, Fy, Fz)
and a constant +300 N on the front-left Fy (a mis-calibrated bearing), the rest as
``spec``; ``fy_bias`` = ``spec`` with that +300 N alone; ``derived`` = a car without
load-sensing bearings whose published wheel forces are computed from the noisy IMU
(``derived_forces``): accelerometer 0.5 m/s^2 with a +0.1 m/s^2 offset on y, the rest
as ``spec``. Any of them can carry the zero errors of a real car's sensors on top
(``steer_offset`` on the front road-wheel angles, ``yaw_rate_offset`` on the gyro;
``vse-simulate --steer-offset-deg --yaw-rate-offset-deg-s``); a derived-force logger
then works from the offset signals.

Derived forces (``NoiseModel.forces == "derived"``, ``derived_forces``), what a
logger without bearings publishes. Inputs are the *published* signals of the same
run: the accelerometer's road-plane reading ``a_m = (ax, ay) + n_a + b_a`` (the
plant's ``sum(F_body)/m``, white noise ``n_a`` of sigma ``accelerometer`` and the
offset ``accelerometer_offset``, m/s^2; the published IMU carries the same noise and
offset on top of its gravity terms), the gyro's yaw rate ``r_m`` (rad/s) and the
measured front road-wheel angle ``delta`` (mean of FL and FR, rad). ``ax``, ``ay``
and ``r_m`` pass one causal 2nd-order Butterworth low-pass of ``derived_cutoff_hz``
(10 Hz; group delay ~ sqrt(2)/(2 pi fc) = 22 ms), started at rest on the first
sample; ``dr/dt`` is the backward difference of the low-passed yaw rate times the
sample rate, rad/s^2. With m, Iz, lf, lr, L = lf + lr (the estimator's vehicle block,
``vehicles.estimator_parameters``), h = ``h_cg`` (the run's: ``cog_height`` moves it
with the sprung mass) and the tracks Tf, Tr of the commonroad set (m, kg, kg m^2):

- axle lateral forces (wheel frame, N) from the single-track balance
  ``Fyf cos(delta) + Fyr = m ay``, ``lf Fyf cos(delta) - lr Fyr = Iz dr/dt``:
  ``Fyf = (lr m ay + Iz dr/dt) / (L cos(delta))``, ``Fyr = (lf m ay - Iz dr/dt) / L``;
- wheel loads (N), static + load transfer from the same accelerations (a log without
  bearings has no measured Fz): axle ``Fzf = m (g lr - h ax) / L``,
  ``Fzr = m (g lf + h ax) / L``; lateral transfer shared in proportion to the static
  axle loads, ``dFzf = m ay h (lr/L) / Tf``, ``dFzr = m ay h (lf/L) / Tr``; left
  ``Fz/2 - dFz``, right ``Fz/2 + dFz`` (REP-103: ay > 0 in a left turn loads the
  right wheels). ``sum Fz = m g`` exactly;
- each axle's Fy split left/right in proportion to those loads, ``Fy_FL = Fyf
  Fz_FL / Fzf`` etc.;
- Fx (wheel frame, N): the drive/brake force ``X`` of ``Fxf cos(delta) - Fyf
  sin(delta) + Fxr = m ax`` shared by the commonroad torque split (front share
  ``T_se`` when ``X >= 0``, ``T_sb`` when braking), half per wheel:
  ``X = (m ax + Fyf sin(delta)) / (s cos(delta) + 1 - s)``.

What they leave out (the model error of such a log): the Fx yaw moment of left/right
differences, the roll of the sprung mass (its own lateral acceleration and load
transfer distribution), camber thrust, the per-wheel slip; on top the filter lag and
the low-passed (coloured, not white) noise: at 1 kHz the gyro's 0.0316 rad/s gives
dr/dt noise of ~0.29 rad/s^2, ~190 N per axle on the Ford, correlated over ~20 ms;
the per-wheel Fy error of a Ford circle is 70-135 N RMS with 40-90 N means.
The bearing-force noise draws are made and discarded, so every other signal of a
``derived`` run equals the same seed's ``spec`` run (up to the accelerometer scale).

The noise is drawn from ``numpy.random.default_rng(seed)`` in a fixed order, so
the same seed and run give identical measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, lfilter, lfilter_zi

from vehicle_state_estimator.simulation.plant import GRAVITY
from vehicle_state_estimator.simulation.runner import SimulationResult
from vehicle_state_estimator.simulation.vehicles import estimator_parameters, plant_parameters

FORCE_SOURCES: tuple[str, ...] = ("bearings", "derived")
"""``NoiseModel.forces``: measured by the bearings (truth + noise) or derived from the IMU."""


@dataclass(frozen=True)
class NoiseModel:
    """Noise standard deviations (see module docstring), SI units."""

    gyro: float = math.sqrt(1.0e-3)
    odometer_vx: float = math.sqrt(1.0e-3)
    force: float = math.sqrt(6.3458e3)
    velocity_sensor: float = 0.02
    steer: float = 1.0e-4
    accelerometer: float = 0.05
    fy_bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """Constant offset added to each wheel's Fy (FL FR RL RR), N."""
    forces: str = "bearings"
    """Where the wheel forces come from: one of ``FORCE_SOURCES`` (module docstring)."""
    accelerometer_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant offset of the accelerometer x, y, z, m/s^2."""
    derived_cutoff_hz: float = 10.0
    """Low-pass cutoff of the derived forces' accelerations and yaw rate, Hz."""
    steer_offset: float = 0.0
    """Zero error of the front road-wheel angles (a steering sensor's), rad: added to FL, FR."""
    yaw_rate_offset: float = 0.0
    """Bias of the gyro's yaw rate, rad/s."""

    @property
    def force_delay(self) -> float:
        """How late the published wheel forces are, s (the ``wheel_force_delay`` they need).

        0 for bearing forces; for derived ones the group delay of their 2nd-order
        Butterworth, sqrt(2) / (2 pi fc): 22.5 ms at 10 Hz.
        """
        if self.forces != "derived":
            return 0.0
        return math.sqrt(2.0) / (2.0 * math.pi * self.derived_cutoff_hz)


NOISE_PRESETS: dict[str, NoiseModel] = {
    "spec": NoiseModel(),
    "force10x_bias": NoiseModel(force=10.0 * math.sqrt(6.3458e3), fy_bias=(300.0, 0.0, 0.0, 0.0)),
    "fy_bias": NoiseModel(fy_bias=(300.0, 0.0, 0.0, 0.0)),
    "derived": NoiseModel(
        forces="derived", accelerometer=0.5, accelerometer_offset=(0.0, 0.1, 0.0)
    ),
}
"""Named noise models (see the module docstring)."""


@dataclass(frozen=True)
class SensorData:
    """Noisy measurements at every sample, REP-103, SI; per-wheel arrays (N, 4).

    Attributes:
        angular_velocity: (N, 3) gyro, rad/s.
        linear_acceleration: (N, 3) specific force, m/s^2.
        odometer_vx: (N,) m/s.
        fx, fy, fz: (N, 4) wheel-frame forces, N.
        steer: (N, 4) road-wheel angles, rad.
        velocity: (N, 2) velocity sensor Vx, Vy, m/s.
        noise: the model used.
    """

    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    odometer_vx: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    steer: np.ndarray
    velocity: np.ndarray
    noise: NoiseModel


def specific_force(result: SimulationResult) -> np.ndarray:
    """True accelerometer reading (N, 3): ``R^T (ax, ay, g)``, R = Rx(roll) Ry(pitch)."""
    cr, sr = np.cos(result.roll), np.sin(result.roll)
    cp, sp = np.cos(result.pitch), np.sin(result.pitch)
    a = np.stack([result.ax, result.ay, np.full_like(result.ax, GRAVITY)], axis=1)
    # Ry(pitch)^T then Rx(roll)^T applied to a (world-yaw-frame vector -> body frame).
    ax1 = cp * a[:, 0] - sp * a[:, 2]
    az1 = sp * a[:, 0] + cp * a[:, 2]
    ay1 = a[:, 1]
    fy = cr * ay1 + sr * az1
    fz = -sr * ay1 + cr * az1
    return np.stack([ax1, fy, fz], axis=1)


def low_pass(x: np.ndarray, cutoff_hz: float, rate_hz: float) -> np.ndarray:
    """Causal 2nd-order Butterworth low-pass of ``x`` (along axis 0), started at rest on x[0].

    Raises:
        ValueError: the cutoff is not below the Nyquist frequency.
    """
    if not 0.0 < cutoff_hz < 0.5 * rate_hz:
        raise ValueError(f"cutoff {cutoff_hz} Hz must be in (0, {0.5 * rate_hz}) Hz")
    b, a = butter(2, cutoff_hz / (0.5 * rate_hz))
    zi = lfilter_zi(b, a)
    return lfilter(b, a, x, zi=zi * x[0])[0]


def derived_forces(
    result: SimulationResult,
    accel: np.ndarray,
    yaw_rate: np.ndarray,
    steer: np.ndarray,
    cutoff_hz: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wheel forces (Fx, Fy, Fz), each (N, 4) in N, derived from measured signals.

    Args:
        result: the run (only its vehicle and sample rate are read here).
        accel: (N, 2) measured road-plane accelerations ax, ay, m/s^2.
        yaw_rate: (N,) measured yaw rate, rad/s.
        steer: (N, 4) measured road-wheel angles, rad (FL and FR are used).
        cutoff_hz: low-pass cutoff, Hz.

    Equations: see the module docstring.
    """
    cfg = result.config
    v = estimator_parameters(cfg.vehicle)
    p = plant_parameters(cfg.vehicle, cog_height=cfg.cog_height)
    m, iz, lf, lr = v.mass, v.yaw_inertia, v.lf, v.lr
    wheelbase = lf + lr
    h = float(p.h_cg)
    ax = low_pass(accel[:, 0], cutoff_hz, cfg.rate_hz)
    ay = low_pass(accel[:, 1], cutoff_hz, cfg.rate_hz)
    r = low_pass(yaw_rate, cutoff_hz, cfg.rate_hz)
    rdot = np.diff(r, prepend=r[0]) * cfg.rate_hz
    delta = 0.5 * (steer[:, 0] + steer[:, 1])
    cos_d, sin_d = np.cos(delta), np.sin(delta)
    fyf = (lr * m * ay + iz * rdot) / (wheelbase * cos_d)
    fyr = (lf * m * ay - iz * rdot) / wheelbase
    fzf = m * (GRAVITY * lr - h * ax) / wheelbase
    fzr = m * (GRAVITY * lf + h * ax) / wheelbase
    dfzf = m * ay * h * (lr / wheelbase) / v.track_front
    dfzr = m * ay * h * (lf / wheelbase) / v.track_rear
    fz = np.stack([0.5 * fzf - dfzf, 0.5 * fzf + dfzf, 0.5 * fzr - dfzr, 0.5 * fzr + dfzr], axis=1)
    fy = np.stack(
        [fyf * fz[:, 0] / fzf, fyf * fz[:, 1] / fzf, fyr * fz[:, 2] / fzr, fyr * fz[:, 3] / fzr],
        axis=1,
    )
    drive = m * ax + fyf * sin_d
    share = np.where(drive >= 0.0, float(p.T_se), float(p.T_sb))
    x_total = drive / (share * cos_d + 1.0 - share)
    fx = np.stack([0.5 * share * x_total] * 2 + [0.5 * (1.0 - share) * x_total] * 2, axis=1)
    return fx, fy, fz


def measure(result: SimulationResult, seed: int, noise: NoiseModel | None = None) -> SensorData:
    """Return the noisy sensor signals of ``result`` with noise drawn from ``seed``.

    Raises:
        ValueError: unknown ``noise.forces``, or a derived-force cutoff at or above
            the Nyquist frequency.
    """
    noise = noise or NoiseModel()
    if noise.forces not in FORCE_SOURCES:
        raise ValueError(f"unknown force source {noise.forces!r}; choose from {FORCE_SOURCES}")
    rng = np.random.default_rng(seed)
    n = result.t.size
    gyro_true = np.stack([result.roll_rate, result.pitch_rate, result.yaw_rate], axis=1)
    gyro = gyro_true + rng.normal(0.0, noise.gyro, (n, 3))
    gyro[:, 2] += noise.yaw_rate_offset
    accel_error = rng.normal(0.0, noise.accelerometer, (n, 3)) + np.asarray(
        noise.accelerometer_offset
    )
    odometer_vx = result.odometer_vx + rng.normal(0.0, noise.odometer_vx, n)
    fx = result.fx + rng.normal(0.0, noise.force, (n, 4))
    fy = result.fy + rng.normal(0.0, noise.force, (n, 4)) + np.asarray(noise.fy_bias)
    fz = result.fz + rng.normal(0.0, noise.force, (n, 4))
    steer = result.steer + rng.normal(0.0, noise.steer, (n, 4))
    steer[:, :2] += noise.steer_offset
    velocity = np.stack([result.vx, result.vy], axis=1) + rng.normal(
        0.0, noise.velocity_sensor, (n, 2)
    )
    if noise.forces == "derived":
        road_accel = np.stack([result.ax, result.ay], axis=1) + accel_error[:, :2]
        fx, fy, fz = derived_forces(result, road_accel, gyro[:, 2], steer, noise.derived_cutoff_hz)
    return SensorData(
        angular_velocity=gyro,
        linear_acceleration=specific_force(result) + accel_error,
        odometer_vx=odometer_vx,
        fx=fx,
        fy=fy,
        fz=fz,
        steer=steer,
        velocity=velocity,
        noise=noise,
    )
