"""Wheel-force zero errors: each wheel's Fy offset learnt while driving straight.

A load-sensing bearing whose Fy reads 300 N off (``simulation.sensors`` preset
``fy_bias``) costs a test car's road lap degrees of sideslip (docs/accuracy.md,
"Wheel-force zero errors"). Checked here:

- the learner (``ukf.adaptation.learn_lateral_force_offsets``) on constructed signals
  whose offsets are known: it recovers a 300 N offset on one wheel within 15 N and
  leaves the other wheels within 5 N of zero; it takes nothing off before 2 s of
  straight driving, nothing from a turn, nothing while the steering moves (the forces
  lead the yaw rate there), nothing from a missing force, and it is all zeros when off;
- a healthy car's straight-line forces (tens of N) are left alone: an offset of 40 N is
  taken off at under a tenth of it;
- on a 40 s road lap of a test car (BMW 320i, generic configuration and its vehicle
  block, bearing forces at 100 Hz) with the front-left Fy 300 N off, the offset comes
  out within 50 N (340 N: the plant's own straight-line force on that wheel adds some
  tens of N) and the sideslip within 0.05 deg RMS of the clean run's (0.093 against
  0.055), where without the learner it is over 3x the clean one (0.297); on the clean
  run no offset above 40 N is taken off and the sideslip is within 0.01 deg of the
  learner off (0.055 both);
- REPORT.json carries the offsets in use and ``vse-replay`` notes a large one, with
  the ``lateral_force_offsets`` setting that corrects a log's start;
- the configured ``lateral_force_offsets`` (the bag's known +300 N) give the clean
  run's estimates back with the learner off (to rounding), and with it on the learner
  finds nothing more to take off and the note stays silent;
- the settings are range-checked.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fault_cases import bag_items, diagnostic_ticks

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.cli import force_offset_note
from vehicle_state_estimator.replay.run import ReplayResult, replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import LAPS, TEST_SEED
from vehicle_state_estimator.simulation.bag import write_bag
from vehicle_state_estimator.simulation.runner import simulate
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.vehicles import estimator_parameters
from vehicle_state_estimator.ukf import adaptation as ad

CONFIG = Path(__file__).resolve().parents[1] / "config" / "four_wheel.yaml"
CAR = "bmw_320i"
LAP = replace(LAPS["road_lap"].config, vehicle=CAR, rate_hz=100.0, duration=40.0, seed=TEST_SEED)
MASS, LF, LR = 1300.0, 1.2, 1.4
LOADS = np.array([3500.0, 3500.0, 2875.0, 2875.0])
LEARN = 30.0
DT = 1e-3


def _drive(
    seconds: float,
    offsets: np.ndarray,
    yaw_rate: float = 0.0,
    steer_rate: float = 0.0,
    speed: float = 25.0,
    missing_fy: bool = False,
    learning_time: float = LEARN,
    aux: np.ndarray | None = None,
    seed: int = 3,
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Feed the learner ``seconds`` of constructed 1 kHz samples; (aux, last offsets, history).

    The measured Fy is the steady balance of ``yaw_rate`` (each axle's m r Vx l_other / L
    shared by load) plus ``offsets`` plus white noise (80 N, the published R); the gyro
    carries 0.0316 rad/s of noise; the front wheels steer at ``steer_rate`` rad/s.
    """
    rng = np.random.default_rng(seed)
    aux = np.zeros(ad.aux_size(6)) if aux is None else aux
    out = np.zeros(4)
    history = []
    ay = yaw_rate * speed
    axle = np.array([MASS * ay * LR, MASS * ay * LR, MASS * ay * LF, MASS * ay * LF]) / (LF + LR)
    balance = axle * 0.5
    for k in range(int(round(seconds / DT))):
        fy = balance + offsets + rng.normal(0.0, 80.0, 4)
        if missing_fy:
            fy[1] = math.nan
        angle = 0.01 + steer_rate * k * DT
        steer = np.array([angle, angle, 0.0, 0.0])
        r = yaw_rate + rng.normal(0.0, 0.0316)
        ad.learn_lateral_force_offsets(
            aux, fy, LOADS, steer, r, speed, MASS, LF, LR, DT, learning_time, out
        )
        history.append(out.copy())
    return aux, out, history


BIASED = np.array([300.0, 0.0, 0.0, 0.0])
TAKEN_OFF = 300.0 / (1.0 + (ad.FORCE_OFFSET_KNEE / 300.0) ** 8)
"""What of a learnt 300 N the learner takes off (its knee keeps healthy forces)."""


def test_a_biased_wheel_is_learnt_while_driving_straight() -> None:
    _, out, history = _drive(6.0, BIASED)
    assert abs(out[0] - TAKEN_OFF) < 15.0
    assert np.max(np.abs(out[1:])) < 5.0
    # nothing before the dwell (0.3 s) and 2 s of straight driving learnt
    assert np.all(np.array(history[:2200]) == 0.0)
    assert abs(history[2400][0] - TAKEN_OFF) < 30.0


def test_nothing_is_learnt_in_a_turn_or_while_steering() -> None:
    _, turning, _ = _drive(6.0, BIASED, yaw_rate=0.2)  # 5 m/s^2
    assert np.all(turning == 0.0)
    _, steering, _ = _drive(6.0, BIASED, steer_rate=0.05)  # 3 deg/s at the wheels
    assert np.all(steering == 0.0)


def test_a_gentle_bend_is_taken_for_its_balance_not_an_offset() -> None:
    # 0.02 rad/s at 25 m/s (0.05 g): the forces carry the bend's balance, no offset
    _, out, _ = _drive(6.0, np.zeros(4), yaw_rate=0.0195)
    assert np.max(np.abs(out)) < 5.0


def test_healthy_straight_line_forces_are_left_alone() -> None:
    _, out, _ = _drive(6.0, np.array([40.0, -40.0, 25.0, -25.0]))
    assert np.max(np.abs(out)) < 0.1 * 40.0
    assert np.all(np.isfinite(out))


def test_a_missing_force_or_the_learner_off_takes_nothing() -> None:
    _, out, _ = _drive(4.0, BIASED, missing_fy=True)
    assert np.all(out == 0.0)
    _, off, _ = _drive(4.0, BIASED, learning_time=0.0)
    assert np.all(off == 0.0)
    # learnt, then a force missing: the offsets in use stay, finite
    aux, learnt, _ = _drive(4.0, BIASED)
    _, kept, _ = _drive(0.5, BIASED, missing_fy=True, aux=aux)
    assert np.array_equal(kept, learnt)


def test_the_setting_is_range_checked() -> None:
    settings = build_configuration(load_yaml(CONFIG)).filter
    for bad in (-1.0, 4000.0, math.nan):
        with pytest.raises(ValueError, match="lateral_force_offset_learning_time"):
            replace(settings, lateral_force_offset_learning_time=bad)
        with pytest.raises(ValueError, match="lateral_force_offset_learning_time"):
            build_configuration({**load_yaml(CONFIG), "lateral_force_offset_learning_time": bad})


@pytest.mark.parametrize("bad", [[300.0, 0.0, 0.0], [4000.0, 0.0, 0.0, 0.0],
                                 [math.nan, 0.0, 0.0, 0.0], "300"])  # fmt: skip
def test_the_configured_offsets_are_checked(bad: object) -> None:
    with pytest.raises(ValueError, match="lateral_force_offsets"):
        build_configuration({**load_yaml(CONFIG), "lateral_force_offsets": bad})
    settings = build_configuration({**load_yaml(CONFIG), "lateral_force_offsets": []}).filter
    assert settings.lateral_force_offsets == (0.0, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def lap_bags(tmp_path_factory) -> dict[str, Path]:
    """The same 40 s lap of a test car, clean and with the front-left Fy 300 N off."""
    work = tmp_path_factory.mktemp("force_offsets")
    result = simulate(LAP)
    bags = {}
    for name in ("spec", "fy_bias"):
        bags[name] = write_bag(
            result, measure(result, LAP.seed, NOISE_PRESETS[name]), work / f"{name}.mcap"
        )
    return bags


def _values(learning_time: float | None, offsets: list[float] | None = None) -> dict[str, object]:
    values = {**load_yaml(CONFIG), **estimator_parameters(CAR).parameter_values()}
    if learning_time is not None:
        values["lateral_force_offset_learning_time"] = learning_time
    if offsets is not None:
        values["lateral_force_offsets"] = offsets
    return values


def _lap_run(
    bag: Path, learning_time: float | None, offsets: list[float] | None = None
) -> tuple[float, np.ndarray, ReplayResult]:
    result = replay_bag(bag, build_configuration(_values(learning_time, offsets)))
    offsets = result.estimates["lateral_force_offset"]
    last = offsets[np.isfinite(offsets[:, 0])][-1]
    return score(result, LAPS["road_lap"]).rms_deg, last, result


def test_a_biased_bearing_on_a_road_lap(lap_bags: dict[str, Path]) -> None:
    clean, clean_offsets, clean_result = _lap_run(lap_bags["spec"], None)
    clean_off, _, _ = _lap_run(lap_bags["spec"], 0.0)
    biased, offsets, result = _lap_run(lap_bags["fy_bias"], None)
    biased_off, _, _ = _lap_run(lap_bags["fy_bias"], 0.0)
    assert biased_off > 3.0 * clean
    assert abs(offsets[0] - TAKEN_OFF) < 50.0
    assert biased < clean + 0.05
    assert biased < 0.4 * biased_off
    assert np.max(np.abs(clean_offsets)) < 40.0
    assert abs(clean - clean_off) < 0.01
    report = result.report()
    assert report["lateral_force_offsets_n"]["front_left"] == pytest.approx(offsets[0])
    note = force_offset_note(report)
    assert "front_left" in note
    assert f"set lateral_force_offsets: [{offsets[0]:.0f}, " in note
    assert force_offset_note(clean_result.report()) == ""
    # the node's path: the pipeline's statistics and the filter diagnostics
    assert result.statistics.last_lateral_force_offsets == pytest.approx(tuple(offsets))
    config = build_configuration(_values(None))
    ticks = diagnostic_ticks("four_wheel", bag_items(config, lap_bags["fy_bias"]), config=config)
    last = next(v for _, n, _, _, v in ticks[-1] if n.endswith(": filter"))
    assert float(last["fy_offset_fl_n"]) == pytest.approx(offsets[0], abs=1.0)


def test_a_configured_offset_gives_the_clean_run_back(lap_bags: dict[str, Path]) -> None:
    known = [float(v) for v in NOISE_PRESETS["fy_bias"].fy_bias]  # the bag's own error
    _, _, clean = _lap_run(lap_bags["spec"], 0.0)
    _, _, raw = _lap_run(lap_bags["fy_bias"], 0.0)
    _, used, fixed = _lap_run(lap_bags["fy_bias"], 0.0, known)
    beta = clean.estimates["sideslip"]
    # rounding of (Fy + o) - o, grown over 40 s of adaptation
    assert np.max(np.abs(fixed.estimates["sideslip"] - beta)) < 1e-6
    assert np.max(np.abs(raw.estimates["sideslip"] - beta)) > 1e-3  # the error matters
    np.testing.assert_array_equal(used, known)
    # with the learner on as shipped: nothing more taken off, no note
    rms, used, result = _lap_run(lap_bags["fy_bias"], None, known)
    clean_rms, _, _ = _lap_run(lap_bags["spec"], None)
    assert np.max(np.abs(used - np.array(known))) < 40.0
    assert abs(rms - clean_rms) < 0.01
    assert force_offset_note(result.report(), tuple(known)) == ""
    assert "front_left" in force_offset_note(result.report())  # against none configured
