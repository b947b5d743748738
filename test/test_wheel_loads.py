"""Wheel loads that cannot be the car's (``robustness.implausible_loads``).

A logger without load measurement may fill Fz with 0; the load-aware models would
then give every tyre zero stiffness and the filter would publish a sideslip 4.7 deg
RMS off on ``bags/dlc_80kmh.mcap``, every step looking valid. The pipeline gives the
models no loads instead (they use the static ones) and flags every such step degraded.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from bag_edits import rewrite

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.batch import replay_bag_batch
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.robustness import LOAD_SUM_RANGE, implausible_loads

ROOT = Path(__file__).resolve().parents[1]
WEIGHT = 1500.0 * 9.81
CONFIGS = {"four_wheel": "bmw_320i.yaml", "bicycle": "bmw_320i_bicycle.yaml"}


@pytest.mark.parametrize(
    "fz",
    [
        [3700.0, 3700.0, 3650.0, 3650.0],  # static
        [0.0, 7400.0, 0.0, 7300.0],  # two wheels lifted
        [9000.0, 9000.0, 9000.0, 9000.0],  # kerb strike / downforce, 2.4 m g
        [3700.0, math.nan, 3650.0, math.nan],  # two missing: the rest scaled to four
        [0.0, math.nan, math.nan, math.nan],  # one present: nothing to judge
    ],
)
def test_loads_a_car_can_have_pass(fz):
    assert implausible_loads(np.array(fz), WEIGHT) == ""


@pytest.mark.parametrize(
    "fz",
    [
        [0.0, 0.0, 0.0, 0.0],  # not measured
        [3.7, 3.7, 3.65, 3.65],  # kN
        [0.0, 0.0, 1000.0, math.nan],  # 3 present, scaled to four: 0.09 m g
        [1.25e4, 1.25e4, 1.25e4, 1.25e4],  # 3.4 m g
    ],
)
def test_loads_no_car_can_have_are_named(fz):
    values = np.array(fz)
    total = np.nansum(values) * 4 / np.count_nonzero(np.isfinite(values))
    assert not LOAD_SUM_RANGE[0] * WEIGHT <= total <= LOAD_SUM_RANGE[1] * WEIGHT
    assert implausible_loads(values, WEIGHT).startswith("wheel loads implausible")


def _zero_loads(topic, t, message):
    if topic.startswith("/wheel_forces/"):
        message.wrench.force.z = 0.0
    return 0, message


@pytest.fixture(scope="module")
def zero_load_bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("loads") / "dlc_80kmh_fz0.mcap"
    rewrite(ROOT / "bags/dlc_80kmh.mcap", path, 8.0, _zero_loads)
    return path


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_zero_loads_fall_back_to_the_static_loads(zero_load_bag, model, tmp_path, monkeypatch):
    """Sideslip against the bag's truth: within 25 % of the run with the measured loads
    (0.100 vs 0.088 deg four-wheel, 0.079 vs 0.080 bicycle when written), every step
    degraded with the reason; the batch path agrees."""
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))
    config = build_configuration(load_yaml(ROOT / "config" / CONFIGS[model]))
    measured = replay_bag(ROOT / "bags/dlc_80kmh.mcap", config).report()
    result = replay_bag(zero_load_bag, config)
    report = result.report()
    assert report["sideslip_rms_deg"] <= 1.25 * measured["sideslip_rms_deg"]
    assert report["valid_steps"] == 0
    assert report["degraded"]["wheel loads implausible"] == report["steps"]
    replay_bag_batch(zero_load_bag, config)  # decodes and caches
    batch = replay_bag_batch(zero_load_bag, config)
    assert batch.report()["replay_path"] == "batch (cached arrays)"
    assert np.allclose(batch.estimates["sideslip"], result.estimates["sideslip"], atol=1e-9)
