"""The ``derived`` noise preset: wheel forces computed from the noisy IMU (simulation.sensors).

A log without load-sensing bearings publishes tyre forces derived from measured
accelerations and yaw rate. These tests simulate one small run (BMW 320i, a test car,
sine steer at 80 km/h, 200 Hz, 6 s) and check the variant against the plant's own
truth, independently of the derivation code: the published lateral forces balance
the plant's m ay (low-passed as documented) up to the accelerometer's noise and
offset; the wheel loads carry the car's weight and follow the plant's loads; the
other signals are the same seed's ``spec`` signals.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, lfilter

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import SimulationResult, simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, SensorData, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

ROOT = Path(__file__).resolve().parents[1]
CAR = "bmw_320i"
SEED = 31
RATE_HZ = 200.0
DERIVED = NOISE_PRESETS["derived"]


@functools.cache
def run() -> SimulationResult:
    """The small sine run (truth)."""
    config = replace(scenario_config("sine", CAR, SEED), rate_hz=RATE_HZ, duration=6.0)
    return simulate(config)


@functools.cache
def derived() -> SensorData:
    return measure(run(), SEED, DERIVED)


def _low_pass(x: np.ndarray) -> np.ndarray:
    """The documented 2nd-order Butterworth at ``derived_cutoff_hz``, from rest on x[0]."""
    b, a = butter(2, DERIVED.derived_cutoff_hz / (0.5 * RATE_HZ))
    return x[0] + lfilter(b, a, x - x[0])


def test_lateral_forces_balance_the_plants_lateral_acceleration():
    """(Fy_FL + Fy_FR) cos(delta) + Fy_RL + Fy_RR = m ay: the plant's ay low-passed, plus
    the accelerometer offset (mean) and its low-passed white noise (spread)."""
    r, d = run(), derived()
    m = estimator_parameters(CAR).mass
    delta = 0.5 * (d.steer[:, 0] + d.steer[:, 1])
    total = (d.fy[:, 0] + d.fy[:, 1]) * np.cos(delta) + d.fy[:, 2] + d.fy[:, 3]
    error = total / m - _low_pass(r.ay)
    # noise-equivalent bandwidth of a 2nd-order Butterworth: pi/4 / sin(pi/4) fc
    bandwidth = math.pi / 4.0 / math.sin(math.pi / 4.0) * DERIVED.derived_cutoff_hz
    expected_std = DERIVED.accelerometer * math.sqrt(bandwidth / (0.5 * RATE_HZ))
    assert np.mean(error) == pytest.approx(DERIVED.accelerometer_offset[1], abs=0.05)
    assert np.std(error) == pytest.approx(expected_std, rel=0.25)
    # the derived forces are not the truth plus white noise: the raw residual is much
    # larger than the SPEC's per-wheel sigma would make it
    assert np.std(d.fy - r.fy) > 1.5 * NOISE_PRESETS["spec"].force


def test_wheel_loads_carry_the_weight_and_follow_the_plant():
    r, d = run(), derived()
    m = estimator_parameters(CAR).mass
    assert np.allclose(d.fz.sum(axis=1), m * 9.81, rtol=1e-9)
    for left, right in ((0, 1), (2, 3)):
        # axle load: static + longitudinal transfer, within 5 % of the plant's
        axle, axle_truth = d.fz[:, left] + d.fz[:, right], r.fz[:, left] + r.fz[:, right]
        assert np.mean(axle) == pytest.approx(np.mean(axle_truth), rel=0.05)
        # lateral transfer follows the plant's (its size is the split assumption's:
        # shared by static axle load, the plant's roll not modelled)
        transfer = d.fz[:, right] - d.fz[:, left]
        transfer_truth = r.fz[:, right] - r.fz[:, left]
        assert np.corrcoef(transfer, transfer_truth)[0, 1] > 0.95
    # REP-103: a left turn (ay > 0) loads the right wheels, in the plant and here
    left_turn = r.ay > 2.0
    assert np.all(d.fz[left_turn, 1] > d.fz[left_turn, 0])
    assert np.all(r.fz[left_turn, 1] > r.fz[left_turn, 0])


def test_other_signals_are_the_spec_runs_and_the_seed_decides():
    r, d = run(), derived()
    spec = measure(r, SEED, NOISE_PRESETS["spec"])
    for name in ("angular_velocity", "odometer_vx", "steer", "velocity"):
        assert np.array_equal(getattr(d, name), getattr(spec, name)), name
    again = measure(r, SEED, DERIVED)
    assert np.array_equal(again.fy, d.fy) and np.array_equal(again.fz, d.fz)
    assert not np.array_equal(measure(r, SEED + 1, DERIVED).fy, d.fy)


def test_bag_metadata_names_the_variant(tmp_path):
    from mcap.reader import make_reader

    path = write_bag(run(), derived(), tmp_path / "derived.mcap")
    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}["vse_simulation"]
    assert meta["noise_forces"] == "derived"
    assert meta["noise_accelerometer_offset"] == "(0.0, 0.1, 0.0)"


def test_shipped_four_wheel_config_beats_always_zero_on_the_small_run(tmp_path):
    """config/four_wheel.yaml + the BMW's vehicle block on the derived bag: finite, and
    its sideslip RMS below the truth's RMS (the always-zero answer), on this short
    200 Hz sine. The 1 kHz runs of the test cars, where the configurations without the
    adaptive R's colour factor did not beat zero, are in test_adaptive_noise_colour."""
    path = write_bag(run(), derived(), tmp_path / "derived.mcap")
    values = {
        **load_yaml(ROOT / "config/four_wheel.yaml"),
        **estimator_parameters(CAR).parameter_values(),
    }
    s = score(replay_bag(path, build_configuration(values)), SCENARIOS["sine"])
    assert math.isfinite(s.rms_deg)
    assert s.ratio < 1.0
