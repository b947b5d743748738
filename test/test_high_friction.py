"""A car above the prior friction: the ``HIGH_FRICTION`` runs (mu 1.4, 1.2 g).

- the simulator's ``cog_height`` (``vse-simulate --cog-height``) sets the plant's
  sprung-mass CoG height, is recorded in the bag's metadata and is refused outside its
  range;
- the 1.2 g sweep on the test cars (test seed) with forces derived from the IMU at
  100 Hz (the kind of the accuracy issue's real log), replayed with their filter
  delay as ``vse-replay`` measures it, both generic configurations with the default
  prior ``tyre_friction`` 1.0: the run reaches more than 1.1 g and the sideslip RMS
  meets the issue's near-the-limit target of 0.3 deg (BMW 0.127 / 0.164, VW 0.117 /
  0.153 deg; the derived loads use the lowered car's CoG, which the simulated logger
  did not until this release: then 0.173 / 0.240 and 0.350 / 0.219);
- the derived wheel loads follow the lowered car's load transfer.
  Bearing forces on the same runs score 0.6-1.9 deg (docs/accuracy.md, "Above the
  prior friction"); nothing is asserted for them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from accuracy_support import config_bag, simulated
from mcap.reader import make_reader
from test_accuracy_targets import GENERIC

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import (
    HIGH_FRICTION,
    HIGH_FRICTION_COG_HEIGHT,
    TEST_CARS,
    TEST_SEED,
)
from vehicle_state_estimator.simulation.cli import main as simulate_main
from vehicle_state_estimator.simulation.runner import SimulationConfig
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters, plant_parameters

MODELS = ("four_wheel", "bicycle")
DERIVATION_DELAY = round(NOISE_PRESETS["derived"].force_delay, 4)
"""Group delay of the simulated logger's force derivation filter, 22.5 ms (as
``scripts/high_friction_table.py`` replays it)."""


def test_cog_height_sets_the_plants_and_is_range_checked():
    car = plant_parameters("bmw_320i")
    own = car.h_s
    assert own > 0.4
    lowered = plant_parameters("bmw_320i", cog_height=0.35)
    assert lowered.h_s == 0.35
    # the whole car's CoG moves with the sprung mass: m h_cg = m_s h_s + the unsprung
    assert lowered.h_cg == pytest.approx(car.h_cg + car.m_s / car.m * (0.35 - own), rel=1e-12)
    assert plant_parameters("bmw_320i", cog_height=0.0).h_s == own
    assert plant_parameters("bmw_320i", cog_height=0.0).h_cg == car.h_cg
    for bad in (-0.1, 0.05, 3.0):
        with pytest.raises(ValueError, match="cog_height"):
            SimulationConfig(cog_height=bad).validate()


def sweep_config(car: str) -> SimulationConfig:
    config = replace(HIGH_FRICTION["sweep"].config, vehicle=car, seed=TEST_SEED, rate_hz=100.0)
    assert config.cog_height == HIGH_FRICTION_COG_HEIGHT
    return config


def sweep_bag(car: str):
    return config_bag(sweep_config(car), "derived", f"high_friction_sweep_{car}")


def test_derived_loads_follow_the_lowered_car():
    """The logger's load transfer uses the run's CoG, not the parameter set's.

    Above 1 g on the sweep, the derived lateral load transfer (right minus left, both
    axles) is within 30 % of the plant's (0.82 here: the logger's static formula
    leaves out the roll centres); with the parameter set's CoG it would be 1.4x.
    """
    result = simulated(sweep_config("bmw_320i"))
    sensors = measure(result, result.config.seed, NOISE_PRESETS["derived"])
    high = np.abs(result.ay) > 9.81
    assert high.sum() > 100
    plant = result.fz[high][:, [1, 3]].sum(axis=1) - result.fz[high][:, [0, 2]].sum(axis=1)
    derived = sensors.fz[high][:, [1, 3]].sum(axis=1) - sensors.fz[high][:, [0, 2]].sum(axis=1)
    assert 0.7 < derived.mean() / plant.mean() < 1.3


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("car", TEST_CARS)
def test_the_1g2_sweep_with_derived_forces(car, model):
    values = {
        **load_yaml(GENERIC[model]),
        **estimator_parameters(car).parameter_values(),
        "wheel_force_delay": DERIVATION_DELAY,
    }
    result = replay_bag(sweep_bag(car), build_configuration(values))
    assert not result.report()["diverged"]
    assert np.max(np.abs(result.lateral_acceleration)) / 9.81 > 1.1  # above the prior mu
    s = score(result, HIGH_FRICTION["sweep"])
    assert s.rms_deg <= 0.3, s  # the near-the-limit target


def test_cli_cog_height(tmp_path, capsys):
    out = tmp_path / "h.mcap"
    args = ["--maneuver", "sine", "--duration", "1.0", "--rate-hz", "200", "--mu", "1.4"]
    assert simulate_main([*args, "--cog-height", "0.35", "--output", str(out)]) == 0
    with open(out, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}["vse_simulation"]
    assert meta["cog_height"] == "0.35"
    assert simulate_main([*args, "--cog-height", "0.05", "--output", str(tmp_path / "x.mcap")])
    assert "cog_height" in capsys.readouterr().err
