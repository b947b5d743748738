"""A wheel's wrong Fy calibration (``wheel_force_check``): found, its axle dropped, never
raised on agreeing wheels.

Without the check, a mirrored front-left Fy on ``bags/dlc_80kmh.mcap`` (from 1 s to 6 s)
took the bicycle filter's sideslip 8.5 deg off and a doubled one the four-wheel filter's
15 deg, every step valid. The unit tests drive the check with forces whose truth is
known (both wheels of an axle at one normalised force mu, the loads moved by the
lateral load transfer); the pipeline tests inject the faults into the sample bag; the
false-alarm tests run the commonroad plant (cars and seeds the thresholds were not
chosen on: they were chosen on the Ford at the tuning seed).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from bag_edits import rewrite
from fault_cases import FL, Fault, _in, bag_items, compare, diagnostic_ticks, rebuilt, stamp_ns
from fault_cases import run as run_pipeline

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.batch import replay_bag_batch
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.robustness import check_configuration
from vehicle_state_estimator.wheel_force_check import WheelForceCheck

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "dlc_80kmh.mcap"
CONFIGS = {"four_wheel": "bmw_320i.yaml", "bicycle": "bmw_320i_bicycle.yaml"}
GAIN = 1.8
"""max_wheel_force_gain of the shipped configurations."""


def forces(
    rate: float,
    seconds: float = 8.0,
    amplitude: float = 0.4,
    noise: float = 80.0,
    left_scale: float = 1.0,
    fault_from: float = 2.0,
    left_bias: float = 0.0,
    seed: int = 3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 0.5 Hz slalom: time (s), Fy and Fz (N, FL FR RL RR) with sample noise ``noise``.

    Every tyre at mu = amplitude sin(pi t) of its load; the loads move by 0.6 mu of the
    static ones (lateral load transfer), so the forces of an axle differ by up to 1.6x
    while their normalised forces agree. From ``fault_from`` the front-left Fy is
    multiplied by ``left_scale``; ``left_bias`` N is added to it throughout.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / rate)
    mu = amplitude * np.sin(np.pi * t)
    static = np.array([3500.0, 3500.0, 3000.0, 3000.0])
    side = np.array([-1.0, 1.0, -1.0, 1.0])  # a left turn loads the right wheels
    fz = static * (1.0 + 0.6 * np.outer(mu, side))
    fy = mu[:, None] * fz
    fy += rng.normal(0.0, noise, fy.shape)
    fz += rng.normal(0.0, noise, fz.shape)
    fy[:, 0] += left_bias
    fy[t >= fault_from, 0] *= left_scale
    return t, fy, fz


def verdicts(check: WheelForceCheck, t: np.ndarray, fy: np.ndarray, fz: np.ndarray) -> list:
    """(time, axles suspect) of every sample."""
    dt = float(t[1] - t[0])
    return [
        (float(time), {v.axle for v in check.update(fy[k], fz[k], dt)}) for k, time in enumerate(t)
    ]


def first_suspect(history: list, axle: str) -> float | None:
    return next((time for time, axles in history if axle in axles), None)


@pytest.mark.parametrize("rate", [1000.0, 100.0])
def test_agreeing_wheels_are_never_suspect_despite_load_transfer_and_a_bias(rate):
    check = WheelForceCheck(GAIN)
    history = verdicts(check, *forces(rate, left_bias=300.0))
    assert all(not axles for _, axles in history)
    assert min(check.judged_time) > 3.0  # of 8 s: judged, and judged agreeing


@pytest.mark.parametrize("rate", [1000.0, 100.0])
@pytest.mark.parametrize("scale", [-1.0, 2.0, 0.0], ids=["mirrored", "gain_x2", "dead_channel"])
def test_a_wrong_front_left_calibration_is_found_within_one_and_a_half_seconds(rate, scale):
    check = WheelForceCheck(GAIN)
    history = verdicts(check, *forces(rate, left_scale=scale))
    found = first_suspect(history, "front")
    assert found is not None and 2.0 <= found <= 3.5, found
    assert all(axles == {"front"} for time, axles in history if time >= found + 0.5)
    assert first_suspect(history, "rear") is None


def test_a_noisy_dead_channel_is_found_too():
    """The channel gives its noise only (Fy x 0, then the sensor noise on top)."""
    t, fy, fz = forces(1000.0, left_scale=0.0)
    fy[t >= 2.0, 0] += np.random.default_rng(5).normal(0.0, 80.0, int(np.sum(t >= 2.0)))
    found = first_suspect(verdicts(WheelForceCheck(GAIN), t, fy, fz), "front")
    assert found is not None and found <= 3.5


def test_the_reason_names_the_axle_and_says_what_was_judged():
    from vehicle_state_estimator.wheel_force_check import AxleVerdict

    text = AxleVerdict("rear", 2.34, math.nan).reason()
    assert text.startswith("rear wheel forces disagree left/right (Fy/Fz gain 2.34, ")
    assert "correlation not judged" in text and "nan" not in text
    assert "correlation -0.91" in AxleVerdict("front", 1.0, -0.912).reason()


def test_a_gain_error_inside_the_band_is_left_alone():
    history = verdicts(WheelForceCheck(GAIN), *forces(1000.0, left_scale=1.3))
    assert all(not axles for _, axles in history)


def test_without_excitation_nothing_is_judged():
    """Straight running (mu 0.02) with a mirrored channel: nothing tells it."""
    check = WheelForceCheck(GAIN)
    history = verdicts(check, *forces(1000.0, amplitude=0.02, left_scale=-1.0))
    assert all(not axles for _, axles in history)
    assert check.judged_time == (0.0, 0.0)


def test_the_axle_is_cleared_once_its_wheels_agree_again():
    t, fy, fz = forces(1000.0, seconds=12.0, left_scale=-1.0)
    _, clean, _ = forces(1000.0, seconds=12.0)
    fy[t >= 5.0, 0] = clean[t >= 5.0, 0]  # the calibration mended at 5 s
    history = verdicts(WheelForceCheck(GAIN), t, fy, fz)
    found = first_suspect(history, "front")
    assert found is not None and found < 5.0
    cleared = next(time for time, axles in history if time > 5.0 and not axles)
    assert cleared <= 7.0
    assert all(not axles for time, axles in history if time > cleared)


def test_missing_or_absurd_values_suspend_the_judgement_without_a_verdict():
    t, fy, fz = forces(1000.0, left_scale=-1.0)
    fy[:, 0] = np.where(t >= 2.0, math.nan, fy[:, 0])  # FL Fy missing during the fault
    fz[:, 3] = 0.0  # RR load not measured
    check = WheelForceCheck(GAIN)
    history = verdicts(check, t, fy, fz)
    assert all(not axles for _, axles in history)
    front_judged_before_the_gap = check.judged_time[0]
    assert front_judged_before_the_gap > 0.0 and check.judged_time[1] == 0.0


def test_off_and_bad_settings():
    assert all(
        not axles for _, axles in verdicts(WheelForceCheck(0.0), *forces(100.0, left_scale=-1.0))
    )
    for bad in (0.5, 1.0, math.inf, math.nan, -2.0):
        with pytest.raises(ValueError, match="max_gain"):
            WheelForceCheck(bad)
    values = load_yaml(ROOT / "config" / CONFIGS["four_wheel"])
    values["max_wheel_force_gain"] = 0.8
    with pytest.raises(ValueError, match="max_wheel_force_gain = 0.8"):
        check_configuration(build_configuration(values))


# ---------------------------------------------------------------- through the pipeline
def _scaled_front_left(scale: float):
    def inject(items, t0, start, end):
        out = []
        for name, message in items:
            if name == FL and _in(message, t0, start, end):
                message = rebuilt(name, message, fy=scale * message.wrench.force.y)
            out.append((name, message))
        return out

    return inject


def _configuration(model: str, gain: float):
    values = load_yaml(ROOT / "config" / CONFIGS[model])
    assert values["max_wheel_force_gain"] == GAIN  # the shipped setting
    values["max_wheel_force_gain"] = gain
    return build_configuration(values)


_RUNS: dict = {}


def _runs(model: str, scale: float):
    """(outcome with the check, outcome without, the faulty run) of one injection."""
    key = (model, scale)
    if key not in _RUNS:
        fault = Fault(f"front_left_fy_x{scale:g}", _scaled_front_left(scale), 1.0, 5.0)
        outcomes = []
        for gain in (GAIN, 0.0):
            config = _configuration(model, gain)
            items = bag_items(config, BAG)
            t0 = stamp_ns(items[0][1])
            clean = run_pipeline(config, items)
            faulty = run_pipeline(config, fault.inject(items, t0, 1.0, 6.0))
            outcomes.append(compare(fault, model, clean, faulty, t0, config.limits.max_speed))
            if gain:
                checked = faulty
        _RUNS[key] = (*outcomes, checked)
    return _RUNS[key]


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("scale", [-1.0, 2.0, 0.0], ids=["mirrored", "gain_x2", "dead_channel"])
def test_the_pipeline_drops_the_axle_and_keeps_the_sideslip(model, scale):
    """Sample lane change, front-left Fy wrong from 1 s to 6 s (shipped BMW configs).

    Measured: found 0.63-0.96 s after the start; the largest sideslip difference to
    the fault-free run 0.16-0.98 deg (0.47-15.4 deg without the check), every step
    after the finding degraded.
    """
    checked, unchecked, run = _runs(model, scale)
    assert not checked.absurd
    assert checked.max_error_during_deg <= 1.5, checked
    degraded = [time for time, level in run.levels if level == "degraded"]
    assert degraded and min(degraded) - stamp_ns_start(run) <= 1.5
    assert checked.max_error_during_deg < unchecked.max_error_during_deg


def stamp_ns_start(run) -> float:
    """Message time of the fault start, s (1 s after the first estimate)."""
    return float(run.stamps[0]) * 1e-9 + 1.0


def test_without_the_check_the_worst_cases_are_degrees_off():
    """What the check is for: these run away with every step valid (measured 3.0 deg,
    bicycle, mirrored; 8.5 before its yaw-rate random walk followed the gyro's rate)."""
    assert _runs("bicycle", -1.0)[1].max_error_during_deg > 2.0
    assert _runs("four_wheel", 2.0)[1].max_error_during_deg > 5.0


def _front_left_scaled(scale: float):
    def change(topic, t, message):
        if topic == "/wheel_forces/front_left" and 1.0 <= t < 6.0:
            message.wrench.force.y = scale * message.wrench.force.y
        return 0, message

    return change


SCALES = {"mirrored": -1.0, "gain_x2": 2.0, "dead_channel": 0.0}


@pytest.fixture(scope="module")
def faulty_bags(tmp_path_factory) -> dict[str, Path]:
    directory = tmp_path_factory.mktemp("forces")
    bags = {}
    for name, scale in SCALES.items():
        bags[name] = directory / f"dlc_80kmh_fl_{name}.mcap"
        rewrite(BAG, bags[name], 8.0, _front_left_scaled(scale))
    return bags


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("fault", list(SCALES))
def test_a_faulty_bag_replays_near_its_truth_on_both_paths(
    faulty_bags, fault, model, monkeypatch, tmp_path
):
    """Against the bag's ground truth (sideslip RMS over the bag; the clean bag 0.088 /
    0.080 deg four-wheel / bicycle): at most 0.25 deg and better than without the check
    (measured 0.10-0.20 deg checked, 0.20-7.2 unchecked); the reason counted; the
    batch path gives the same estimates."""
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))
    bag = faulty_bags[fault]
    config = _configuration(model, GAIN)
    result = replay_bag(bag, config)
    report = result.report()
    unchecked = replay_bag(bag, _configuration(model, 0.0)).report()
    assert report["sideslip_rms_deg"] <= 0.25, report
    assert report["sideslip_rms_deg"] < unchecked["sideslip_rms_deg"]
    assert report["degraded"]["front wheel forces disagree left/right"] > 3000
    assert "front wheel forces disagree left/right" not in unchecked["degraded"]
    replay_bag_batch(bag, config)  # decodes and caches
    batch = replay_bag_batch(bag, config)
    assert batch.report()["replay_path"] == "batch (cached arrays)"
    assert np.allclose(batch.estimates["sideslip"], result.estimates["sideslip"], atol=1e-9)


# ---------------------------------------------------------------- no false alarms
@pytest.mark.parametrize(
    "car, scenario, rate, noise",
    [
        ("bmw_320i", "dlc_degressive", 1000.0, "force10x_bias"),
        ("vw_vanagon", "dlc", 100.0, "spec"),
        ("vw_vanagon", "limit", 100.0, "derived"),
    ],
)
def test_a_healthy_car_raises_no_suspicion(car, scenario, rate, noise):
    """The commonroad plant (a load-degressive tyre, 10x force noise with a 300 N bias;
    a van; the friction limit with derived forces): no axle ever suspect."""
    from vehicle_state_estimator.simulation.accuracy_suite import TEST_SEED, scenario_config
    from vehicle_state_estimator.simulation.runner import simulate
    from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure

    config = replace(scenario_config(scenario, car, TEST_SEED), rate_hz=rate)
    data = measure(simulate(config), TEST_SEED, NOISE_PRESETS[noise])
    check = WheelForceCheck(GAIN)
    history = verdicts(check, np.arange(data.fy.shape[0]) / rate, data.fy, data.fz)
    assert all(not axles for _, axles in history)


def _filter_status_values(model: str, items) -> list[dict[str, str]]:
    return [
        next(v for _, n, _, _, v in statuses if n.endswith(": filter"))
        for statuses in diagnostic_ticks(model, items, config=_configuration(model, GAIN))
    ]


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_the_diagnostics_show_how_near_the_axles_run_to_the_limit(model):
    """The filter status carries each axle's last judged gain: near 1 on the clean lane
    change (a team sees its car's margin to max_wheel_force_gain), beyond 1.8 for the
    front while its left Fy is doubled."""
    items = bag_items(_configuration(model, GAIN), BAG)
    ticks = _filter_status_values(model, items)
    assert math.isnan(float(ticks[0]["wheel_force_gain_front"]))  # not judged in 1 s
    front, rear = (float(ticks[-1][f"wheel_force_gain_{axle}"]) for axle in ("front", "rear"))
    assert 1 / 1.3 < front < 1.3 and 1 / 1.3 < rear < 1.3
    t0 = stamp_ns(items[0][1])
    doubled = _filter_status_values(model, _scaled_front_left(2.0)(items, t0, 1.0, 8.0))
    assert float(doubled[-1]["wheel_force_gain_front"]) > GAIN
