"""Issue-9 accuracy targets on cars and manoeuvres the defaults were not chosen on.

The generic configurations (config/four_wheel.yaml, config/bicycle.yaml) were chosen
on the Ford Escort (simulation.accuracy_suite.TUNING_CAR, tuning seed); these tests
replay the test plan on the BMW 320i and the VW Vanagon (test seed) with the generic
configuration plus each car's vehicle block, no velocity sensor, against the
independent multibody truth. The figures are in docs/accuracy.md (reproduced by
scripts/accuracy_table.py).

Which assertion is what (the bounds marked "guard" were set after seeing the test-car
figures, so they are regression guards, not independent targets):

- the issue's targets, asserted as the issue states them: transients <= 0.15 deg;
  steady phases <= 0.3 deg, and <= 40 % of the truth's RMS (four-wheel); near the
  limit <= 0.3 deg (both models); stiffness drift <= 20 % through the steady phase
  at constant speed; force noise x10 with a biased wheel: no stiffness at its clamp
  (step, circle, lane change);
- guards where a target is not met (docs/accuracy.md "Against the targets"):
  transient ratio <= 0.28 (target 0.15; reached <= 0.23); bicycle steady ratio,
  brake in a turn <= 0.65 (target 0.4; reached 0.53-0.60) and circles <= 0.5
  (reached 0.34-0.42); stiffness drift in a brake in a turn (speed falling, large
  Fx) <= 0.45 (target 0.2; reached 0.39); x10 noise <= max(2x clean, 0.45 deg)
  (target 2x; the steps reach 3.1x (four-wheel) and 4.0x (bicycle));
- guards against the previous configuration: steady step/circle below 0.55x (VW
  bicycle circle 0.52x), the limit below 0.8x, x10 noise below 0.6x.
"""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
from accuracy_support import bag

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, TEST_CARS
from vehicle_state_estimator.simulation.scoring import Score, score
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

ROOT = Path(__file__).resolve().parents[1]
GENERIC = {"four_wheel": ROOT / "config/four_wheel.yaml", "bicycle": ROOT / "config/bicycle.yaml"}
PREVIOUS = {
    "four_wheel": {
        "model": "four_wheel",
        "process_noise": [5.55e-5, 1e-13, 1.53e-6, *[1e-4] * 4, *[8.53e5] * 4],
    },
    "bicycle": {"model": "bicycle", "process_noise": [1e-12, 1.53e-7, 1.5e6, 1.1e6]},
}
"""The shipped BMW configurations before this work (SPEC model, tuned Q)."""
MODELS = ("four_wheel", "bicycle")
TRANSIENTS = [n for n, s in SCENARIOS.items() if s.kind == "transient"]
STEADY = [n for n, s in SCENARIOS.items() if s.kind == "steady"]
NOISY = ("step", "circle", "dlc")


@functools.cache
def result(scenario: str, car: str, model: str, noise: str = "spec", which: str = "after") -> Score:
    """Score of one replay (each computed once per session)."""
    base = load_yaml(GENERIC[model]) if which == "after" else PREVIOUS[model]
    config = build_configuration({**base, **estimator_parameters(car).parameter_values()})
    replay = replay_bag(bag(scenario, car, noise), config)
    return score(replay, SCENARIOS[scenario])


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("car", TEST_CARS)
@pytest.mark.parametrize("scenario", TRANSIENTS)
def test_transients(scenario, car, model):
    s = result(scenario, car, model)
    assert s.rms_deg <= 0.15  # the target
    assert s.ratio <= 0.28  # guard (issue target 0.15: not reached, docs/accuracy.md)
    assert s.stiffness_rel_rms <= 0.3  # guard


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("car", TEST_CARS)
@pytest.mark.parametrize("scenario", STEADY)
def test_steady_phases(scenario, car, model):
    s = result(scenario, car, model)
    assert s.steady_rms_deg <= 0.3  # the target
    if model == "four_wheel":
        assert s.steady_ratio <= 0.4  # the target
    else:  # guards: brake in a turn 0.53-0.60, circles 0.34-0.42 (docs/accuracy.md)
        assert s.steady_ratio <= {"brake_turn": 0.65, "circle": 0.5}.get(scenario, 0.4)
    assert s.stiffness_rel_rms <= (0.32 if scenario == "brake_turn" else 0.25)  # guard
    if scenario == "brake_turn":  # guard: braking drifts up to 0.39 (target 0.2)
        assert s.stiffness_drift <= 0.45
    else:
        assert s.stiffness_drift <= 0.2  # the target
    if scenario in ("step", "circle"):  # guard against the previous configuration
        previous = result(scenario, car, model, which="previous")
        assert s.steady_rms_deg < 0.55 * previous.steady_rms_deg


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("car", TEST_CARS)
def test_near_the_limit(car, model):
    s = result("limit", car, model)
    previous = result("limit", car, model, which="previous")
    assert s.rms_deg <= 0.3  # the target
    assert s.steady_rms_deg < 0.8 * previous.steady_rms_deg  # guard


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("car", TEST_CARS)
@pytest.mark.parametrize("scenario", NOISY)
def test_force_noise_x10_and_a_biased_wheel(scenario, car, model):
    noisy = result(scenario, car, model, "force10x_bias")
    clean = result(scenario, car, model)
    previous = result(scenario, car, model, "force10x_bias", "previous")
    # the target, no stiffness at its clamp: the limits are 2 and 80 1/rad
    # (~9 % and ~360 % of truth)
    assert 0.2 <= noisy.stiffness_ratio_min and noisy.stiffness_ratio_max <= 3.3
    assert noisy.rms_deg < 0.6 * previous.rms_deg  # guard
    assert noisy.rms_deg <= max(2.0 * clean.rms_deg, 0.45)  # guard (issue: 2x)


@pytest.mark.parametrize("car", TEST_CARS)
def test_transient_ratio_is_met_on_a_plant_without_camber_thrust(car, tmp_path):
    """The diagnosis of docs/accuracy.md: the transient ratio misses 15 % by camber thrust.

    The same lane change on the plant with its tyres' camber terms zeroed (everything
    else equal) meets the issue's 15 % and its 10 % stiffness error with both models,
    and cuts the sideslip error on the package's plant by at least 40 % (reached: 7-8 %
    against 17-21 %, 0.44-0.51x; stiffness 0.04 against 0.13-0.20).
    """
    from dataclasses import replace

    from vehicle_state_estimator.simulation.accuracy_suite import TEST_SEED, scenario_config
    from vehicle_state_estimator.simulation.bag import write_bag
    from vehicle_state_estimator.simulation.runner import simulate
    from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

    config = replace(scenario_config("dlc", car, TEST_SEED), camber_thrust=False)
    truth = simulate(config)
    path = tmp_path / "dlc_no_camber.mcap"
    write_bag(truth, measure(truth, TEST_SEED, NOISE_PRESETS["spec"]), path)
    for model in MODELS:
        base = load_yaml(GENERIC[model])
        cfg = build_configuration({**base, **estimator_parameters(car).parameter_values()})
        s = score(replay_bag(path, cfg), SCENARIOS["dlc"])
        assert s.ratio <= 0.15  # the target
        assert s.stiffness_rel_rms <= 0.10  # the target (reached 0.04)
        assert s.rms_deg <= 0.6 * result("dlc", car, model).rms_deg
