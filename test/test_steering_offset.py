"""Sensor zero errors: ``steering_offset``, ``yaw_rate_bias`` and their learnt parts.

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
- the yaw-rate bias learnt online (``yaw_rate_bias_learning_time``) on the same lap
  with the gyro 0.3 deg/s off comes out within 0.05 deg/s of the truth (0.308) and
  the sideslip within 0.01 deg RMS of the clean run's (0.055 against 0.055; 0.145 not
  learnt); on the clean run it ends within 0.05 deg/s of zero (0.019) and costs the
  sideslip nothing (0.053);
- the bias learner (``ukf.adaptation``) takes straight running's yaw rate for the
  bias, not a gentle bend's (below 0.02 g), and nothing from pauses of the lateral
  force shorter than its dwell (a lane change's zero crossings), from a yaw rate
  beyond its bound or through a gyro outage;
- the node's filter diagnostics carry the offset and bias in use (``steering_offset_deg``,
  ``yaw_rate_bias_deg_s``), those of the replay at the same step;
- ``vse-replay`` notes a learnt offset or bias with the value to configure, and
  neither on the clean bag;
- the settings are range-checked.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from fault_cases import bag_items, configuration, diagnostic_ticks

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.cli import main as replay_main
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import LAPS, TEST_SEED
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import SimulationConfig, simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters
from vehicle_state_estimator.ukf import adaptation as ad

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
        "yaw_rate_bias_learning_time": 0.0,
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
    expected = value if setting == "yaw_rate_bias" else 0.0
    np.testing.assert_allclose(fixed.estimates["yaw_rate_bias"], expected, atol=1e-15)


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


def test_the_yaw_rate_bias_is_learnt_on_a_lap(lap_bags):
    scenario = LAPS["road_lap"]
    learn = _values(steering_offset_learning_time=30.0, yaw_rate_bias_learning_time=30.0)
    keep = _values(steering_offset_learning_time=30.0)
    clean = score(replay_bag(lap_bags["clean"], build_configuration(keep)), scenario)
    raw = score(replay_bag(lap_bags["gyro"], build_configuration(keep)), scenario)
    learnt_run = replay_bag(lap_bags["gyro"], build_configuration(learn))
    learnt = score(learnt_run, scenario)
    assert raw.rms_deg > 2.0 * clean.rms_deg
    assert learnt.rms_deg < clean.rms_deg + 0.01
    bias = learnt_run.estimates["yaw_rate_bias"]
    assert abs(math.degrees(bias[-1]) - 0.3) < 0.05
    assert learnt_run.report()["yaw_rate_bias_deg_s"] == pytest.approx(math.degrees(bias[-1]))
    on_clean_run = replay_bag(lap_bags["clean"], build_configuration(learn))
    assert abs(math.degrees(on_clean_run.estimates["yaw_rate_bias"][-1])) < 0.05
    assert score(on_clean_run, scenario).rms_deg < clean.rms_deg + 0.01


SPEED = 25.0
"""m/s, of the bias learner's unit tests."""


def _learnt_bias(yaw_rate: np.ndarray, force_ratio: np.ndarray, dt: float = 0.001) -> float:
    """The bias learnt over samples of r (rad/s) and sum Fy / sum Fz on both axles."""
    aux = np.zeros(ad.aux_size(10))
    fz = np.full(4, 4000.0)
    bias = math.nan
    for r, ratio in zip(yaw_rate, force_ratio, strict=True):
        t, dwell, ay = ad.free_rolling_time(aux, np.full(4, ratio * 4000.0), fz, SPEED, dt)
        bias = ad.learn_yaw_rate_bias(aux, t, dwell, ay, float(r), SPEED, dt, 30.0)
    return bias


def test_the_bias_learner_takes_straight_running_only():
    rng = np.random.default_rng(3)
    time = np.arange(0.0, 10.0, 0.001)
    noise = 0.01 * rng.standard_normal(time.size)  # rad/s, white at 1 kHz
    straight = _learnt_bias(0.005 + noise, 0.005 * rng.standard_normal(time.size))
    # 9.7 s learnt (after the 0.3 s dwell): a mean with a standard error of
    # sqrt(1e-4 * 1e-3 / 9.7) = 1e-4, shrunk by 9.7 / (9.7 + 1e-7 / 0.005^2) = 0.9996
    assert straight == pytest.approx(0.005, abs=4e-4)
    assert _learnt_bias(noise, np.zeros(time.size)) == pytest.approx(0.0, abs=4e-4)
    # a bend of 0.015 g (under the 0.02 g of free rolling): its yaw rate ay / Vx is not
    # taken for a bias
    bend = 0.015 * 9.81 / SPEED
    curved = _learnt_bias(bend + 0.005 + noise, np.full(time.size, 0.015))
    assert curved == pytest.approx(0.005, abs=4e-4)
    # turning at 0.02 rad/s (under the sample bound) with pauses of no lateral force,
    # as the low-passed forces of a lane change pass zero: 0.4 s pauses (0.25 s below
    # 0.02 g once low-passed) are shorter than the dwell and teach nothing, 2 s pauses
    # are taken for straight running
    turning = np.full(time.size, 0.02) + noise
    short = np.where(time % 2.0 >= 1.6, 0.0, 0.1)
    long = np.where(time % 3.0 >= 1.0, 0.0, 0.1)
    assert _learnt_bias(turning, short) == 0.0
    assert _learnt_bias(turning, long) == pytest.approx(0.02, abs=1e-3)
    # straight running with the gyro missing (NaN) after 1 s: nothing learnt from the
    # stale low-pass after that
    outage = np.where(time < 1.0, 0.005 + noise, np.nan)
    learnt_before = _learnt_bias(outage[time < 1.0], np.zeros(int(np.sum(time < 1.0))))
    assert _learnt_bias(outage, np.zeros(time.size)) == learnt_before
    # free rolling, but a yaw rate no gyro bias has (2.9 deg/s: a fault or a slow turn)
    assert _learnt_bias(0.05 + noise, np.zeros(time.size)) == 0.0


def test_the_diagnostics_carry_the_offset_and_bias_in_use(lap_bags):
    shipped = configuration("four_wheel")  # the BMW's: the steering offset learnt
    assert shipped.filter.steering_offset_learning_time > 0.0
    config = replace(shipped, filter=replace(shipped.filter, yaw_rate_bias_learning_time=30.0))
    ticks = diagnostic_ticks("four_wheel", bag_items(config, lap_bags["gyro"]), config=config)
    last = next(v for _, name, _, _, v in ticks[-1] if name.endswith(": filter"))
    steps = int(last["steps"])
    estimates = replay_bag(lap_bags["gyro"], config).estimates
    for key, column in (("yaw_rate_bias_deg_s", "yaw_rate_bias"),
                        ("steering_offset_deg", "steering_offset")):  # fmt: skip
        values = estimates[column][:steps]
        expected = math.degrees(values[np.isfinite(values)][-1])
        assert float(last[key]) == pytest.approx(expected, abs=6e-4), key
    assert float(last["yaw_rate_bias_deg_s"]) == pytest.approx(0.3, abs=0.05)
    assert abs(float(last["steering_offset_deg"])) < 0.05


def test_vse_replay_notes_the_learnt_offset_and_bias(lap_bags, tmp_path, capsys):
    params = tmp_path / "params.yaml"
    params.write_text(
        yaml.safe_dump(
            {"vehicle_state_estimator": {"ros__parameters": _values(
                steering_offset_learning_time=30.0, yaw_rate_bias_learning_time=30.0)}}
        )
    )  # fmt: skip
    for bag, steer, gyro in (("steer", True, False), ("gyro", False, True),
                             ("clean", False, False)):  # fmt: skip
        rc = replay_main([str(lap_bags[bag]), "--params", str(params), "--quiet"])
        err = capsys.readouterr().err
        assert rc == 0, err
        assert ("set steering_offset: 0.0052" in err) is steer, err
        assert ("set yaw_rate_bias: 0.005" in err) is gyro, err


@pytest.mark.parametrize(("name", "bad"), [
    ("steering_offset", 0.06), ("steering_offset", float("nan")), ("yaw_rate_bias", -0.2),
    ("steering_offset_learning_time", -1.0), ("steering_offset_learning_time", 4000.0),
    ("yaw_rate_bias_learning_time", -1.0), ("yaw_rate_bias_learning_time", math.inf),
])  # fmt: skip
def test_the_settings_are_range_checked(name, bad):
    with pytest.raises(ValueError, match=name):
        build_configuration({name: bad})
