"""vse-replay's first run of a bag, compiled from its bytes, against the per-message replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bag_edits import rewrite, shift_stamp

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay import batch
from vehicle_state_estimator.replay.batch import replay_bag_batch
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.replay.stream_steps import REFUSALS

ROOT = Path(__file__).resolve().parents[1]
BAGS = sorted((ROOT / "bags").glob("*.mcap"))
CONFIGS = {
    "four_wheel": ROOT / "config/bmw_320i.yaml",
    "bicycle": ROOT / "config/bmw_320i_bicycle.yaml",
}
COMPILED = "batch (compiled from the bag)"
TIMINGS = ("wall_s", "setup_s", "realtime_factor", "processing_realtime_factor", "replay_path")


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))


def _config(model: str, measure_velocity: bool):
    values = load_yaml(CONFIGS[model])
    values["measure_velocity"] = measure_velocity
    return build_configuration(values)


def _same(expected, actual) -> None:
    """Same estimates (1e-9), same report but timings, same plot series."""
    assert set(expected.estimates) == set(actual.estimates)
    for key, value in expected.estimates.items():
        a = np.asarray(value, dtype=float)
        b = np.asarray(actual.estimates[key], dtype=float)
        assert a.shape == b.shape and np.array_equal(np.isnan(a), np.isnan(b)), key
        if np.isfinite(a).any():
            assert np.max(np.abs(a[np.isfinite(a)] - b[np.isfinite(a)])) <= 1e-9, key
    report, other = expected.report(), actual.report()
    for key in set(report) | set(other):
        if key not in TIMINGS:
            _same_value(report[key], other[key], key)
    for name in ("steer_time", "steer", "imu_time", "imu_lateral_acceleration"):
        assert np.array_equal(getattr(expected, name), getattr(actual, name)), name
    stats, mine = expected.statistics, actual.statistics
    for name, inputs in stats.inputs.items():
        assert vars(inputs) == vars(mine.inputs[name]), name
    assert dict(stats.gated) == dict(mine.gated) and stats.nis_high == mine.nis_high


def _same_value(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), where
        for key in a:
            _same_value(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, float):
        assert b == pytest.approx(a, rel=1e-12, nan_ok=True), where
    else:
        assert a == b, where


def _no_per_message(monkeypatch) -> None:
    def refuse(*_args, **_kwargs):
        raise AssertionError("replayed message by message")

    monkeypatch.setattr(batch, "decode_replay", refuse)
    monkeypatch.setattr(batch, "decode_and_store", refuse)


@pytest.mark.parametrize("measure_velocity", [False, True])
@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("bag", BAGS, ids=[b.stem for b in BAGS])
def test_first_run_is_compiled_and_equals_the_per_message_replay(
    bag, model, measure_velocity, monkeypatch
):
    config = _config(model, measure_velocity)
    expected = replay_bag(bag, config)
    with monkeypatch.context() as patch:
        _no_per_message(patch)
        actual = replay_bag_batch(bag, config, use_cache=False)
    assert actual.report()["replay_path"] == COMPILED
    _same(expected, actual)


def _late_and_jittered(topic, t, message):
    """Steering arrives 3 ms late (steps wait), the twist is stamped 0.4 ms early, the rear
    wheels 2.7 ms late (released by the sync window)."""
    if topic == "/steering/joint_states":
        return 3_000_000, message
    if topic == "/vehicle/twist":
        shift_stamp(message, -400_000)
    if topic.startswith("/wheel_forces/rear"):
        return 2_700_000, message
    return 0, message


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_late_and_early_streams_are_assembled_as_the_step_assembler_does(
    tmp_path, model, monkeypatch
):
    bag = tmp_path / "late.mcap"
    rewrite(ROOT / "bags/dlc_80kmh.mcap", bag, 2.0, _late_and_jittered)
    config = _config(model, True)
    expected = replay_bag(bag, config)
    assert expected.statistics.valid_steps == expected.statistics.steps > 1900
    with monkeypatch.context() as patch:
        _no_per_message(patch)
        actual = replay_bag_batch(bag, config, use_cache=False)
    _same(expected, actual)


def _imu_gap(topic, t, message):
    return None if topic == "/imu/data" and 1.0 <= t < 1.003 else (0, message)


def _nan_yaw(topic, t, message):
    if topic == "/imu/data" and abs(t - 1.5) < 1e-4:
        message.angular_velocity.z = float("nan")
    return 0, message


def _steer_glitch(topic, t, message):
    if topic == "/steering/joint_states" and abs(t - 1.2) < 1e-4:
        message.position = message.position + np.array([0.5, 0.5, 0.0, 0.0])
    return 0, message


def _stamp_repeated(topic, t, message):
    if topic == "/wheel_forces/front_left" and abs(t - 0.8) < 1e-4:
        shift_stamp(message, -1_000_000)
    return 0, message


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (_imu_gap, REFUSALS[-6]),
        (_nan_yaw, "/imu/data: angular_velocity.z not finite"),
        (_steer_glitch, REFUSALS[-4]),
        (_stamp_repeated, REFUSALS[-1]),
    ],
    ids=["gap", "nan", "steering_glitch", "stamp_repeated"],
)
def test_a_bag_with_faults_falls_back_to_the_per_message_replay_and_says_why(tmp_path, change, why):
    bag = tmp_path / "fault.mcap"
    rewrite(ROOT / "bags/dlc_80kmh.mcap", bag, 2.0, change)
    config = _config("four_wheel", False)
    expected = replay_bag(bag, config)
    actual = replay_bag_batch(bag, config, use_cache=False)
    path = actual.report()["replay_path"]
    assert path.startswith("per-message (") and why in path
    _same(expected, actual)
