"""Fault policy settings, the whole-set physical check of a configuration, state plausibility.

ROS-free and filter-free: it reads a validated ``Configuration`` and an ``Estimate``.

* ``robustness_settings``: the stream checks and degraded-input policy of the step
  assembler, the expected input rates, the plausibility limits, all
  from the parameters of the "faults" block of the parameter table.
* ``check_configuration``: bounds that physics gives and a per-value range cannot
  express, checked on the whole set (the node refuses a change that fails, the
  replay exits with the reason). With s_i the physical scale of state or measurement
  i (|Vx|, |Vy| <= limits.max_speed; |r| <= limits.max_yaw_rate; |beta| <= pi/2; a
  tyre's |Fy| <= limits.max_force, an axle's twice; a tyre's stiffness <=
  stiffness_max, an axle's twice) and T = nominal_sample_time:

  - process noise per step  Q_ii <= s_i^2 * T / 1 s  (the random walk it drives may
    not cross the whole physical range within one second, one sigma);
  - initial covariance      P0_ii <= s_i^2;
  - measurement noise       (1e-6 s_i)^2 <= R_ii <= s_i^2 (no sensor resolves a
    millionth of its range, none is noisier than its range);
  - sigma-point spread      n + kappa > 0 (the sigma points are x +- alpha
    sqrt(n + kappa) sqrt(P) columns);
  - max_wheel_force_gain    0 (off) or > 1 (a band [1 / g, g] around equal forces).
* ``implausible``: why an estimate must not be published (non-finite, |Vx| beyond
  limits.max_speed, |beta| beyond max_sideslip, a negative variance), or "".
* ``implausible_loads``: why a step's measured wheel loads cannot be the car's (their
  sum outside ``LOAD_SUM_RANGE`` times its weight m g: a logger that fills Fz with 0,
  or loads in other units), or "". The pipeline then gives the models no loads (they
  use the static ones) and flags the step degraded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.signals import Estimate, FloatArray
from vehicle_state_estimator.step_timing import (
    ALL_INPUTS,
    IMU,
    STEERING,
    TWIST,
    VELOCITY_SENSOR,
    WHEEL_INPUTS,
    StreamSettings,
)

RATE_PARAMETER: dict[str, str] = {
    IMU: "expected_rate.imu",
    TWIST: "expected_rate.twist",
    STEERING: "expected_rate.steering",
    VELOCITY_SENSOR: "expected_rate.velocity_sensor",
    **{name: "expected_rate.wheels" for name in WHEEL_INPUTS},
}
"""Input -> parameter of its expected rate, Hz."""

_DEFAULTS: dict[str, Any] = {
    "stamp_tolerance": 0.1,
    "time_jump_confirmations": 3,
    "min_interval_fraction": 0.5,
    "max_steer_rate": 2.0,
    "steer_step_tolerance": 0.02,
    "frozen_input_time": 0.0,
    "max_wheel_force_gain": 0.0,
    "mirrored_input_check": False,
    "input_hold_time": 0.2,
    "rate_tolerance": 0.1,
    "rate_window": 5,
    "max_sideslip": 0.5,
    "hardware_id": "",
    **{name: 1000.0 for name in set(RATE_PARAMETER.values())},
}
"""Used when a configuration lacks a parameter of the faults block (built by hand)."""


GRAVITY = 9.81
"""m/s^2."""
LOAD_SUM_RANGE = (0.3, 3.0)
"""Smallest and largest plausible sum of the four measured wheel loads, in multiples of
the vehicle's weight m g: wheels off the ground, bumps and kerbs, aerodynamic downforce
stay inside; all-zero loads (not measured), kN or lbf do not."""


def implausible_loads(fz: FloatArray, weight: float) -> str:
    """Why wheel loads ``fz`` cannot be those of a car of ``weight`` (N), or "".

    ``fz``: N, FL FR RL RR, NaN = missing; with fewer than two present there is nothing
    to judge, else the sum of the present loads is scaled to four wheels.
    """
    values = fz.tolist()
    low, high = LOAD_SUM_RANGE[0] * weight, LOAD_SUM_RANGE[1] * weight
    total = sum(values)
    if low <= total <= high:  # the common case, every load present (NaN compares False)
        return ""
    present = [v for v in values if v == v]  # not NaN
    if len(present) < 2:
        return ""
    total = sum(present) * 4.0 / len(present)
    if low <= total <= high:
        return ""
    return (
        f"wheel loads implausible (sum {total:.0f} N for a weight of {weight:.0f} N): "
        "static loads used"
    )


def rate_band(expected: float, tolerance: float) -> tuple[float, float]:
    """The rates an input may run at, ``expected * (1 -+ tolerance)``, Hz.

    ``expected``: its ``expected_rate.*``, Hz; ``tolerance``: ``rate_tolerance``. The
    node's diagnostics and ``vse-replay``'s rate note judge a rate by it.
    """
    return expected * (1.0 - tolerance), expected * (1.0 + tolerance)


def speed_is_input(config: Configuration) -> bool:
    """True when the model's Vx is the step's measured speed (it has no Vx state).

    Then a stale speed is held like the steering (the bicycle models); else the speed is
    a measurement whose row is dropped.
    """
    return get_model(config.filter.model).speed_state < 0


@dataclass(frozen=True)
class RobustnessSettings:
    """What the pipeline and the diagnostics need of the faults block.

    Attributes:
        streams: the step assembler's stream checks and degraded-input policy.
        expected_rates: input -> expected rate, Hz.
        rate_tolerance: relative band around the expected rate that is OK.
        rate_window: diagnostics periods a rate is measured over.
        max_sideslip: |beta| beyond which an estimate is absurd, rad.
        max_speed: |Vx|, |Vy| beyond which an estimate is absurd, m/s.
        input_hold_time: longest use of a stale steering / speed value, s.
        hardware_id: hardware_id of the diagnostics ("" = the node's name).
        vehicle_weight: m g of the vehicle block, N (``implausible_loads``).
        max_force_gain: largest left/right gain of an axle's normalised lateral forces
            before its Fy rows are dropped (``wheel_force_check``; 0 = off).
        sign_check: publish nothing while steering, yaw rate or the lateral forces
            disagree in sign with the other two (``sign_check``).
    """

    streams: StreamSettings
    expected_rates: Mapping[str, float]
    rate_tolerance: float
    rate_window: int
    max_sideslip: float
    max_speed: float
    input_hold_time: float
    hardware_id: str
    vehicle_weight: float = math.inf
    max_force_gain: float = 0.0
    sign_check: bool = False


def _value(values: Mapping[str, Any], name: str) -> Any:
    return values.get(name, _DEFAULTS[name])


def robustness_settings(config: Configuration) -> RobustnessSettings:
    """The faults block of ``config`` as typed settings."""
    values = config.values
    rates = {name: float(_value(values, parameter)) for name, parameter in RATE_PARAMETER.items()}
    hold = float(_value(values, "input_hold_time"))
    streams = StreamSettings(
        future_tolerance=float(_value(values, "stamp_tolerance")),
        jump_confirmations=int(_value(values, "time_jump_confirmations")),
        min_interval_fraction=float(_value(values, "min_interval_fraction")),
        nominal_periods=tuple((name, 1.0 / rate) for name, rate in rates.items()),
        hold_inputs=(STEERING, TWIST) if speed_is_input(config) else (STEERING,),
        max_steer_rate=float(_value(values, "max_steer_rate")),
        steer_step_tolerance=float(_value(values, "steer_step_tolerance")),
        frozen_time=float(_value(values, "frozen_input_time")),
    )
    return RobustnessSettings(
        streams=streams,
        expected_rates=rates,
        rate_tolerance=float(_value(values, "rate_tolerance")),
        rate_window=int(_value(values, "rate_window")),
        max_sideslip=float(_value(values, "max_sideslip")),
        max_speed=float(config.limits.max_speed),
        input_hold_time=hold,
        hardware_id=str(_value(values, "hardware_id")),
        vehicle_weight=float(config.filter.vehicle.mass) * GRAVITY,
        max_force_gain=float(_value(values, "max_wheel_force_gain")),
        sign_check=bool(_value(values, "mirrored_input_check")),
    )


def _scale(name: str, config: Configuration) -> float:
    """Physical scale of a state or measurement named ``name`` (see the module docstring)."""
    limits = config.limits
    axle = name.endswith(("_front", "_rear"))
    if name in ("vx", "vy"):
        return limits.max_speed
    if name == "r":
        return limits.max_yaw_rate
    if name == "beta":
        return 0.5 * math.pi
    if name.startswith("fy_"):
        return limits.max_force * (2.0 if axle else 1.0)
    if name.startswith("c_"):
        return config.filter.stiffness_max * (2.0 if axle else 1.0)
    return math.inf  # a state this check does not know (a new model's): unbounded


def check_configuration(config: Configuration) -> None:
    """Refuse a configuration that is valid value by value but absurd as a whole.

    Raises:
        ValueError: the first violated bound, naming the parameter and the entry.
    """
    from vehicle_state_estimator.models import get_model

    settings = config.filter
    model = get_model(settings.model)
    states = model.state_names
    measurements = model.measurement_names(settings.measure_velocity)
    period = settings.nominal_sample_time
    q = np.diag(np.asarray(settings.process_noise, dtype=float))
    p0 = np.diag(np.asarray(settings.initial_covariance, dtype=float))
    r = np.diag(np.asarray(settings.measurement_noise, dtype=float))
    for i, name in enumerate(states):
        scale = _scale(name, config)
        q_max = scale * scale * period
        if not q[i] <= q_max:
            raise ValueError(
                f"process_noise of {name} = {q[i]:g} per step exceeds {q_max:g} "
                f"(= scale {scale:g}^2 * nominal_sample_time {period:g} s / 1 s): the "
                "state would wander over its whole physical range within a second"
            )
        if not p0[i] <= scale * scale:
            raise ValueError(
                f"initial_covariance of {name} = {p0[i]:g} exceeds its physical "
                f"range squared {scale * scale:g}"
            )
    for i, name in enumerate(measurements):
        scale = _scale(name, config)
        low, high = (1e-6 * scale) ** 2, scale * scale
        parameter = "measurement_noise"
        if settings.measure_velocity and name in ("beta", "vy") and i < 2:
            parameter = "velocity_measurement_noise"
        if not low <= r[i] <= high:
            raise ValueError(
                f"{parameter} of {name} = {r[i]:g} is outside [{low:g}, {high:g}] (a "
                "sensor resolving a millionth of its range .. one as noisy as its range)"
            )
    max_gain = float(config.values.get("max_wheel_force_gain", 0.0))
    if 0.0 < max_gain <= 1.0:
        raise ValueError(
            f"max_wheel_force_gain = {max_gain:g}: 0 turns the check off, else it must be "
            "> 1 (a band [1 / gain, gain] around equal left and right forces)"
        )
    n = len(states)
    if not n + settings.ukf.kappa > 0.0:
        raise ValueError(
            f"ukf.kappa = {settings.ukf.kappa:g} gives n + kappa = {n + settings.ukf.kappa:g} "
            f"<= 0 for the {n} states of {settings.model}: no sigma-point spread"
        )


def implausible(
    estimate: Estimate, max_speed: float, max_sideslip: float, variances: bool = True
) -> str:
    """Why ``estimate`` must not be published, or "" when it is plausible.

    Checks what is published: sideslip and its variance finite, the variance >= 0 and
    |beta| <= max_sideslip; (Vx, Vy, r) finite with |Vx|, |Vy| <= max_speed; with
    ``variances``, the variances of the velocity and of every stiffness >= 0 and
    finite and the stiffnesses finite. (Comparisons are written so that NaN fails.)
    The pipeline skips ``variances`` at a step whose covariance the filter neither
    repaired nor reset: it keeps the covariance positive semi-definite otherwise.
    """
    beta = estimate.sideslip
    variance = estimate.sideslip_variance
    if not (abs(beta) <= max_sideslip and 0.0 <= variance < _INF):
        if not (math.isfinite(beta) and math.isfinite(variance)):
            return f"non-finite sideslip {beta!r} / variance {variance!r}"
        if variance < 0.0:
            return f"negative sideslip variance {variance:g}"
        return (
            f"|sideslip| {math.degrees(abs(beta)):.1f} deg beyond {math.degrees(max_sideslip):.1f}"
        )
    vx, vy, r = estimate.velocity.tolist()
    if not (abs(vx) <= max_speed and abs(vy) <= max_speed and abs(r) < _INF):
        return f"velocity ({vx:g}, {vy:g}, {r:g}) non-finite or beyond {max_speed:g} m/s"
    if not variances:
        return ""
    a, b, c = estimate.velocity_covariance.diagonal().tolist()
    if not (0.0 <= a < _INF and 0.0 <= b < _INF and 0.0 <= c < _INF):
        return f"velocity variances ({a:g}, {b:g}, {c:g}) negative or non-finite"
    for value in estimate.cornering_stiffness.values():
        if not abs(value) < _INF:
            return f"non-finite stiffness {value!r}"
    for value in estimate.cornering_stiffness_variance.values():
        if not 0.0 <= value < _INF:
            return f"stiffness variance {value!r}"
    return ""


_INF = math.inf


__all__ = [
    "ALL_INPUTS",
    "RATE_PARAMETER",
    "RobustnessSettings",
    "check_configuration",
    "implausible",
    "rate_band",
    "robustness_settings",
]
