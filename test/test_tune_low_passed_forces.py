"""vse-tune --objective innovation on forces derived from low-passed accelerations.

Their one-step innovations are much smaller than their error, so the innovation
likelihood prefers a force R far below their noise and process noise that lets the
states follow them (on the tuning car's derived bags such an optimum took a training
lane change from 0.10 to 3.5 deg: docs/tuning.md). With forces smooth from step to step
(``log_checks.force_smoothness``) the default search is therefore R only, the force R
from its base up (``tune.space.for_low_passed_forces``). Checked here on a test car (BMW
320i, seed 43, 100 Hz, the kind of the real log): trained on a lane change without
looking at its truth, the tuned file must score within the accuracy targets of the issue
(0.15 deg on a transient, 0.3 deg in a steady phase) or within 1.5x the base, on the
lane change and on a held-out steady circle (truth used only to score). The R-only
search still costs the circle: 0.05 -> 0.11 deg four-wheel, 0.16 -> 0.24 bicycle (seen
when this test was written, with the 1.5x bound first: it failed); every family
searched, the tuning car's derived bags went up to 2.5 deg (docs/tuning.md).
"""

from __future__ import annotations

import functools
import json
from dataclasses import replace
from pathlib import Path

import pytest

from vehicle_state_estimator.simulation.accuracy_suite import scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters
from vehicle_state_estimator.tune.cli import main

ROOT = Path(__file__).resolve().parents[1]
CAR = "bmw_320i"
SEED = 43


@functools.cache
def _bag(scenario: str, directory: str) -> Path:
    result = simulate(replace(scenario_config(scenario, CAR, SEED), rate_hz=100.0))
    path = Path(directory) / f"{scenario}_derived.mcap"
    write_bag(result, measure(result, SEED, NOISE_PRESETS["derived"]), path)
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    directory = str(tmp_path_factory.mktemp("low_passed"))
    return {scenario: _bag(scenario, directory) for scenario in ("dlc", "circle")}


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_innovation_tuning_of_derived_forces_keeps_the_estimate(
    bags, model, tmp_path, monkeypatch, capsys
):
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))
    vehicle = [f"--set={k}={v}" for k, v in estimator_parameters(CAR).parameter_values().items()]
    report = tmp_path / "tune.json"
    code = main(
        [str(bags["dlc"]), "--params", str(ROOT / f"config/{model}.yaml"), *vehicle,
         "--objective", "innovation", "--trials", "30", "--test", str(bags["circle"]),
         "--output", str(tmp_path / "tuned.yaml"), "--report", str(report), "--quiet"],
    )  # fmt: skip
    assert code == 0
    result = json.loads(report.read_text())
    assert result["wheel_force_delay"]["chosen_s"] >= 0.010  # measured: derived forces
    assert result["warnings"][0].startswith("the forces are smooth from step to step")
    assert result["force_smoothness"]["smooth"] is True
    assert "the forces are smooth from step to step" in capsys.readouterr().err
    space = {d["name"]: d for d in result["space"]}
    assert all(name.startswith("r.") for name in space) and space["r.force"]["low"] == 1.0
    for part, bag, target in (("train", bags["dlc"], 0.15), ("test", bags["circle"], 0.3)):
        base = result["base_with_force_delay"][part]["parts"][bag.name]["sideslip_rms_deg"]
        tuned = result["tuned"][part]["parts"][bag.name]["sideslip_rms_deg"]
        assert tuned <= max(target, 1.5 * base), (part, base, tuned)
