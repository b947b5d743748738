"""Diagnostics with meaning: OK on every clean sample bag, WARN/ERROR under a fault, OK after.

The bag is fed through EstimationPipeline as the node feeds it; the diagnostics are
ticked every second of message time (the node's sim-time clock in a bag playback).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from fault_cases import FL, IMU, bag_items, configuration, diagnostic_ticks, drop, edit, stamp_ns

from vehicle_state_estimator.diagnostics import ERROR, OK, WARN

ROOT = Path(__file__).resolve().parents[1]
BAGS = sorted((ROOT / "bags").glob("*.mcap"))


def _levels(model: str, items, period_s: float = 1.0, bag_name: str = "") -> list[dict]:
    """Statuses (name -> (level, message)) at every tick of message time."""
    return [
        {n.split(": ", 1)[1]: (lvl, msg, hw) for lvl, n, msg, hw, _ in statuses}
        for statuses in diagnostic_ticks(model, items, period_s)
    ]


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("bag", BAGS, ids=[b.name for b in BAGS])
def test_every_sample_bag_is_ok_throughout(bag, model):
    ticks = _levels(model, bag_items(configuration(model), bag))
    assert len(ticks) >= 6
    for k, tick in enumerate(ticks):
        bad = {name: s for name, s in tick.items() if s[0] != OK}
        assert not bad, (k, bad)
        assert all(hw == "vse_hw" for _, _, hw in tick.values())
    assert set(ticks[0]) >= {"filter", "input imu", "input wheel_front_left"}


def test_a_fault_warns_and_the_status_returns_to_ok():
    config = configuration("four_wheel")
    items = bag_items(config)
    t0 = stamp_ns(items[0][1])
    faulty = edit(FL, fy=float("nan"))(items, t0, 1.0, 1.5)  # refused for 0.5 s
    ticks = _levels("four_wheel", faulty, period_s=0.5)
    wheel = [lvl for lvl, _, _ in (t["input wheel_front_left"] for t in ticks)]
    filt = [lvl for lvl, _, _ in (t["filter"] for t in ticks)]
    assert wheel[0] == OK and WARN in wheel[1:4]
    assert filt[0] == OK and WARN in filt[1:4]
    # a window (5 ticks) after the fault, everything is OK again
    assert wheel[-1] == OK and filt[-1] == OK, ticks[-1]


def test_a_silent_trigger_is_an_error_while_no_estimate_is_made():
    config = configuration("four_wheel")
    items = bag_items(config)
    t0 = stamp_ns(items[0][1])
    faulty = drop(IMU)(items, t0, 2.0, 7.0)  # the IMU stops for good at 2 s
    ticks = _levels("four_wheel", faulty, period_s=0.5)
    assert ticks[1]["filter"][0] == OK
    assert ticks[-1]["filter"][0] == ERROR, ticks[-1]["filter"]
    assert ticks[-1]["input imu"][0] == WARN and "stale" in ticks[-1]["input imu"][1]
