"""The yaw inertia the wheel forces imply (``log_checks.yaw_inertia``) against the configured one.

Independent truth: the commonroad BMW 320i's own yaw inertia ``I_z`` (the plant's
parameter set, read from ``vehiclemodels``), and synthetic logs whose forces are built
to satisfy Iz dr/dt = M with a known Iz. Checked:

- synthetic: Iz within 1 %, including the moment of a left/right Fx difference (the
  track terms: without them a log whose drive difference gives a tenth of the yaw
  moment reads 0.9 of Iz); a log without yaw
  transients is not determined, with the reason;
- the sample lane changes and sine: Iz within 1 % of the plant's; the circles are not
  determined; with the BMW's vehicle block ``vse-replay`` has no note;
- with Iz configured at 0.7 of the plant's the lane change scores > 1.5x worse, the note
  gives the plant's Iz within 1 %, and a replay set as advised scores within 2 % of the
  right vehicle block, with no note;
- live: the node's recent log checks give the same hint and ``/diagnostics`` shows the
  value; Iz set as advised (a live parameter change reconfigures the checks) clears it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

from vehicle_state_estimator.diagnostics import DiagnosticsWindow
from vehicle_state_estimator.log_checks.recent import CheckedVehicle
from vehicle_state_estimator.log_checks.yaw_inertia import (
    NOTE_ABOVE,
    inertia_advice,
    measure_yaw_inertia,
)
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.pipeline import EstimationPipeline
from vehicle_state_estimator.replay.cli import main
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.robustness import robustness_settings

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags"
LANE_CHANGE = BAGS / "dlc_80kmh.mcap"
PARAMS = ROOT / "config" / "bmw_320i.yaml"
PLANT_IZ = float(parameters_vehicle2().I_z)
WRONG_IZ = 0.7 * PLANT_IZ
RATE = 1000.0
LF, LR, TRACK, IZ = 1.2, 1.5, 1.6, 2500.0


def _yaw_log(seconds: float = 20.0, excited: bool = True, seed: int = 5):
    """Stamps, noisy yaw rate, steer, Fx, Fy of a car whose tyres give M = IZ dr/dt."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    t = np.arange(n) / RATE
    sos = butter(2, 1.5, fs=RATE, output="sos")

    def smooth(scale: float) -> np.ndarray:
        return scale * sosfiltfilt(sos, rng.normal(size=n)) / 0.03

    r = smooth(0.3 if excited else 0.002)
    steer = np.zeros((n, 4))
    steer[:, 0] = steer[:, 1] = smooth(0.03)
    fx = np.zeros((n, 4))
    # a left/right drive difference (torque vectoring) that gives a tenth of the yaw moment
    diff = -0.1 * IZ * np.gradient(r, 1.0 / RATE) / TRACK
    fx[:, 0], fx[:, 1] = 200.0 + diff, 200.0 - diff
    fyf = smooth(2000.0)
    fy = np.zeros((n, 4))
    fy[:, 0] = fy[:, 1] = fyf / 2
    d = steer[:, 0]
    front = LF * np.sum(fx[:, :2] * np.sin(d)[:, None] + fy[:, :2] * np.cos(d)[:, None], axis=1)
    track = -0.5 * TRACK * ((fx[:, 0] - fx[:, 1]) * np.cos(d) - (fy[:, 0] - fy[:, 1]) * np.sin(d))
    rear = (front + track - IZ * np.gradient(r, 1.0 / RATE)) / LR  # -lr Fyr closes M
    fy[:, 2] = fy[:, 3] = rear / 2
    fy += rng.normal(0.0, 80.0, (n, 4))
    return t, r + rng.normal(0.0, 0.03, n), steer, fx, fy


def test_a_known_inertia_is_measured_with_the_track_terms() -> None:
    inertia = measure_yaw_inertia(*_yaw_log(), LF, LR, TRACK, TRACK)
    assert inertia.determined, inertia.reason
    assert inertia.value == pytest.approx(IZ, rel=0.01)
    assert inertia.correlation > 0.99
    without_tracks = measure_yaw_inertia(*_yaw_log(), LF, LR, 0.0, 0.0)
    assert without_tracks.value == pytest.approx(0.9 * IZ, rel=0.02)  # the Fx moment left out


def test_a_log_without_yaw_transients_is_not_determined() -> None:
    steady = measure_yaw_inertia(*_yaw_log(excited=False), LF, LR, TRACK, TRACK)
    assert not steady.determined and "yaw excitation" in steady.reason
    assert steady.advice(IZ) == ""
    nothing = np.full((100, 4), np.nan)
    empty = measure_yaw_inertia(
        np.arange(100.0), np.zeros(100), nothing, nothing, nothing, LF, LR, TRACK, TRACK
    )
    assert not empty.determined and empty.report()["value"] is None


def test_the_advice_gives_the_value_beyond_the_threshold_only() -> None:
    assert inertia_advice((1.0 + 0.9 * NOTE_ABOVE) * IZ, 0.999, IZ) == ""
    assert inertia_advice((1.0 - 0.9 * NOTE_ABOVE) * IZ, 0.999, IZ) == ""
    text = inertia_advice(1.2 * IZ, 0.999, IZ)
    assert f"vehicle.yaw_inertia: {1.2 * IZ:.0f}" in text and "17 % below it" in text
    assert "25 % above it" in inertia_advice(0.8 * IZ, 0.999, IZ)


def _replay(bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str):
    report = tmp_path / "report.json"
    assert (
        main([str(bag), "--params", str(PARAMS), "--quiet", "--report", str(report), *extra]) == 0
    )
    notes = [line for line in capsys.readouterr().err.splitlines() if "yaw_inertia" in line]
    return json.loads(report.read_text())["bags"][0], notes


@pytest.mark.parametrize(
    "bag", ["dlc_75kmh", "dlc_80kmh", "dlc_mu05_64kmh", "sine_80kmh", "circle_r100_95kmh"]
)
def test_the_sample_bags_carry_the_plants_inertia(
    bag: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    entry, notes = _replay(BAGS / f"{bag}.mcap", tmp_path, capsys)
    inertia = entry["yaw_inertia"]
    if bag.startswith("circle"):
        assert not inertia["determined"] and "yaw excitation" in inertia["reason"]
    else:
        assert inertia["determined"] and inertia["correlation"] > 0.999
        assert inertia["value"] == pytest.approx(PLANT_IZ, rel=0.01)
    assert notes == []


def test_an_inertia_configured_low_is_noted_and_the_advice_mends_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    right, _ = _replay(LANE_CHANGE, tmp_path, capsys)
    wrong, notes = _replay(
        LANE_CHANGE, tmp_path, capsys, "--set", f"vehicle.yaw_inertia={WRONG_IZ}"
    )
    assert len(notes) == 1 and "30 % below it" in notes[0]
    advised_iz = float(re.search(r"vehicle.yaw_inertia: (\d+)", notes[0]).group(1))
    assert advised_iz == pytest.approx(PLANT_IZ, rel=0.01)
    advised, after = _replay(
        LANE_CHANGE, tmp_path, capsys, "--set", f"vehicle.yaw_inertia={advised_iz}"
    )
    assert after == []
    rms = "sideslip_rms_deg"
    assert wrong[rms] > 1.5 * right[rms]
    assert advised[rms] <= 1.02 * right[rms]


def test_the_node_shows_the_inertia_and_the_same_hint_and_a_live_change_clears_it() -> None:
    config = build_configuration({**load_yaml(PARAMS), "vehicle.yaw_inertia": WRONG_IZ})
    pipelines: list[EstimationPipeline] = []

    def factory(c):
        pipelines.append(EstimationPipeline(c, recent_log_checks=True))
        return pipelines[-1]

    statistics = replay_bag(LANE_CHANGE, config, pipeline_factory=factory).statistics
    inertia = statistics.yaw_inertia
    assert inertia is not None and inertia.determined
    assert inertia.value == pytest.approx(PLANT_IZ, rel=0.02)
    hints = dict(statistics.log_hints)
    assert hints["yaw_inertia"] == inertia.advice(WRONG_IZ) != ""
    statuses = DiagnosticsWindow().statuses(
        statistics, 1.0, (), {}, 0.05, robustness_settings(config), "vse", "vse"
    )
    _, name, message, _, shown = statuses[-1]
    assert name == "vse: filter" and hints["yaw_inertia"] in message
    assert float(dict(shown)["yaw_inertia_from_forces"]) == pytest.approx(inertia.value, abs=1.0)
    checks = pipelines[0]._log_checks
    assert checks is not None
    vehicle = config.filter.vehicle
    checks.configure(
        CheckedVehicle(
            vehicle.cog_to_front_axle,
            vehicle.cog_to_rear_axle,
            0.0,
            vehicle.track_front,
            vehicle.track_rear,
            round(inertia.value),
        )
    )  # what a live parameter change to the advised value does
    assert dict(checks.hints()).get("yaw_inertia") is None
