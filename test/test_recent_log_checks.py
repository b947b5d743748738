"""The node's recent log checks: the forces' lag, the lateral balance and the load split, live.

The same measurements as ``vse-replay`` (``log_checks.force_lag``, ``log_checks.lateral_balance``),
run by the pipeline every few seconds over its recent steps (``log_checks.recent``) and
shown in ``/diagnostics``. Checked against what is known of the logs independently of
the filter: the derived forces' documented filter delay (a 10 Hz 2nd-order Butterworth,
22.5 ms, plus half a sample of the yaw acceleration's backward difference), and a speed
read 5 % high (the balance ratio 1.05 times that of the same log read right; on this
log the right one is 0.988, so a speed 3 % high reads +1.8 %, under the 2 % of the advice).
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from pathlib import Path

import pytest

from vehicle_state_estimator.diagnostics import DiagnosticsWindow
from vehicle_state_estimator.log_checks.lateral_balance import NOTE_ABOVE
from vehicle_state_estimator.log_checks.recent import PERIOD_S, CheckedVehicle, RecentLogChecks
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.pipeline import EstimationPipeline
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.robustness import robustness_settings
from vehicle_state_estimator.simulation.accuracy_suite import scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

ROOT = Path(__file__).resolve().parents[1]
CAR = "bmw_320i"
SEED = 43
RATE_HZ = 100.0
FILTER_DELAY = NOISE_PRESETS["derived"].force_delay


@functools.cache
def _bag(scenario: str, noise: str, directory: str, speed_scale: float = 1.0) -> Path:
    result = simulate(replace(scenario_config(scenario, CAR, SEED), rate_hz=RATE_HZ))
    data = measure(result, SEED, NOISE_PRESETS[noise])
    if speed_scale != 1.0:
        data = replace(data, odometer_vx=data.odometer_vx * speed_scale)
    path = Path(directory) / f"{scenario}_{noise}_{speed_scale:g}.mcap"
    write_bag(result, data, path)
    return path


@pytest.fixture(scope="module")
def directory(tmp_path_factory) -> str:
    return str(tmp_path_factory.mktemp("recent_checks"))


def _config(**extra):
    values = {
        **load_yaml(ROOT / "config/bicycle.yaml"),
        **estimator_parameters(CAR).parameter_values(),
        **extra,
    }
    return build_configuration(values)


def _live(bag: Path, **extra):
    """Replay ``bag`` through a pipeline with the node's recent log checks on."""
    config = _config(**extra)
    statistics = replay_bag(bag, config, pipeline_factory=_with_checks).statistics
    statistics.config = config  # for _filter_status
    return statistics


def _with_checks(config):
    return EstimationPipeline(config, recent_log_checks=True)


def _filter_status(statistics) -> tuple[str, dict[str, str]]:
    """(message, values) of the filter status the node would publish now."""
    robust = robustness_settings(statistics.config)
    statuses = DiagnosticsWindow().statuses(statistics, 1.0, (), {}, 0.05, robust, "vse", "vse")
    _, name, message, _, values = statuses[-1]
    assert name == "vse: filter"
    return message, dict(values)


def test_derived_forces_show_their_delay_and_the_advice(directory):
    statistics = _live(_bag("dlc", "derived", directory))
    lag = statistics.force_lag
    assert lag is not None and lag.determined
    assert FILTER_DELAY - 0.002 <= lag.delay_s <= FILTER_DELAY + 0.5 / RATE_HZ + 0.002
    keys = [key for key, _ in statistics.log_hints]
    assert keys == ["wheel_force_lag"]
    assert f"set wheel_force_delay: {lag.suggested_s:g}" in statistics.log_hints[0][1]
    message, values = _filter_status(statistics)
    assert statistics.log_hints[0][1] in message
    assert float(values["wheel_force_lag_ms"]) == pytest.approx(1e3 * lag.lag_s, abs=0.05)
    # set as advised: the lag is gone, and so is the advice
    again = _live(_bag("dlc", "derived", directory), wheel_force_delay=lag.suggested_s)
    assert abs(again.force_lag.lag_s) < 0.003 and again.log_hints == []


def test_bearing_forces_get_no_advice(directory):
    statistics = _live(_bag("dlc", "spec", directory))
    assert statistics.force_lag is not None and statistics.force_lag.lag_s < 0.5 * FILTER_DELAY
    assert statistics.log_hints == []


def test_a_speed_read_5_percent_high_opens_the_lateral_balance(directory):
    right = _live(_bag("circle", "spec", directory))
    high = _live(_bag("circle", "spec", directory, speed_scale=1.05))
    assert right.lateral_balance is not None and high.lateral_balance is not None
    assert abs(right.lateral_balance.ratio - 1.0) < NOTE_ABOVE and right.log_hints == []
    assert high.lateral_balance.ratio == pytest.approx(
        1.05 * right.lateral_balance.ratio, abs=0.005
    )
    ((key, text),) = high.log_hints
    assert key == "lateral_balance" and "the speed or the yaw rate reads high" in text
    message, values = _filter_status(high)
    assert text in message
    assert float(values["lateral_balance"]) == pytest.approx(high.lateral_balance.ratio, abs=1e-4)


def test_a_speed_in_km_h_is_said_live_on_a_lane_change(directory):
    """No steady cornering to measure the balance on, but the unit error shows anyway."""
    kmh = _live(_bag("dlc", "spec", directory, speed_scale=3.6))
    assert kmh.lateral_balance is None  # a lane change: never determined
    ((key, text),) = kmh.log_hints
    assert key == "lateral_balance" and "the speed in km/h reads 3.6x" in text
    assert _live(_bag("dlc", "spec", directory)).log_hints == []


def test_the_checks_run_every_period_on_the_recent_steps_only():
    checks = RecentLogChecks(CheckedVehicle(1.2, 1.5, 0.0, 1.5, 1.5, 2500.0))
    ran = []
    for k in range(int(3 * PERIOD_S * 1000)):  # 1 kHz steps, kept at 200 Hz
        signals = _still(k * 1e-3)
        ran.append(checks.add(signals))
    ran.append(checks.finish())  # the last run may still be busy on its thread
    assert sum(ran) == 2  # started PERIOD_S and 2 PERIOD_S after the first step
    assert checks.force_lag is None and checks.lateral_balance is None  # nothing to tell
    assert checks.load_split is not None  # at rest the loads tell the CoG: where configured
    assert checks.load_split.front_share == pytest.approx(1.5 / 2.7, abs=1e-9)
    assert checks.hints() == []


def _still(stamp: float):
    import numpy as np

    from vehicle_state_estimator.signals import VehicleSignals

    zeros = np.zeros(4)
    front, rear = 6000.0 * 1.5 / 2.7, 6000.0 * 1.2 / 2.7  # per wheel: CoG lf 1.2, lr 1.5
    return VehicleSignals(
        stamp, 1e-3, 10.0, 0.0, zeros, zeros, zeros, np.array([front, front, rear, rear])
    )


def test_the_replay_pipeline_does_not_run_them(directory):
    statistics = replay_bag(_bag("dlc", "derived", directory), _config()).statistics
    assert statistics.force_lag is None and statistics.log_hints == []
    assert not math.isnan(statistics.steps)
