"""Shared simulated runs of the accuracy test plan (simulation/accuracy_suite.py).

Each (scenario, car) is simulated once per test session (``functools.cache``), and
each (scenario, car, noise) bag is written once into one session directory.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

from vehicle_state_estimator.simulation.accuracy_suite import TEST_SEED, scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import SimulationResult, simulate
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure


@functools.cache
def run(scenario: str, car: str) -> SimulationResult:
    """The truth of ``scenario`` on ``car`` at the test seed."""
    return simulate(scenario_config(scenario, car, TEST_SEED))


@functools.cache
def _bag_dir() -> Path:
    return Path(tempfile.mkdtemp(prefix="vse_accuracy_bags_"))


@functools.cache
def bag(scenario: str, car: str, noise: str = "spec") -> Path:
    """The bag of ``scenario`` on ``car`` with the noise preset ``noise`` (written once)."""
    result = run(scenario, car)
    sensors = measure(result, result.config.seed, NOISE_PRESETS[noise])
    return write_bag(result, sensors, _bag_dir() / f"{scenario}_{car}_{noise}.mcap")
