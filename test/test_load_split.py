"""The wheel loads' CoG (``log_checks.load_split``) against the configured one.

Independent truth: the plant's static axle loads. The commonroad BMW 320i carries its
sprung mass m_s at a, b from the axles and its unsprung masses m_uf, m_ur on them, so
its front axle carries (m_s b / L + m_uf) / m of the weight (0.5456), whatever the
filter does. Checked:

- synthetic loads with a share built in and a braking phase that moves load forward:
  the share is the built-in one within 1e-4 (the braking left out), and a log that
  brakes throughout is not determined, with the reason;
- on the sample circle and lane change the share is the plant's within 0.002, and with
  the BMW's vehicle block ``vse-replay`` has no note;
- with the CoG configured 5 % of the wheelbase forward the note names the loads' CoG,
  and a replay set as advised scores within 10 % of the right vehicle block
  (0.640 deg before);
- live: the node's recent log checks give the same hint and the diagnostics show the
  share; the CoG set as advised (a live parameter change reconfigures the checks)
  clears the hint.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

from vehicle_state_estimator.diagnostics import DiagnosticsWindow
from vehicle_state_estimator.log_checks.load_split import (
    MIN_STEADY_S,
    NOTE_ABOVE,
    measure_load_split,
    split_advice,
)
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.pipeline import EstimationPipeline
from vehicle_state_estimator.replay.cli import main
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.robustness import robustness_settings

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = ROOT / "bags" / "circle_r100_95kmh.mcap"
LANE_CHANGE = ROOT / "bags" / "dlc_80kmh.mcap"
PARAMS = ROOT / "config" / "bmw_320i.yaml"
G = 9.81


def _plant_front_share() -> float:
    p = parameters_vehicle2()
    return (p.m_s * p.b / (p.a + p.b) + p.m_uf) / p.m


BMW = load_yaml(PARAMS)
LF, LR = float(BMW["vehicle.cog_to_front_axle"]), float(BMW["vehicle.cog_to_rear_axle"])
WHEELBASE = LF + LR
SHIFT = 0.05 * WHEELBASE
"""The CoG configured this far forward (5 % of the wheelbase), m."""
FORWARD = [
    "--set",
    f"vehicle.cog_to_front_axle={LF + SHIFT}",
    "--set",
    f"vehicle.cog_to_rear_axle={LR - SHIFT}",
]


def _loads(share: float, n: int, ax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fx, fz) of a 1500 kg car, front share ``share`` plus m ax h / L (h 0.5 m, L 2.6 m)."""
    weight = 1500.0 * G
    transfer = 1500.0 * ax * 0.5 / 2.6
    front = share * weight - transfer
    rear = weight - front
    fz = np.column_stack([front / 2, front / 2, rear / 2, rear / 2])
    fx = np.column_stack([1500.0 * ax / 4] * 4)
    rng = np.random.default_rng(3)
    return fx, fz + rng.normal(0.0, 30.0, (n, 4))


def test_the_share_built_in_is_measured_and_braking_is_left_out() -> None:
    t = np.arange(0.0, 10.0, 0.001)
    ax = np.where((t > 4.0) & (t < 7.0), -6.0, 0.0)  # 3 s of braking at 0.6 g
    fx, fz = _loads(0.55, t.size, ax)
    split = measure_load_split(t, np.full(t.size, 20.0), fx, fz)
    assert split.determined and split.reason == ""
    assert split.front_share == pytest.approx(0.55, abs=1e-4)
    assert 3.9 < split.steady_s < 4.1  # 10 s - 3 s braking - 1.5 s before and after it
    everything = np.sum(fz[:, :2]) / np.sum(fz)
    assert everything - 0.55 > 0.02  # what a plain mean would have said


def test_braking_throughout_or_too_fast_is_not_determined() -> None:
    t = np.arange(0.0, 10.0, 0.001)
    fx, fz = _loads(0.55, t.size, np.full(t.size, -3.0))
    braking = measure_load_split(t, np.full(t.size, 20.0), fx, fz)
    assert not braking.determined and "needs 2 s" in braking.reason
    fx, fz = _loads(0.55, t.size, np.zeros(t.size))
    fast = measure_load_split(t, np.full(t.size, 50.0), fx, fz)  # 180 km/h: aero loads
    assert not fast.determined and fast.steady_s < MIN_STEADY_S
    no_loads = measure_load_split(t, np.full(t.size, 20.0), fx, np.full_like(fz, np.nan))
    assert not no_loads.determined and "Fz" in no_loads.reason


def test_the_advice_says_which_way_and_keeps_the_wheelbase() -> None:
    configured = LR / WHEELBASE
    assert split_advice(configured + 0.9 * NOTE_ABOVE, 5.0, LF, LR) == ""
    text = split_advice(configured + 0.04, 5.0, LF, LR)
    front, rear = map(
        float, re.search(r"front_axle: ([\d.]+), .*rear_axle: ([\d.]+)", text).groups()
    )
    assert front + rear == pytest.approx(WHEELBASE, abs=2e-3)
    assert rear / WHEELBASE == pytest.approx(configured + 0.04, abs=1e-3)
    assert "ahead of" in text
    assert "behind" in split_advice(configured - 0.04, 5.0, LF, LR)


def _replay(bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str):
    report = tmp_path / "report.json"
    assert (
        main([str(bag), "--params", str(PARAMS), "--quiet", "--report", str(report), *extra]) == 0
    )
    notes = [line for line in capsys.readouterr().err.splitlines() if "load_split" in line]
    return json.loads(report.read_text())["bags"][0], notes


@pytest.mark.parametrize("bag", [CIRCLE, LANE_CHANGE], ids=["circle", "lane_change"])
def test_the_sample_bags_carry_the_plants_load_split(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    entry, notes = _replay(bag, tmp_path, capsys)
    split = entry["load_split"]
    assert split["determined"] and split["steady_s"] > 5.0
    assert split["front_share"] == pytest.approx(_plant_front_share(), abs=0.002)
    assert notes == []


def test_a_cog_configured_forward_is_noted_and_the_advice_mends_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    right, _ = _replay(CIRCLE, tmp_path, capsys)
    wrong, notes = _replay(CIRCLE, tmp_path, capsys, *FORWARD)
    assert len(notes) == 1 and "ahead of where vehicle.cog_to_front_axle says" in notes[0]
    front, rear = map(
        float, re.search(r"front_axle: ([\d.]+), .*rear_axle: ([\d.]+)", notes[0]).groups()
    )
    assert rear / WHEELBASE == pytest.approx(_plant_front_share(), abs=0.003)
    advised, after = _replay(
        CIRCLE,
        tmp_path,
        capsys,
        "--set",
        f"vehicle.cog_to_front_axle={front}",
        "--set",
        f"vehicle.cog_to_rear_axle={rear}",
    )
    assert after == []
    rms = "sideslip_rms_deg"
    assert wrong[rms] > 5.0 * right[rms]
    assert advised[rms] <= 1.1 * right[rms]


def test_the_node_shows_the_share_and_the_same_hint() -> None:
    values = {
        **BMW,
        "vehicle.cog_to_front_axle": LF + SHIFT,
        "vehicle.cog_to_rear_axle": LR - SHIFT,
    }
    config = build_configuration(values)
    statistics = replay_bag(
        CIRCLE, config, pipeline_factory=lambda c: EstimationPipeline(c, recent_log_checks=True)
    ).statistics
    split = statistics.load_split
    assert split is not None and split.determined
    assert split.front_share == pytest.approx(_plant_front_share(), abs=0.003)
    hints = dict(statistics.log_hints)
    assert hints["load_split"] == split_advice(
        split.front_share, split.steady_s, LF + SHIFT, LR - SHIFT
    )
    statuses = DiagnosticsWindow().statuses(
        statistics, 1.0, (), {}, 0.05, robustness_settings(config), "vse", "vse"
    )
    _, name, message, _, shown = statuses[-1]
    assert name == "vse: filter" and hints["load_split"] in message
    assert float(dict(shown)["front_load_share"]) == pytest.approx(split.front_share, abs=1e-4)


def test_a_cog_set_live_as_advised_clears_the_hint() -> None:
    """The node's checks keep the share (the log's) and judge it against the CoG in use."""
    from vehicle_state_estimator.log_checks.recent import PERIOD_S, CheckedVehicle, RecentLogChecks
    from vehicle_state_estimator.signals import VehicleSignals

    checks = RecentLogChecks(CheckedVehicle(1.2, 1.5, 0.0, 1.5, 1.5, 2500.0))  # lr / L = 0.556
    zeros = np.zeros(4)
    loads = np.array([0.3, 0.3, 0.2, 0.2]) * 1500.0 * G  # the front axle carries 0.6
    for k in range(int(2.5 * PERIOD_S * 200)):
        checks.add(VehicleSignals(k / 200.0, 1e-3, 10.0, 0.0, zeros, zeros, zeros, loads))
    checks.finish()
    hints = dict(checks.hints())
    assert checks.load_split is not None
    assert checks.load_split.front_share == pytest.approx(0.6, abs=1e-9)
    match = re.search(r"front_axle: ([\d.]+), .*rear_axle: ([\d.]+)", hints["load_split"])
    front, rear = map(float, match.groups())
    assert (front, rear) == pytest.approx((1.08, 1.62), abs=1e-3)  # 0.4 / 0.6 of 2.7 m
    checks.configure(
        CheckedVehicle(front, rear, 0.0, 1.5, 1.5, 2500.0)
    )  # what a live parameter change does
    assert checks.hints() == []
