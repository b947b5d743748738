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
``spec``.

The noise is drawn from ``numpy.random.default_rng(seed)`` in a fixed order, so
the same seed and run give identical measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vehicle_state_estimator.simulation.plant import GRAVITY
from vehicle_state_estimator.simulation.runner import SimulationResult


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


NOISE_PRESETS: dict[str, NoiseModel] = {
    "spec": NoiseModel(),
    "force10x_bias": NoiseModel(force=10.0 * math.sqrt(6.3458e3), fy_bias=(300.0, 0.0, 0.0, 0.0)),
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


def measure(result: SimulationResult, seed: int, noise: NoiseModel | None = None) -> SensorData:
    """Return the noisy sensor signals of ``result`` with noise drawn from ``seed``."""
    noise = noise or NoiseModel()
    rng = np.random.default_rng(seed)
    n = result.t.size
    gyro_true = np.stack([result.roll_rate, result.pitch_rate, result.yaw_rate], axis=1)
    return SensorData(
        angular_velocity=gyro_true + rng.normal(0.0, noise.gyro, (n, 3)),
        linear_acceleration=specific_force(result) + rng.normal(0.0, noise.accelerometer, (n, 3)),
        odometer_vx=result.odometer_vx + rng.normal(0.0, noise.odometer_vx, n),
        fx=result.fx + rng.normal(0.0, noise.force, (n, 4)),
        fy=result.fy + rng.normal(0.0, noise.force, (n, 4)) + np.asarray(noise.fy_bias),
        fz=result.fz + rng.normal(0.0, noise.force, (n, 4)),
        steer=result.steer + rng.normal(0.0, noise.steer, (n, 4)),
        velocity=np.stack([result.vx, result.vy], axis=1)
        + rng.normal(0.0, noise.velocity_sensor, (n, 2)),
        noise=noise,
    )
