"""Accuracy on the sample bags (independent multibody truth), the thresholds of issue 5.

The Q/R of config/bmw_320i*.yaml were tuned on other seeds and speeds (scripts/tune.py),
not on these bags.
"""

from pathlib import Path

import pytest

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags"
CONFIGS = {
    "four_wheel": ROOT / "config/bmw_320i.yaml",
    "bicycle": ROOT / "config/bmw_320i_bicycle.yaml",
}
MANOEUVRES = {
    # bag: (max sideslip RMS deg, max RMS / truth RMS)
    "sine_80kmh": (0.30, 0.25),
    "dlc_75kmh": (0.30, 0.25),
    "dlc_80kmh": (0.30, 0.25),
    "dlc_mu05_64kmh": (0.45, 0.25),
}
CIRCLES = ("circle_r100_90kmh", "circle_r100_95kmh")


def _replay(bag: str, model: str, measure_velocity: bool = False) -> dict:
    values = load_yaml(CONFIGS[model])
    values["measure_velocity"] = measure_velocity
    report = replay_bag(BAGS / f"{bag}.mcap", build_configuration(values)).report()
    assert report["steps"] > 5000 and report["held_steps"] == 0
    assert report["rejected_messages"] == 0
    return report


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
@pytest.mark.parametrize("bag", sorted(MANOEUVRES))
def test_sideslip_accuracy_on_manoeuvres(bag, model):
    max_deg, max_ratio = MANOEUVRES[bag]
    report = _replay(bag, model)
    assert report["sideslip_truth_rms_deg"] > 0.3, "the manoeuvre must excite sideslip"
    assert report["sideslip_rms_deg"] <= max_deg
    assert report["sideslip_rms_ratio"] <= max_ratio
    for tyre, error in report["cornering_stiffness"].items():
        assert error["samples"] > 100, tyre
        assert error["relative_rms"] < 0.3, tyre


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
@pytest.mark.parametrize("bag", CIRCLES)
def test_velocity_variant_on_steady_circles(bag, model):
    report = _replay(bag, model, measure_velocity=True)
    assert report["sideslip_truth_rms_deg"] > 0.5
    assert report["sideslip_rms_deg"] <= 0.3
    for tyre, error in report["cornering_stiffness"].items():
        assert error["relative_rms"] < 0.15, tyre
