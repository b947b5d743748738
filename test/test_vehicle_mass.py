"""The vehicle mass of the process model from the measured wheel loads (``mass_from_loads_time``).

A car heavier than its ``vehicle.mass`` (a passenger, fuel) leaves the filter a lateral
balance m Vx r = sum Fy that the measured forces do not close: on the sample 90 km/h
circle a mass 5 % high took the sideslip from 0.2 to 2.4 deg RMS with every step
valid. The bearings weigh the car (sum Fz = m g), so with ``mass_from_loads_time`` the
model takes its mass from them. Checked against the truth of the simulation (the
plant's mass, ``simulation.vehicles.estimator_parameters``, not the configured one):

- a ``vehicle.mass`` 5 % high or low no longer moves the circle's sideslip (within
  0.01 deg of the right mass's run), where without the loads' mass it is over 1 deg
  off;
- the mass in use (REPORT.json ``mass_kg``, the diagnostics' ``mass_kg``) is the
  plant's within 0.2 %, whatever ``vehicle.mass`` says; with the option off it is
  ``vehicle.mass``;
- ``vse-replay`` notes a ``vehicle.mass`` more than 2 % off the loads' with the value
  to set, and says nothing with the right one or with the option off;
- ``ukf.adaptation.vehicle_mass`` averages sum Fz / g (a running mean, then an
  exponential one of its time constant), skips steps without four loads or with a sum
  outside 0.5-2 times the configured weight, and returns the configured mass before
  its first sample and when off;
- the setting is range-checked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fault_cases import bag_items, diagnostic_ticks

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.batch import replay_bag_batch
from vehicle_state_estimator.replay.cli import main
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.vehicles import estimator_parameters
from vehicle_state_estimator.ukf import adaptation as ad

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = ROOT / "bags" / "circle_r100_90kmh.mcap"
CONFIGS = {
    "four_wheel": ROOT / "config" / "bmw_320i.yaml",
    "bicycle": ROOT / "config" / "bmw_320i_bicycle.yaml",
}
TRUE_MASS = estimator_parameters("bmw_320i").mass
"""The sample bags' car (the plant's whole mass, kg)."""


def _values(model: str, mass_factor: float, time_constant: float | None) -> dict[str, object]:
    values = load_yaml(CONFIGS[model])
    values["vehicle.mass"] = float(values["vehicle.mass"]) * mass_factor
    if time_constant is not None:
        values["mass_from_loads_time"] = time_constant
    return values


def _report(model: str, mass_factor: float, time_constant: float | None = None) -> dict:
    config = build_configuration(_values(model, mass_factor, time_constant))
    return replay_bag_batch(CIRCLE, config).report()


@pytest.mark.parametrize("model", sorted(CONFIGS))
def test_a_wrong_vehicle_mass_no_longer_moves_the_steady_sideslip(model: str) -> None:
    shipped = _report(model, 1.0)
    assert shipped["sideslip_rms_deg"] < 0.25
    for factor in (1.05, 0.95):
        wrong = _report(model, factor)
        assert abs(wrong["sideslip_rms_deg"] - shipped["sideslip_rms_deg"]) < 0.01, factor
        assert wrong["valid_steps"] == shipped["valid_steps"]
    # what the option prevents: the same 5 % with vehicle.mass in the balance
    assert _report(model, 1.05, 0.0)["sideslip_rms_deg"] > shipped["sideslip_rms_deg"] + 1.0


@pytest.mark.parametrize("model", sorted(CONFIGS))
def test_the_mass_in_use_is_the_plant_s(model: str) -> None:
    for factor in (1.0, 1.05):
        mass = _report(model, factor)["mass_kg"]
        assert mass == pytest.approx(TRUE_MASS, rel=0.002), factor
    off = _report(model, 1.05, 0.0)["mass_kg"]
    assert off == pytest.approx(1.05 * float(load_yaml(CONFIGS[model])["vehicle.mass"]))


def test_the_diagnostics_show_the_mass_in_use() -> None:
    """The node's path (EstimationPipeline, its filter status) shows the loads' mass."""
    config = build_configuration(_values("four_wheel", 1.05, None))
    assert replay_bag(CIRCLE, config).statistics.last_mass == pytest.approx(TRUE_MASS, rel=0.002)
    ticks = diagnostic_ticks("four_wheel", bag_items(config, CIRCLE), config=config)
    first, last = (
        next(v for _, n, _, _, v in t if n.endswith(": filter")) for t in (ticks[0], ticks[-1])
    )
    assert float(last["mass_kg"]) == pytest.approx(TRUE_MASS, rel=0.002)
    assert float(first["mass_kg"]) == pytest.approx(TRUE_MASS, rel=0.01)  # after 1 s


def _notes(capsys: pytest.CaptureFixture[str], *settings: str) -> list[str]:
    args = [str(CIRCLE), "--params", str(CONFIGS["four_wheel"]), "--quiet"]
    for setting in settings:
        args += ["--set", setting]
    assert main(args) == 0
    return [line for line in capsys.readouterr().err.splitlines() if "wheels carry" in line]


def test_replay_notes_a_vehicle_mass_the_loads_disagree_with(
    capsys: pytest.CaptureFixture[str],
) -> None:
    configured = float(load_yaml(CONFIGS["four_wheel"])["vehicle.mass"])
    heavy = f"vehicle.mass={0.95 * configured}"
    (note,) = _notes(capsys, heavy)
    assert f"the wheels carry {TRUE_MASS:.0f} kg, +5.3 % off vehicle.mass" in note
    assert f"set vehicle.mass: {TRUE_MASS:.0f}" in note
    assert _notes(capsys) == []
    assert _notes(capsys, heavy, "mass_from_loads_time=0") == []


def _loads(total: float) -> np.ndarray:
    return np.full(4, total / 4.0)


def test_the_average_of_the_load_sum() -> None:
    aux = np.zeros(ad.aux_size(7))
    g = ad.GRAVITY
    # off: the configured mass, nothing learnt
    assert ad.vehicle_mass(aux, _loads(1500.0 * g), 1400.0, 0.001, 0.0) == 1400.0
    assert aux[ad.A_MASS] == 0.0
    # before the first sample, and a step without four loads
    missing = _loads(1500.0 * g)
    missing[2] = np.nan
    assert ad.vehicle_mass(aux, missing, 1400.0, 0.001, 10.0) == 1400.0
    # the running mean of the first samples
    assert ad.vehicle_mass(aux, _loads(1500.0 * g), 1400.0, 0.001, 10.0) == pytest.approx(1500.0)
    assert ad.vehicle_mass(aux, _loads(1520.0 * g), 1400.0, 0.001, 10.0) == pytest.approx(1510.0)
    # sums outside 0.5-2 x the configured weight are skipped (a unit error, a dead wheel)
    for total in (3000.0 * g, 600.0 * g, np.nan):
        assert ad.vehicle_mass(aux, _loads(total), 1400.0, 0.001, 10.0) == pytest.approx(1510.0)
    # then an exponential mean of the time constant: 10 s of 1600 kg at 1 kHz moves it
    # by 1 - 1/e of the way (the running mean's weight 1/count ends after 10 s of steps)
    aux2 = np.zeros(ad.aux_size(7))
    for _ in range(20_000):
        ad.vehicle_mass(aux2, _loads(1500.0 * g), 1400.0, 0.001, 10.0)
    for _ in range(10_000):
        mass = ad.vehicle_mass(aux2, _loads(1600.0 * g), 1400.0, 0.001, 10.0)
    assert mass == pytest.approx(1600.0 - 100.0 * np.exp(-1.0), abs=0.2)
    # kept through a filter reset
    ad.aux_reset(aux2, 7)
    assert ad.vehicle_mass(aux2, missing, 1400.0, 0.001, 10.0) == pytest.approx(mass)


@pytest.mark.parametrize("value", [-1.0, 4000.0, float("nan")])
def test_the_setting_is_range_checked(value: float) -> None:
    with pytest.raises(ValueError, match="mass_from_loads_time"):
        build_configuration(_values("four_wheel", 1.0, value))
