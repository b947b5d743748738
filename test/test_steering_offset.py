"""Sensor zero errors: ``steering_offset``, ``yaw_rate_bias`` and the learnt steering offset.

A steering sensor whose zero is 0.3 deg off biases the sideslip by about as much
(docs/accuracy.md, "Sensor zero errors"). Checked here against the same run without
the error (same plant, seed and noise; ``simulation.sensors.NoiseModel``):

- the simulator adds ``steer_offset`` to the front road-wheel angles only and
  ``yaw_rate_offset`` to the gyro's yaw rate, nothing else;
- the configured ``steering_offset`` / ``yaw_rate_bias`` give the clean run's
  estimates back (to rounding, 1e-6 rad);
- learnt online (``steering_offset_learning_time``) on a 40 s road lap of a test car
  (BMW 320i, generic configuration and its vehicle block, bearing forces at 100 Hz),
  the offset comes out within 0.03 deg of the truth and the sideslip within 0.02 deg
  RMS of the clean run's (0.065 against 0.055), where without it the error is over
  2x the clean one (0.40); on the clean run the learnt offset stays within 0.02 deg
  of zero;
- ``vse-replay`` notes a learnt offset with the value to configure, and no offset on
  the clean bag;
- the settings are range-checked.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.cli import main as replay_main
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import LAPS, TEST_SEED
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import SimulationConfig, simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

CONFIG = Path(__file__).resolve().parents[1] / "config" / "four_wheel.yaml"
OFFSET = math.radians(0.3)
BIAS = math.radians(0.3)
CAR = "bmw_320i"
LAP = replace(LAPS["road_lap"].config, vehicle=CAR, rate_hz=100.0, duration=40.0, seed=TEST_SEED)


@pytest.fixture(scope="module")
def lap_bags(tmp_path_factory) -> dict[str, Path]:
    """The same 40 s lap of a test car, clean and with each zero error (bearings, 100 Hz)."""
    work = tmp_path_factory.mktemp("offsets")
    result = simulate(LAP)
    spec = NOISE_PRESETS["spec"]
    bags = {}
    for name, noise in (
        ("clean", spec),
        ("steer", replace(spec, steer_offset=OFFSET)),
        ("gyro", replace(spec, yaw_rate_offset=BIAS)),
    ):
        bags[name] = write_bag(result, measure(result, LAP.seed, noise), work / f"{name}.mcap")
    return bags


def _values(**extra: object) -> dict[str, object]:
    return {
        **load_yaml(CONFIG),
        **estimator_parameters(CAR).parameter_values(),
        "steering_offset_learning_time": 0.0,
        **extra,
    }


def test_the_simulator_offsets_only_what_it_says():
    result = simulate(SimulationConfig(maneuver="step", duration=2.0, rate_hz=100.0))
    spec = NOISE_PRESETS["spec"]
    clean = measure(result, 5, spec)
    off = measure(result, 5, replace(spec, steer_offset=0.01, yaw_rate_offset=0.002))
    np.testing.assert_allclose(off.steer[:, :2] - clean.steer[:, :2], 0.01, atol=1e-15)
    np.testing.assert_array_equal(off.steer[:, 2:], clean.steer[:, 2:])
    np.testing.assert_allclose(
        off.angular_velocity[:, 2] - clean.angular_velocity[:, 2], 0.002, atol=1e-15
    )
    np.testing.assert_array_equal(off.angular_velocity[:, :2], clean.angular_velocity[:, :2])
    for name in ("fy", "fx", "fz", "odometer_vx", "linear_acceleration"):
        np.testing.assert_array_equal(getattr(off, name), getattr(clean, name))


@pytest.mark.parametrize(("bag", "setting", "value"), [
    ("steer", "steering_offset", OFFSET),
    ("gyro", "yaw_rate_bias", BIAS),
])  # fmt: skip
def test_a_configured_zero_error_gives_the_clean_run_back(lap_bags, bag, setting, value):
    clean = replay_bag(lap_bags["clean"], build_configuration(_values()))
    raw = replay_bag(lap_bags[bag], build_configuration(_values()))
    fixed = replay_bag(lap_bags[bag], build_configuration(_values(**{setting: value})))
    beta = clean.estimates["sideslip"]
    # rounding of (d + o) - o, grown over 40 s of adaptation: ~1e-8 rad
    assert np.max(np.abs(fixed.estimates["sideslip"] - beta)) < 1e-6
    assert np.max(np.abs(raw.estimates["sideslip"] - beta)) > 1e-3  # the error matters
    expected = value if setting == "steering_offset" else 0.0
    np.testing.assert_allclose(fixed.estimates["steering_offset"], expected, atol=1e-15)


def test_the_steering_offset_is_learnt_on_a_lap(lap_bags):
    scenario = LAPS["road_lap"]
    learn = _values(steering_offset_learning_time=30.0)
    clean = score(replay_bag(lap_bags["clean"], build_configuration(_values())), scenario)
    raw = score(replay_bag(lap_bags["steer"], build_configuration(_values())), scenario)
    learnt_run = replay_bag(lap_bags["steer"], build_configuration(learn))
    learnt = score(learnt_run, scenario)
    assert raw.rms_deg > 2.0 * clean.rms_deg
    assert learnt.rms_deg < clean.rms_deg + 0.02
    offset = learnt_run.estimates["steering_offset"]
    assert abs(math.degrees(offset[-1]) - 0.3) < 0.03
    assert learnt_run.report()["steering_offset_deg"] == pytest.approx(math.degrees(offset[-1]))
    on_clean = replay_bag(lap_bags["clean"], build_configuration(learn)).estimates
    assert np.max(np.abs(np.degrees(on_clean["steering_offset"]))) < 0.02


def test_vse_replay_notes_the_learnt_offset(lap_bags, tmp_path, capsys):
    params = tmp_path / "params.yaml"
    params.write_text(
        yaml.safe_dump(
            {"vehicle_state_estimator": {"ros__parameters": _values(
                steering_offset_learning_time=30.0)}}
        )
    )  # fmt: skip
    for bag, noted in (("steer", True), ("clean", False)):
        rc = replay_main([str(lap_bags[bag]), "--params", str(params), "--quiet"])
        err = capsys.readouterr().err
        assert rc == 0, err
        assert ("set steering_offset: 0.0052" in err) is noted, err


@pytest.mark.parametrize(("name", "bad"), [
    ("steering_offset", 0.06), ("steering_offset", float("nan")), ("yaw_rate_bias", -0.2),
    ("steering_offset_learning_time", -1.0), ("steering_offset_learning_time", 4000.0),
])  # fmt: skip
def test_the_settings_are_range_checked(name, bad):
    with pytest.raises(ValueError, match=name):
        build_configuration({name: bad})
