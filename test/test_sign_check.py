"""A mirrored steering, gyro or set of force sensors (``sign_check``): named, published as
invalid, never raised on a healthy car.

Without the check, a mirrored steering on ``bags/dlc_80kmh.mcap`` took the bicycle
filter's sideslip 4.6 deg off (1.9 deg RMS) and the four-wheel filter's 1.3 deg, every
step valid. The unit tests drive the check with signals whose truth is known (a
linear single-track car in a slalom); the pipeline tests mirror the sample bag's
inputs; the false-alarm tests run the commonroad plant (cars and seeds the thresholds
were not chosen on: they were chosen on the Ford at the tuning seed).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fault_cases import IMU, STEERING, _seconds, bag_items, diagnostic_ticks, stamp_ns
from fault_cases import run as run_pipeline
from msg_factory import imu, joint_state, wrench

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.sign_check import (
    FORCE_SIGN,
    STEERING_SIGN,
    YAW_RATE_SIGN,
    InputSignCheck,
)
from vehicle_state_estimator.step_timing import WHEEL_INPUTS

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"four_wheel": "bmw_320i.yaml", "bicycle": "bmw_320i_bicycle.yaml"}
WEIGHT = 1500.0 * 9.81


def slalom(
    rate: float = 1000.0, seconds: float = 8.0, speed: float = 20.0, seed: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), steer (rad, 4 wheels), yaw rate (rad/s), Fy (N, 4), speed (m/s).

    A 0.5 Hz slalom of a linear single-track car: r = vx delta / (L (1 + K vx^2)),
    100 ms behind the steering, and F = m vx r shared by the wheels; sensor noise on
    top (1e-4 rad, 0.03 rad/s, 80 N).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / rate)
    delta = 0.02 * np.sin(np.pi * t)
    r = speed * 0.02 * np.sin(np.pi * (t - 0.1)) / (2.7 * (1.0 + 0.002 * speed**2))
    steer = np.stack([delta, delta, 0 * delta, 0 * delta], axis=1)
    steer += rng.normal(0.0, 1e-4, steer.shape)
    fy = np.outer(1500.0 * speed * r / 4.0, np.ones(4)) + rng.normal(0.0, 80.0, (t.size, 4))
    yaw_rate = r + rng.normal(0.0, 0.03, t.size)
    return t, steer, yaw_rate, fy, np.full(t.size, speed)


def verdicts(check: InputSignCheck, t, steer, yaw_rate, fy, speed) -> list[tuple[float, str]]:
    dt = float(t[1] - t[0])
    return [
        (float(time), check.update(steer[k], float(yaw_rate[k]), fy[k], float(speed[k]), dt))
        for k, time in enumerate(t)
    ]


def first(history: list[tuple[float, str]], what: str) -> float | None:
    return next((time for time, mirrored in history if mirrored == what), None)


@pytest.mark.parametrize("rate", [1000.0, 100.0])
def test_a_healthy_slalom_names_nothing(rate):
    check = InputSignCheck(True, WEIGHT)
    assert all(not mirrored for _, mirrored in verdicts(check, *slalom(rate)))
    assert check.judged_time > 5.0
    assert min(check.correlations) > 0.9


@pytest.mark.parametrize("rate", [1000.0, 100.0])
@pytest.mark.parametrize("which", [STEERING_SIGN, YAW_RATE_SIGN, FORCE_SIGN])
def test_the_mirrored_input_is_named(rate, which):
    t, steer, yaw_rate, fy, speed = slalom(rate)
    steer = -steer if which == STEERING_SIGN else steer
    yaw_rate = -yaw_rate if which == YAW_RATE_SIGN else yaw_rate
    fy = -fy if which == FORCE_SIGN else fy
    history = verdicts(InputSignCheck(True, WEIGHT), t, steer, yaw_rate, fy, speed)
    found = first(history, which)
    assert found is not None and found <= 1.5
    assert {mirrored for time, mirrored in history if time >= found} == {which}


def test_the_verdict_clears_once_the_signs_agree_again():
    t, steer, yaw_rate, fy, speed = slalom(seconds=16.0)
    steer[t < 5.0] *= -1.0  # mended at 5 s
    history = verdicts(InputSignCheck(True, WEIGHT), t, steer, yaw_rate, fy, speed)
    assert first(history, STEERING_SIGN) is not None
    cleared = next(time for time, mirrored in history if time > 5.0 and not mirrored)
    assert cleared <= 9.0
    assert all(not mirrored for time, mirrored in history if time > cleared)


def test_two_mirrored_inputs_look_like_the_third_and_slow_driving_is_not_judged():
    t, steer, yaw_rate, fy, speed = slalom()
    check = InputSignCheck(True, WEIGHT)
    both = verdicts(check, t, -steer, -yaw_rate, fy, speed)
    assert first(both, FORCE_SIGN) is not None  # still nothing published
    assert "or the other two both are" in check.reason()
    check = InputSignCheck(True, WEIGHT)
    slow = verdicts(check, t, -steer, yaw_rate, fy, np.full(t.size, 3.0))
    assert all(not mirrored for _, mirrored in slow) and check.judged_time == 0.0


def test_missing_values_and_off():
    t, steer, yaw_rate, fy, speed = slalom()
    fy[:, 2] = math.nan  # one wheel never measured: F unknown
    check = InputSignCheck(True, WEIGHT)
    assert all(not m for _, m in verdicts(check, t, -steer, yaw_rate, fy, speed))
    assert check.judged_time == 0.0
    t, steer, yaw_rate, fy, speed = slalom()
    assert all(
        not m for _, m in verdicts(InputSignCheck(False, WEIGHT), t, -steer, yaw_rate, fy, speed)
    )


# ---------------------------------------------------------------- through the pipeline
def _mirrored(which: str):
    def inject(items):
        out = []
        for name, message in items:
            t = _seconds(stamp_ns(message))
            if which == STEERING_SIGN and name == STEERING:
                angles = -np.asarray(message.position, dtype=float)
                message = joint_state(t, angles, list(message.name))
            elif which == YAW_RATE_SIGN and name == IMU:
                message = imu(t, -message.angular_velocity.z, -message.linear_acceleration.y)
            elif which == FORCE_SIGN and name in WHEEL_INPUTS:
                f = message.wrench.force
                message = wrench(t, f.x, -f.y, f.z)
            out.append((name, message))
        return out

    return inject


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("which", [STEERING_SIGN, YAW_RATE_SIGN, FORCE_SIGN])
def test_the_pipeline_publishes_nothing_while_an_input_is_mirrored(model, which):
    """The sample lane change with one input mirrored throughout (shipped BMW configs):
    estimates published only before the finding, none after; the reason names the
    input. Without the check every step is published."""
    values = load_yaml(ROOT / "config" / CONFIGS[model])
    assert values["mirrored_input_check"] is True  # the shipped setting
    config = build_configuration(values)
    items = _mirrored(which)(bag_items(config))
    faulty = run_pipeline(config, items)
    t0 = float(faulty.levels[0][0])
    invalid = [time for time, level in faulty.levels if level == "invalid"]
    assert invalid and invalid[0] - t0 <= 2.0  # 1.59 s when written: the lane change begins
    assert faulty.stamps.size and float(faulty.stamps[-1]) * 1e-9 < invalid[0] + 1e-3
    values["mirrored_input_check"] = False
    unchecked = run_pipeline(build_configuration(values), items)
    assert len(unchecked.stamps) >= 6999  # (the rebuilt IMU messages end a step early)


# ---------------------------------------------------------------- no false alarms
@pytest.mark.parametrize(
    "car, scenario, rate, noise",
    [
        ("bmw_320i", "limit", 1000.0, "force10x_bias"),
        ("vw_vanagon", "brake_turn", 100.0, "derived"),
    ],
)
def test_a_healthy_car_names_no_input(car, scenario, rate, noise):
    """The commonroad plant at the friction limit with 10x force noise, and a van
    braking in a turn with derived forces: nothing named, the signs judged."""
    from vehicle_state_estimator.simulation.accuracy_suite import TEST_SEED, scenario_config
    from vehicle_state_estimator.simulation.runner import simulate
    from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
    from vehicle_state_estimator.simulation.vehicles import estimator_parameters

    config = replace(scenario_config(scenario, car, TEST_SEED), rate_hz=rate)
    data = measure(simulate(config), TEST_SEED, NOISE_PRESETS[noise])
    check = InputSignCheck(True, estimator_parameters(car).mass * 9.81)
    t = np.arange(data.fy.shape[0]) / rate
    history = verdicts(check, t, data.steer, data.angular_velocity[:, 2], data.fy, data.odometer_vx)
    assert all(not mirrored for _, mirrored in history)
    assert check.judged_time > 3.0


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_the_diagnostics_show_the_sign_correlations(model):
    """The filter status carries the three correlations: all well above the 0.5 of
    agreement on the clean lane change (0.84-0.99 when written: the steering leads the
    yaw rate and the forces), the steering's two negative while it is mirrored."""
    config = build_configuration(load_yaml(ROOT / "config" / CONFIGS[model]))
    items = bag_items(config)

    def last_values(items):
        statuses = diagnostic_ticks(model, items, config=config)[-1]
        return next(v for _, n, _, _, v in statuses if n.endswith(": filter"))

    clean = last_values(items)
    pairs = ("steering_yaw_rate", "steering_forces", "yaw_rate_forces")
    assert all(float(clean[f"sign_correlation_{p}"]) > 0.7 for p in pairs)
    mirrored = last_values(_mirrored(STEERING_SIGN)(items))
    assert float(mirrored["sign_correlation_steering_yaw_rate"]) < -0.5
    assert float(mirrored["sign_correlation_steering_forces"]) < -0.5
    assert float(mirrored["sign_correlation_yaw_rate_forces"]) > 0.5
