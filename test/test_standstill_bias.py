"""The gyro's bias learnt while the car stands still (``yaw_rate_bias_standstill_time``).

A sample bag's lane change (1 kHz, BMW) with 5 s of standstill before it and the yaw
rate 0.005 rad/s (0.29 deg/s) off throughout:

- the bias learnt at standstill is the published one within 0.1 deg/s (the mean of
  4 s of a 0.0316 rad/s noise has a standard deviation of 0.029 deg/s);
- driving on, the sideslip is within a third of the unlearnt error of the run without
  the bias (truth independent: the same steps, clean gyro, no standstill);
- the compiled batch loop and ``Estimator.step`` give the same estimates, and a filter
  reset keeps the bias;
- a car whose speed reads 0 while it turns (an axle carrying lateral force) teaches
  nothing, nor does a car creeping above 0.05 m/s.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import standstill_support
from standstill_support import BIAS, shipped_configuration, with_standstill

from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.replay.arrays import StepArrays
from vehicle_state_estimator.replay.batch import run_compiled, run_reference
from vehicle_state_estimator.settings import FilterSettings


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def shipped() -> FilterSettings:
    config = shipped_configuration()
    assert config.filter.yaw_rate_bias_standstill_time > 0.0  # on as shipped
    return config.filter


@pytest.fixture(scope="module")
def lane_change() -> StepArrays:
    return standstill_support.lane_change()


def _driving(estimates: dict, arrays: StepArrays, first_drive: int) -> np.ndarray:
    return estimates["stamp"] >= arrays.stamp_ns[first_drive] * 1e-9 - 1e-6


def test_a_standstill_teaches_the_bias_and_the_drive_after_it_is_as_clean(
    shipped, lane_change
) -> None:
    clean = run_compiled(lane_change, shipped).estimates
    arrays, first_drive = with_standstill(lane_change)
    learnt = run_compiled(arrays, shipped).estimates
    unlearnt = run_compiled(arrays, replace(shipped, yaw_rate_bias_standstill_time=0.0)).estimates
    drive = _driving(learnt, arrays, first_drive)
    bias = learnt["yaw_rate_bias"][drive]
    assert np.all(bias == bias[0])  # learnt at standstill only
    assert abs(math.degrees(bias[0] - BIAS)) < 0.1
    assert np.all(unlearnt["yaw_rate_bias"][drive] == 0.0)

    def error(estimates: dict) -> float:
        rows = _driving(estimates, arrays, first_drive)
        assert np.array_equal(estimates["stamp"][rows], clean["stamp"])
        return math.degrees(
            math.sqrt(np.mean((estimates["sideslip"][rows] - clean["sideslip"]) ** 2))
        )

    assert error(unlearnt) > 0.05
    assert error(learnt) < error(unlearnt) / 3.0


def test_the_batch_loop_equals_the_estimator_and_a_reset_keeps_the_bias(
    shipped, lane_change
) -> None:
    arrays, first_drive = with_standstill(lane_change)
    arrays.reset_before[first_drive + 100] = True
    batch = run_compiled(arrays, shipped).estimates
    reference = run_reference(arrays, shipped).estimates
    assert set(batch) == set(reference)
    for key, value in reference.items():
        a, b = np.asarray(value, dtype=float), np.asarray(batch[key], dtype=float)
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        assert np.nanmax(np.abs(a - b), initial=0.0) <= 1e-9, key
    drive = _driving(batch, arrays, first_drive)
    bias = batch["yaw_rate_bias"][drive]
    assert abs(math.degrees(bias[0] - BIAS)) < 0.1 and np.all(bias == bias[0])


@pytest.mark.parametrize(
    ("speed", "lateral", "turning"),
    [(0.0, 0.1, 0.05), (0.08, 0.0, 0.0)],
    ids=["turning with its speed reading 0", "creeping"],
)
def test_no_bias_is_learnt_from_a_car_that_moves(
    shipped, lane_change, speed, lateral, turning
) -> None:
    arrays, first_drive = with_standstill(lane_change, speed, lateral, turning)
    estimates = run_compiled(arrays, shipped).estimates
    assert np.all(estimates["yaw_rate_bias"][_driving(estimates, arrays, first_drive)] == 0.0)


def test_the_setting_is_range_checked() -> None:
    for bad in (-1.0, 4000.0, math.nan):
        with pytest.raises(ValueError, match="yaw_rate_bias_standstill_time"):
            build_configuration({"yaw_rate_bias_standstill_time": bad})


def test_the_diagnostics_show_the_bias_being_learnt_while_the_car_stands(shipped) -> None:
    """Through the node's pipeline: 4 s of standstill with the gyro ``BIAS`` off. The held
    steps publish nothing, but the filter status's bias in use (``last_yaw_rate_bias``,
    the diagnostics' ``yaw_rate_bias_deg_s``) follows what the standstill teaches; it
    read NaN until the car drove off."""
    from msg_factory import JOINTS, imu, joint_state, twist, wrench

    from vehicle_state_estimator.pipeline import EstimationPipeline
    from vehicle_state_estimator.step_assembler import IMU, STEERING, TWIST, WHEEL_INPUTS

    pipeline = EstimationPipeline(shipped_configuration())
    rng = np.random.default_rng(11)
    t0 = 1_700_000_000.0
    seen = []
    for k in range(4000):
        t = t0 + k * 1e-3
        items = [
            (IMU, imu(t, BIAS + float(rng.normal(0.0, 0.03)), float(rng.normal(0.0, 0.05)))),
            (TWIST, twist(t, 0.0)),
            (STEERING, joint_state(t, [0.0] * 4, JOINTS)),
        ]
        items += [
            (name, wrench(t, float(rng.normal(0.0, 30.0)), float(rng.normal(0.0, 30.0)), 3800.0))
            for name in WHEEL_INPUTS
        ]
        pipeline.ingest_many(items)
        if k % 500 == 499:
            seen.append(pipeline.statistics.last_yaw_rate_bias)
    stats = pipeline.statistics
    assert stats.steps > 3900 and stats.valid_steps == 0  # every step held: nothing published
    assert all(math.isfinite(b) for b in seen)
    assert seen[0] == 0.0  # the first second: the dwell, nothing learnt yet
    # the mean of ~3 s of a 0.03 rad/s noise: sd ~0.0005 rad/s (0.03 deg/s)
    assert abs(seen[-1] - BIAS) < 0.002, seen
    assert seen[-1] == pipeline.estimator.zero_errors_in_use()[1]
