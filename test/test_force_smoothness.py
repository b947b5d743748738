"""Smooth (low-passed) against white-noise wheel forces, and what vse-tune does with it.

The lag-1 correlation of the increments of a smooth signal plus white noise tends to
-1/2 (``log_checks.force_smoothness``); forces derived from low-passed accelerations
give a positive one. A step steer with bearing forces (the simulator's configured
noise) measures a 20.5 ms force lag on its first half, from the body's roll coupling,
not a sensor delay: vse-tune must score that lag before taking it, and search Q.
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

from vehicle_state_estimator.log_checks.force_lag import ForceLag
from vehicle_state_estimator.log_checks.force_smoothness import (
    combined,
    increment_correlation,
    measure_force_smoothness,
)
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.arrays import decode_bag
from vehicle_state_estimator.replay.delay_choice import choose_force_delay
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


def _lag(ms: float) -> ForceLag:
    return ForceLag(ms * 1e-3, 0.997, True, "", 0.0)


def test_a_lag_of_forces_that_are_not_smooth_is_scored() -> None:
    config = build_configuration(load_yaml(CONFIG))
    bags = [Path("a.mcap")]
    scores: list[float] = []

    def score(cfg) -> float:
        scores.append(cfg.values["wheel_force_delay"])
        return 1.0 + cfg.values["wheel_force_delay"]  # the delay makes it worse

    taken, choice = choose_force_delay(bags, config, lambda *_: _lag(20.5), score, "x", 0.005)
    assert taken.values["wheel_force_delay"] == 0.0205 and scores == []  # trusted: not scored
    kept, choice = choose_force_delay(
        bags, config, lambda *_: _lag(20.5), score, "x", 0.005, trusted=False
    )
    assert scores == [0.0, 0.0205] and kept.values["wheel_force_delay"] == 0.0
    assert "scored because the forces are not smooth" in choice.reason
    unscored, choice = choose_force_delay(
        bags, config, lambda *_: _lag(20.5), None, "none", 0.010, trusted=False
    )
    assert unscored is config and "not used without a score" in choice.reason


def test_vse_tune_scores_the_lag_of_a_bearing_step_steer_and_searches_q(tmp_path) -> None:
    """The newcomer's case: ``vse-simulate --maneuver step --speed-kmh 80`` (0.8 g,
    bearing forces), tuned with ``--split 0.5``: its first half measures a 20.5 ms lag."""
    bag = tmp_path / "step.mcap"
    assert simulate_main(["--maneuver", "step", "--speed-kmh", "80", "--output", str(bag)]) == 0
    report = tmp_path / "TUNE.json"
    argv = [str(bag), "--params", str(CONFIG), "--objective", "innovation", "--trials", "2"]
    argv += ["--split", "0.5", "--output", str(tmp_path / "T.yaml"), "--report", str(report)]
    assert main(argv) == 0
    result = json.loads(report.read_text())
    assert result["force_smoothness"]["smooth"] is False
    delay = result["wheel_force_delay"]
    assert delay["candidate_s"] >= 0.010  # a lag that used to be taken without a score
    assert delay["score_candidate"] > delay["score_configured"]  # scored: it raises the NLL
    assert delay["chosen_s"] == 0.0 and "base_with_force_delay" not in result
    searched = {d["name"] for d in result["space"]}
    assert {"q.lateral", "q.yaw_rate", "q.stiffness"} <= searched
    assert not any("smooth from step to step" in w for w in result["warnings"])
