"""The lateral balance of a log (``log_checks.lateral_balance``): Vx r against the forces.

A speed that reads 3 % high moved the sample 90 km/h circle's sideslip by 1.4 deg with
every step valid; the filter cannot tell, but the log shows it: in steady cornering
Vx r equals the lateral acceleration the tyre forces make, g sum Fy / sum Fz.

- on the sample circle the measured ratio is 1 within 1 % (1.003); with the twist's speed
  scaled by 1.03 it is 1.03 times that within 0.2 %, and ``vse-replay`` notes it with
  what to check; on the clean circle and the lane change (no steady cornering: not
  determined) it says nothing;
- on synthetic steps the ratio is the one built in, and too little steady cornering
  is not determined, with the reason.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bag_edits import rewrite

from vehicle_state_estimator.log_checks.lateral_balance import (
    GRAVITY,
    measure_lateral_balance,
    unit_advice,
)
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.batch import replay_bag_batch
from vehicle_state_estimator.replay.cli import main

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = ROOT / "bags" / "circle_r100_90kmh.mcap"
LANE_CHANGE = ROOT / "bags" / "dlc_80kmh.mcap"
PARAMS = ROOT / "config" / "bmw_320i.yaml"


@pytest.fixture(scope="module")
def fast_circle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sample circle with the odometer reading 3 % high."""
    target = tmp_path_factory.mktemp("balance") / "circle_fast_odometer.mcap"

    def change(topic: str, t: float, message: object) -> tuple[int, object]:
        if topic.endswith("vehicle/twist"):
            message.twist.linear.x *= 1.03  # type: ignore[attr-defined]
        return 0, message

    rewrite(CIRCLE, target, 1e9, change)
    return target


def _balance(bag: Path) -> dict:
    return replay_bag_batch(bag, build_configuration(load_yaml(PARAMS))).report()["lateral_balance"]


def _notes(bag: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    assert main([str(bag), "--params", str(PARAMS), "--quiet"]) == 0
    return [line for line in capsys.readouterr().err.splitlines() if "steady cornering" in line]


def test_a_speed_reading_high_opens_the_balance(
    fast_circle: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    clean = _balance(CIRCLE)
    assert clean["determined"] and clean["steady_s"] >= 1.0
    assert clean["ratio"] == pytest.approx(1.0, abs=0.01)
    fast = _balance(fast_circle)
    assert fast["determined"]
    assert fast["ratio"] == pytest.approx(1.03 * clean["ratio"], rel=0.002)
    (note,) = _notes(fast_circle, capsys)
    assert f"Vx r is {100 * (fast['ratio'] - 1):+.1f} % off" in note
    assert "the speed or the yaw rate reads high, or the forces low" in note
    assert _notes(CIRCLE, capsys) == []


def test_a_lane_change_has_no_steady_cornering(capsys: pytest.CaptureFixture[str]) -> None:
    balance = _balance(LANE_CHANGE)
    assert not balance["determined"] and balance["ratio"] is None
    assert "of steady cornering (needs 1 s)" in balance["reason"]
    assert _notes(LANE_CHANGE, capsys) == []


def _steps(seconds: float, ratio: float) -> tuple[np.ndarray, ...]:
    """A car on a circle at 25 m/s and 6 m/s^2 whose Vx r is ``ratio`` x the forces'."""
    t = np.arange(0.0, seconds, 0.001)
    n = t.size
    loads = np.full((n, 4), 1200.0 * GRAVITY / 4.0)
    a = 6.0
    fy = np.full((n, 4), 1200.0 * a / 4.0)
    speed = np.full(n, 25.0)
    yaw_rate = np.full(n, ratio * a / 25.0)
    return t, speed, yaw_rate, np.zeros((n, 4)), np.zeros((n, 4)), fy, loads


def test_the_ratio_built_in_is_measured() -> None:
    for ratio in (0.97, 1.0, 1.02):
        balance = measure_lateral_balance(*_steps(5.0, ratio))
        assert balance.determined
        assert balance.ratio == pytest.approx(ratio, rel=1e-9)
        assert balance.steady_s == pytest.approx(5.0, abs=0.01)
    short = measure_lateral_balance(*_steps(0.5, 1.02))
    assert not short.determined and short.reason == "0.5 s of steady cornering (needs 1 s)"
    t, speed, yaw_rate, steer, fx, fy, fz = _steps(5.0, 1.0)
    yaw_rate[:] = np.nan
    missing = measure_lateral_balance(t, speed, yaw_rate, steer, fx, fy, fz)
    assert missing.reason == "no steps with speed, yaw rate and forces"


def test_a_speed_in_km_h_is_said_on_a_lane_change(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """No steady cornering, but every cornering sample says the speed is 3.6x off."""
    kmh = tmp_path / "dlc_speed_in_km_h.mcap"

    def change(topic: str, t: float, message: object) -> tuple[int, object]:
        if topic.endswith("vehicle/twist"):
            message.twist.linear.x *= 3.6  # type: ignore[attr-defined]
        return 0, message

    rewrite(LANE_CHANGE, kmh, 1e9, change)
    clean, wrong = _balance(LANE_CHANGE), _balance(kmh)
    assert not wrong["determined"] and wrong["cornering_s"] >= 1.0
    # a lane change's transients move the cornering ratio off 1, a unit by its factor
    assert clean["cornering_ratio"] == pytest.approx(1.0, abs=0.15)
    assert wrong["cornering_ratio"] == pytest.approx(3.6 * clean["cornering_ratio"], rel=0.02)
    assert main([str(kmh), "--params", str(PARAMS), "--quiet"]) == 0
    (note,) = [line for line in capsys.readouterr().err.splitlines() if "unit or sign" in line]
    assert f"Vx r is {wrong['cornering_ratio']:.3g} times the lateral acceleration" in note
    assert "the speed in km/h reads 3.6x" in note
    assert _notes(LANE_CHANGE, capsys) == []


def test_the_cornering_ratio_flags_units_not_biases() -> None:
    for ratio, flagged in ((1.0, False), (1.3, False), (0.7, False), (3.6, True), (-1.0, True)):
        balance = measure_lateral_balance(*_steps(2.0, ratio))
        assert balance.cornering_ratio == pytest.approx(ratio, rel=1e-9)
        assert balance.cornering_s == pytest.approx(2.0, abs=0.01)
        advice = unit_advice(balance.cornering_ratio, balance.cornering_s)
        assert bool(advice) is flagged
    assert unit_advice(float("nan"), 0.0) == ""
    short = measure_lateral_balance(*_steps(0.4, 3.6))
    assert np.isnan(short.cornering_ratio) and short.cornering_s == pytest.approx(0.4, abs=0.01)
