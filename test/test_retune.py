"""A live retune keeps what the filter has learnt (``Estimator.retune``).

The node retunes on every accepted parameter change. The run: a sample bag's lane
change (1 kHz, BMW, shipped configuration) after 5 s of standstill, the gyro 0.005
rad/s off throughout, so that every memory of the step is in use (the standstill
bias, the steering offset learnt while rolling free, the excitation window, the
adaptive R, the load filter).

- Retuned to the same settings, at standstill and while driving, the filter gives
  the same estimates bit for bit as the filter left alone.
- Retuned to another process noise, the learnt bias and steering offset carry on.
- A learnt zero error starts again when what it refines changes: the configured
  ``yaw_rate_bias`` (the standstill bias) or ``steering_offset``.
- Through the node's path (``EstimationPipeline.reconfigure``, what a live parameter
  change calls), an equal configuration mid-bag changes no estimate.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from standstill_support import (
    BIAS,
    ROOT,
    STANDSTILL_STEPS,
    lane_change,
    shipped_configuration,
    with_standstill,
)

from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.replay.arrays import StepArrays
from vehicle_state_estimator.settings import FilterSettings
from vehicle_state_estimator.signals import Estimate

AT_STANDSTILL = 3000
"""A step at standstill, after the bias has started to be learnt (dwell 1 s)."""
DRIVING = STANDSTILL_STEPS + 1500
"""A step 1.5 s into the drive, after the steering offset has started to be learnt."""


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def shipped() -> FilterSettings:
    settings = shipped_configuration().filter
    assert settings.yaw_rate_bias_standstill_time > 0.0  # both learners on as shipped
    assert settings.steering_offset_learning_time > 0.0
    return settings


@pytest.fixture(scope="module")
def run() -> StepArrays:
    """The lane change after a standstill, the yaw rate ``BIAS`` off throughout."""
    return with_standstill(lane_change())[0]


def _steps(
    arrays: StepArrays, settings: FilterSettings, retunes: dict[int, FilterSettings]
) -> list[Estimate]:
    """Every step's estimate; before step k the filter is retuned to ``retunes[k]``."""
    est = Estimator(settings)
    out = []
    for k in range(len(arrays)):
        if k in retunes:
            est.retune(retunes[k])
        out.append(est.step(arrays.signals(k)))
    return out


def _column(estimates: list[Estimate], name: str) -> np.ndarray:
    if name == "sideslip":
        return np.array([e.sideslip for e in estimates])
    return np.array([getattr(e.health, name) for e in estimates])


@pytest.fixture(scope="module")
def alone(run, shipped) -> list[Estimate]:
    return _steps(run, shipped, {})


def test_a_retune_to_the_same_settings_changes_no_estimate(run, shipped, alone) -> None:
    same = replace(shipped)  # an equal copy, as the node builds on a parameter change
    retuned = _steps(run, shipped, {AT_STANDSTILL: same, DRIVING: same})
    for name in ("sideslip", "yaw_rate_bias", "steering_offset", "excitation", "nis"):
        np.testing.assert_array_equal(_column(retuned, name), _column(alone, name), err_msg=name)
    # the run used the memories that the check is about
    assert abs(math.degrees(alone[DRIVING].health.yaw_rate_bias - BIAS)) < 0.1
    assert alone[DRIVING].health.steering_offset != 0.0


def test_a_retune_of_the_noise_keeps_the_learnt_zero_errors(run, shipped, alone) -> None:
    noisier = replace(shipped, process_noise=np.asarray(shipped.process_noise) * 2.0)
    retuned = _steps(run, shipped, {DRIVING: noisier})
    after = retuned[DRIVING].health
    assert after.yaw_rate_bias == alone[DRIVING].health.yaw_rate_bias
    # one more sample of the same mean: the offset carries on (a restart gives ~0)
    learnt = alone[DRIVING - 1].health.steering_offset
    assert after.steering_offset == pytest.approx(learnt, rel=0.05)
    assert not np.array_equal(_column(retuned, "sideslip"), _column(alone, "sideslip"))


def test_a_learnt_zero_error_restarts_when_its_configured_value_changes(
    run, shipped, alone
) -> None:
    bias = replace(shipped, yaw_rate_bias=0.001)
    driving = _steps(run, shipped, {STANDSTILL_STEPS: bias})[STANDSTILL_STEPS].health
    assert driving.yaw_rate_bias == 0.001  # the standstill bias learnt before is gone
    assert alone[STANDSTILL_STEPS].health.yaw_rate_bias == pytest.approx(BIAS, abs=0.002)
    offset = replace(shipped, steering_offset=0.002)
    after = _steps(run, shipped, {DRIVING: offset})[DRIVING].health
    learnt = alone[DRIVING].health.steering_offset
    # one sample into a fresh mean, shrunk by t / (t + 0.3 s): 1 ms of it
    assert abs(after.steering_offset - 0.002) < 0.01 * abs(learnt)
    assert after.yaw_rate_bias == alone[DRIVING].health.yaw_rate_bias  # kept


def test_the_pipeline_reconfigured_to_an_equal_configuration_publishes_the_same(
    tmp_path,
) -> None:
    """``EstimationPipeline.reconfigure`` to an equal copy, in the middle of every batch."""
    import copy

    from vehicle_state_estimator.pipeline import EstimationPipeline
    from vehicle_state_estimator.replay.run import replay_bag

    config = shipped_configuration()

    class Reconfigured(EstimationPipeline):
        def ingest_many(self, items: list, now_ns: int = 0) -> list:
            items = list(items)
            half = len(items) // 2
            out = super().ingest_many(items[:half], now_ns)
            self.reconfigure(copy.deepcopy(self.config))
            return out + super().ingest_many(items[half:], now_ns)

    bag = ROOT / "bags/dlc_80kmh.mcap"
    plain = replay_bag(bag, config).estimates
    reconfigured = replay_bag(bag, config, pipeline_factory=Reconfigured).estimates
    assert len(plain["stamp"]) > 5000
    for name in ("stamp", "sideslip", "steering_offset", "excitation", "nis"):
        np.testing.assert_array_equal(reconfigured[name], plain[name], err_msg=name)
