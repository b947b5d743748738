"""Model-generated test data: drive a model with a steer profile, add SPEC-level noise.

The truth is the model's own Euler process (``process``) with constant
cornering stiffness, so a filter of the same model must be able to recover it;
used by the tests and the benchmark (identical inputs for every backend).
Measurements get white noise of the given standard deviations. Signals are
produced per wheel (``VehicleSignals``): for the bicycle truth, steer is equal
on both wheels of an axle and axle Fx/Fy are split half/half, each wheel
receiving noise of sigma/sqrt(2) so the axle sum has the stated sigma.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.models.parameters import SPEED, parameter_vector
from vehicle_state_estimator.settings import VehicleParameters
from vehicle_state_estimator.signals import FloatArray, VehicleSignals


@dataclass(frozen=True)
class Manoeuvre:
    """Generated run: signals per step and the true state after each step.

    Attributes:
        signals: one VehicleSignals per step.
        truth: (steps, n) true state after each step.
        true_sideslip: (steps,) true beta, rad.
    """

    signals: list[VehicleSignals]
    truth: FloatArray
    true_sideslip: FloatArray


def sine_steer(amplitude: float, frequency: float, start: float = 0.5) -> Callable[[float], float]:
    """Front road-wheel steer delta(t) = A sin(2 pi f (t - start)) after ``start`` s, rad."""

    def delta(t: float) -> float:
        return amplitude * np.sin(2 * np.pi * frequency * (t - start)) if t >= start else 0.0

    return delta


def ramp_hold_steer(
    amplitude: float, ramp: float = 1.0, start: float = 0.5
) -> Callable[[float], float]:
    """Steady-state cornering: steer ramps to ``amplitude`` (rad) over ``ramp`` s and holds."""

    def delta(t: float) -> float:
        return amplitude * float(np.clip((t - start) / ramp, 0.0, 1.0))

    return delta


def generate(
    model: str,
    steps: int,
    steer: Callable[[float], float],
    stiffness: tuple[float, ...],
    *,
    speed: float = 80.0 / 3.6,
    dt: float = 1e-3,
    vehicle: VehicleParameters | None = None,
    noise: dict[str, float] | None = None,
    seed: int = 0,
) -> Manoeuvre:
    """Simulate ``steps`` Euler steps of ``model`` with constant ``stiffness``.

    Args:
        model: "bicycle" (stiffness per axle) or "four_wheel" (per tyre, FL FR RL RR).
        steps: number of steps.
        steer: front steer profile delta(t), rad (rear steer 0; Fx 0).
        stiffness: true cornering stiffness, N/rad.
        speed: Vx, m/s (bicycle: constant parameter; four-wheel: initial state).
        dt: step, s.
        vehicle: vehicle parameters (defaults: SPEC sedan).
        noise: standard deviations: "r" (rad/s), "fy" (N, per axle for the
            bicycle, per wheel for four-wheel), "speed" (m/s), "vy" (m/s),
            "beta" (rad, as an equivalent sensor_vy noise). Default SPEC R.
        seed: random seed.
    """
    spec = get_model(model)
    veh = vehicle or VehicleParameters()
    sd = {
        "r": np.sqrt(1e-3),
        "fy": np.sqrt(6.3458e3),
        "speed": np.sqrt(1e-3),
        "vy": 0.02,
        "beta": 1.75e-3,
    }
    sd.update(noise or {})
    rng = np.random.default_rng(seed)
    p = parameter_vector(veh, speed)
    if model == "bicycle":
        x = np.array([0.0, 0.0, *stiffness])
    else:
        x = np.array([speed, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *stiffness])
    truth = np.empty((steps, spec.n_state))
    beta = np.empty(steps)
    out: list[VehicleSignals] = []
    for k in range(steps):
        t = (k + 1) * dt
        d = steer(t)
        if model == "bicycle":
            u = np.array([d, 0.0, 0.0, 0.0])
            x = spec.process(x, u, p, dt)
            fy_axle = spec.measure(x, u, p, False)[1:]
            wn = rng.normal(0.0, sd["fy"] / np.sqrt(2.0), 4)
            fy = np.array([fy_axle[0] / 2, fy_axle[0] / 2, fy_axle[1] / 2, fy_axle[1] / 2]) + wn
            vx_true, vy_true, b = speed, speed * np.tan(x[0]), x[0]
            yaw = x[1]
            meas_speed = speed
        else:
            u = np.array([d, d, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            x = spec.process(x, u, p, dt)
            fy = x[3:7] + rng.normal(0.0, sd["fy"], 4)
            vx_true, vy_true = x[0], x[1]
            b = np.arctan2(vy_true, vx_true)
            yaw = x[2]
            meas_speed = vx_true + rng.normal(0.0, sd["speed"])
        p[SPEED] = speed
        truth[k] = x
        beta[k] = b
        out.append(
            VehicleSignals(
                stamp=t,
                dt=dt,
                speed=float(meas_speed),
                yaw_rate=float(yaw + rng.normal(0.0, sd["r"])),
                steer=np.array([d, d, 0.0, 0.0]),
                fx=np.zeros(4),
                fy=fy,
                sensor_vx=float(vx_true),
                sensor_vy=float(
                    vy_true
                    + rng.normal(0.0, sd["vy"] if model != "bicycle" else sd["beta"] * vx_true)
                ),
            )
        )
    return Manoeuvre(out, truth, beta)
