"""Shared simulated runs of the accuracy test plan (simulation/accuracy_suite.py).

Each (scenario, car) is simulated once per test session (``functools.cache``); each
(scenario, car, noise) bag is written once into ``.cache/accuracy_bags`` under the
repository (git-ignored), named by a hash of the run configuration, the noise model
and the source of ``vehicle_state_estimator/simulation`` -- so a changed simulator or
plan writes new bags and an unchanged one reuses them across sessions.
"""

from __future__ import annotations

import functools
import hashlib
import os
from dataclasses import replace
from pathlib import Path

from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, TEST_SEED, scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import SimulationConfig, SimulationResult, simulate
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / ".cache" / "accuracy_bags"
SIMULATION = ROOT / "vehicle_state_estimator" / "simulation"


@functools.cache
def run(scenario: str, car: str) -> SimulationResult:
    """The truth of ``scenario`` on ``car`` at the test seed."""
    return simulated(scenario_config(scenario, car, TEST_SEED))


@functools.cache
def simulated(config: SimulationConfig) -> SimulationResult:
    """The truth of ``config`` (simulated once per session)."""
    return simulate(config)


@functools.cache
def _source_hash() -> str:
    h = hashlib.sha1()
    for path in sorted(SIMULATION.glob("*.py")):
        h.update(path.read_bytes())
    return h.hexdigest()


@functools.cache
def bag(scenario: str, car: str, noise: str = "spec") -> Path:
    """The bag of ``scenario`` on ``car`` with the noise preset ``noise`` (written once)."""
    return config_bag(scenario_config(scenario, car, TEST_SEED), noise, f"{scenario}_{car}")


@functools.cache
def config_bag(config: SimulationConfig, noise: str, label: str) -> Path:
    """The bag of any run ``config`` with the noise preset ``noise`` (written once).

    ``label`` starts the file name; the rest is a hash of the run, the noise and the
    simulator's source.
    """
    key = f"{config!r}|{NOISE_PRESETS[noise]!r}|{_source_hash()}"
    name = f"{label}_{noise}_{hashlib.sha1(key.encode()).hexdigest()[:12]}.mcap"
    path = CACHE / name
    if not path.is_file():
        result = simulated(config)
        sensors = measure(result, result.config.seed, NOISE_PRESETS[noise])
        CACHE.mkdir(parents=True, exist_ok=True)
        tmp = CACHE / f".{name}.{os.getpid()}.mcap"
        write_bag(result, sensors, tmp)
        os.replace(tmp, path)
    return path


def bag_100hz(scenario: str, car: str) -> Path:
    """``scenario`` on ``car`` (test seed, published R) with every sensor at 100 Hz."""
    config = replace(SCENARIOS[scenario].config, vehicle=car, seed=TEST_SEED, rate_hz=100.0)
    return config_bag(config, "spec", f"{scenario}_{car}_100hz")
