"""Smooth (low-passed) against white-noise wheel forces, and what vse-tune does with it.

The lag-1 correlation of the increments of a smooth signal plus white noise tends to
-1/2 (``log_checks.force_smoothness``); forces derived from low-passed accelerations
give a positive one. Only for those does the innovation search leave Q out. A step
steer with bearing forces measures a 20.5 ms force lag on its first half (the body's
roll coupling): Q is searched there, and the cost of the delay is said.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, sosfilt

from vehicle_state_estimator.log_checks.force_smoothness import (
    combined,
    increment_correlation,
    measure_force_smoothness,
)
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.arrays import decode_bag
from vehicle_state_estimator.simulation.accuracy_suite import scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.cli import main as simulate_main
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.tune.cli import main

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config/bmw_320i.yaml"
CAR = "bmw_320i"
SEED = 43


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))


def test_white_noise_and_low_passed_noise_are_told_apart() -> None:
    rng = np.random.default_rng(5)
    t = np.arange(20000) * 1e-3
    signal = 3000.0 * np.sin(2 * np.pi * 0.5 * t)
    noisy = signal + rng.normal(0.0, 50.0, t.size)
    assert increment_correlation(noisy) == pytest.approx(-0.5, abs=0.03)
    sos = butter(2, 10.0, fs=1000.0, output="sos")
    low_passed = sosfilt(sos, noisy)
    assert increment_correlation(low_passed) > 0.5
    four = np.column_stack([noisy, noisy[::-1], noisy, noisy])
    assert not measure_force_smoothness(four).smooth
    assert measure_force_smoothness(np.column_stack([low_passed] * 4)).smooth
    # NaN gaps are skipped, not propagated; a constant force cannot be judged
    gappy = noisy.copy()
    gappy[::7] = np.nan
    assert increment_correlation(gappy) == pytest.approx(-0.5, abs=0.05)
    flat = measure_force_smoothness(np.full((500, 4), 100.0))
    assert math.isnan(flat.correlation) and not flat.smooth
    assert flat.report() == {"increment_correlation": None, "smooth": False}
    assert combined([flat, measure_force_smoothness(four)]).smooth is False


@functools.cache
def _bag(scenario: str, noise: str, rate_hz: float, directory: str) -> Path:
    result = simulate(replace(scenario_config(scenario, CAR, SEED), rate_hz=rate_hz))
    path = Path(directory) / f"{scenario}_{noise}_{rate_hz:.0f}.mcap"
    write_bag(result, measure(result, SEED, NOISE_PRESETS[noise]), path)
    return path


@pytest.mark.parametrize("rate_hz", [100.0, 1000.0])
def test_simulated_bearing_forces_are_not_smooth_and_derived_ones_are(
    rate_hz: float, tmp_path_factory
) -> None:
    directory = str(tmp_path_factory.mktemp("smooth"))
    config = build_configuration(load_yaml(CONFIG))
    measured = {
        noise: measure_force_smoothness(
            decode_bag(_bag("dlc", noise, rate_hz, directory), config).fy
        )
        for noise in ("spec", "force10x_bias", "derived")
    }
    assert measured["spec"].correlation < -0.2 and not measured["spec"].smooth
    assert measured["force10x_bias"].correlation < -0.2
    assert measured["derived"].correlation > 0.3 and measured["derived"].smooth


def test_vse_tune_on_a_bearing_step_steer_searches_q_and_says_the_delay_cost(tmp_path) -> None:
    """The newcomer's case: ``vse-simulate --maneuver step --speed-kmh 80`` (0.8 g,
    bearing forces), tuned with ``--split 0.5``: its first half measures a 20.5 ms lag,
    taken (10 ms or more), which raises the base's training NLL. Before: Q was not
    searched ("the forces are low-passed") and nothing said the base got worse."""
    bag = tmp_path / "step.mcap"
    assert simulate_main(["--maneuver", "step", "--speed-kmh", "80", "--output", str(bag)]) == 0
    report = tmp_path / "TUNE.json"
    argv = [str(bag), "--params", str(CONFIG), "--objective", "innovation", "--trials", "2"]
    argv += ["--split", "0.5", "--output", str(tmp_path / "T.yaml"), "--report", str(report)]
    assert main(argv) == 0
    result = json.loads(report.read_text())
    assert result["force_smoothness"]["smooth"] is False
    assert result["force_smoothness"]["increment_correlation"] < -0.3
    assert result["wheel_force_delay"]["chosen_s"] >= 0.010
    own = result["base"]["train"]["score"]
    delayed = result["base_with_force_delay"]["train"]["score"]
    assert delayed > own
    (warning,) = [w for w in result["warnings"] if "raises the base's training score" in w]
    assert f"({own:.6g} -> {delayed:.6g}, innovation)" in warning
    searched = {d["name"] for d in result["space"]}
    assert {"q.lateral", "q.yaw_rate", "q.stiffness"} <= searched
    assert not any("smooth from step to step" in w for w in result["warnings"])
