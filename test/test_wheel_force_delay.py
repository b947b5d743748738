"""``wheel_force_delay`` end to end: forces derived from the low-passed IMU, as a logger
without load-sensing bearings publishes them (``simulation.sensors``, ``derived``).

One lane change of a test car (BMW 320i) at 100 Hz, the rate of the real log of the
accuracy issue, with derived and with bearing forces of the same run. Nothing was
chosen on this run: the delay is measured from the log (``log_checks.force_lag``) and
checked against the derivation's documented filter (a 10 Hz 2nd-order Butterworth,
group delay sqrt(2) / (2 pi 10 Hz) = 22.5 ms, and the yaw acceleration's backward
difference, half a sample more); the accuracy is against the plant's truth.
"""

from __future__ import annotations

import functools
import json
from dataclasses import replace
from pathlib import Path

import pytest

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.arrays import decode_bag, force_lag_of
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, scenario_config
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import SimulationResult, simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters
from vehicle_state_estimator.tune.force_delay import choose_force_delay

ROOT = Path(__file__).resolve().parents[1]
CAR = "bmw_320i"
SEED = 43
RATE_HZ = 100.0
FILTER_DELAY = NOISE_PRESETS["derived"].force_delay


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))


@functools.cache
def _run() -> SimulationResult:
    return simulate(replace(scenario_config("dlc", CAR, SEED), rate_hz=RATE_HZ))


@functools.cache
def _bag(noise: str, directory: str) -> Path:
    path = Path(directory) / f"dlc_{noise}.mcap"
    write_bag(_run(), measure(_run(), SEED, NOISE_PRESETS[noise]), path)
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    directory = str(tmp_path_factory.mktemp("delay_bags"))
    return {noise: _bag(noise, directory) for noise in ("derived", "spec")}


def _config(model: str, **extra):
    values = {
        **load_yaml(ROOT / f"config/{model}.yaml"),
        **estimator_parameters(CAR).parameter_values(),
        **extra,
    }
    return build_configuration(values)


def test_the_derived_forces_delay_is_measured_from_the_log(bags):
    lag = force_lag_of(decode_bag(bags["derived"], _config("bicycle")), _config("bicycle"))
    assert lag.determined, lag.reason
    assert FILTER_DELAY - 0.002 <= lag.delay_s <= FILTER_DELAY + 0.5 / RATE_HZ + 0.002
    assert lag.suggested_s == pytest.approx(lag.delay_s, abs=1e-4)
    # Bearing forces of the same run: no filter's delay (the plant's roll coupling
    # leaves a few ms, docs/accuracy.md).
    bearing = force_lag_of(decode_bag(bags["spec"], _config("bicycle")), _config("bicycle"))
    assert bearing.lag_s < 0.5 * FILTER_DELAY


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_the_measured_delay_halves_the_sideslip_error_of_derived_forces(bags, model):
    """Issue target: transients <= 0.15 deg; without the delay 0.21-0.22 deg here."""
    lag = force_lag_of(decode_bag(bags["derived"], _config(model)), _config(model))
    scenario = SCENARIOS["dlc"]
    plain = score(replay_bag(bags["derived"], _config(model)), scenario)
    aligned = score(
        replay_bag(bags["derived"], _config(model, wheel_force_delay=lag.suggested_s)), scenario
    )
    assert aligned.rms_deg <= 0.7 * plain.rms_deg
    assert aligned.rms_deg <= 0.15


def test_vse_tune_takes_a_delay_and_scores_a_small_lag(bags):
    """No truth used (``tune.force_delay``): a lag of 10 ms or more is taken, a 5-10 ms
    one (the bearing sample bag, 5.5 ms) is kept only if the innovation likelihood
    improves, which it does not."""
    config = _config("bicycle")
    chosen, choice = choose_force_delay([bags["derived"]], config, None, 1)
    assert choice.candidate_s is not None and choice.chosen_s == choice.candidate_s
    assert chosen.values["wheel_force_delay"] == choice.candidate_s
    assert "taken as the forces' delay" in choice.reason  # 10 ms or more: not scored
    sample = ROOT / "bags/dlc_80kmh.mcap"
    bmw = build_configuration(load_yaml(ROOT / "config/bmw_320i_bicycle.yaml"))
    kept, bearing = choose_force_delay([sample], bmw, None, 1)
    assert bearing.candidate_s is not None  # measured and tried ...
    assert bearing.score_candidate > bearing.score_configured
    assert bearing.chosen_s == 0.0 and kept.values["wheel_force_delay"] == 0.0  # ... refused


def test_vse_replay_replays_a_derived_force_bag_with_its_measured_delay(bags, tmp_path, capsys):
    from vehicle_state_estimator.replay.cli import main

    vehicle = [f"--set={k}={v}" for k, v in estimator_parameters(CAR).parameter_values().items()]
    common = [str(bags["derived"]), "--params", str(ROOT / "config/bicycle.yaml"), *vehicle]
    assert main([*common, "--report", str(tmp_path / "m.json"), "--quiet"]) == 0
    assert "replayed with wheel_force_delay 0.02" in capsys.readouterr().err
    assert main([*common, "--report", str(tmp_path / "k.json"), "--quiet", "--force-delay",
                 "keep"]) == 0  # fmt: skip
    assert "set wheel_force_delay: 0.02" in capsys.readouterr().err  # the hint only
    measured = json.loads((tmp_path / "m.json").read_text())["bags"][0]
    kept = json.loads((tmp_path / "k.json").read_text())["bags"][0]
    assert measured["wheel_force_delay"]["chosen_s"] == pytest.approx(FILTER_DELAY, abs=0.003)
    assert "wheel_force_delay" not in kept
    assert measured["sideslip_rms_deg"] <= 0.7 * kept["sideslip_rms_deg"]
    # a bearing bag: nothing changes, nothing said
    sample = [str(ROOT / "bags/dlc_80kmh.mcap"), "--params", str(ROOT / "config/bmw_320i.yaml")]
    assert main([*sample, "--report", str(tmp_path / "s.json"), "--quiet"]) == 0
    assert "wheel_force_delay" not in capsys.readouterr().err
    entry = json.loads((tmp_path / "s.json").read_text())["bags"][0]["wheel_force_delay"]
    assert entry["chosen_s"] == entry["configured_s"] == 0.0


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_a_delay_off_the_100_hz_grid_keeps_the_forces(bags, model):
    """18.7 ms (a newcomer's measured delay) puts every force sample 8.7 ms before the
    100 Hz steps, longer than the 5 ms the shipped 1 kHz expected_rate allows: every
    wheel was stale at every step (the NIS of one update of 2 rows), 0.24 / 0.23 deg.
    Fresh for 2.5 of the forces' observed periods, they are used (``step_assembler``)."""
    scenario = SCENARIOS["dlc"]
    plain = score(replay_bag(bags["derived"], _config(model)), scenario)
    run = replay_bag(bags["derived"], _config(model, wheel_force_delay=0.0187))
    assert run.report()["degraded_steps"] == 0
    assert score(run, scenario).rms_deg < plain.rms_deg  # measured 0.150 / 0.157 vs 0.19 / 0.20
