"""The adaptation memory does not depend on the sensor rate (ukf.adaptation).

The excitation monitor (``update_excitation``), the load filter and the R adaptation
weigh a sample by the time it stands for.

A 100 Hz log low-passes ten times fewer samples per second than a 1 kHz one, and the
pipeline runs a 100 Hz trigger as nine 1 ms prediction-only sub-steps (no yaw rate)
and one fed step. Before the noise floor and the clock that advances on every step,
the monitor saw noise as excitation at 100 Hz or, through sub-steps, never settled
(e = 0 for ten times the settling time): the stiffness then never adapted and the
sideslip of a 100 Hz steady circle was 0.64 deg off (1.6 times the truth's RMS).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from accuracy_support import bag_100hz

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.vehicles import estimator_parameters
from vehicle_state_estimator.ukf import adaptation as ad

ROOT = Path(__file__).resolve().parents[1]
LF, LR, V = 1.2, 1.4, 25.0
YAW_RATE_SIGMA = math.sqrt(1e-3)
"""The published yaw-rate noise, rad/s (R = 1e-3 (rad/s)^2)."""
FREEZE_BELOW = 0.5


def _excitation(rate_hz: float, sub_steps: int, steer_of_t, seconds: float = 6.0) -> np.ndarray:
    """e per fed sample at ``rate_hz``; with ``sub_steps`` > 1 each sample comes after
    ``sub_steps - 1`` steps without a yaw rate (the pipeline's prediction sub-steps)."""
    rng = np.random.default_rng(3)
    aux = np.zeros(ad.aux_size(6))
    ad.aux_reset(aux, 6)
    dt = 1.0 / rate_hz / sub_steps
    out = []
    for k in range(round(seconds * rate_hz)):
        t = k / rate_hz
        steer = np.array([steer_of_t(t)] * 2 + [0.0, 0.0])
        for _ in range(sub_steps - 1):
            ad.update_excitation(aux, steer, math.nan, V, LF, LR, dt, 1.0, 0.002, 0.1)
        yaw = 0.2 + YAW_RATE_SIGMA * rng.standard_normal()
        out.append(ad.update_excitation(aux, steer, yaw, V, LF, LR, dt, 1.0, 0.002, 0.1))
    return np.array(out)


@pytest.mark.parametrize(("rate_hz", "sub_steps"), [(1000.0, 1), (100.0, 1), (100.0, 10)])
def test_noise_alone_is_not_excitation_at_any_rate(rate_hz: float, sub_steps: int) -> None:
    e = _excitation(rate_hz, sub_steps, lambda t: 0.02)
    settled = e[round(2.0 * rate_hz) :]
    # steady cornering with the published yaw-rate noise: frozen (e < 0.5) throughout
    assert np.all(settled < FREEZE_BELOW)
    assert np.mean(settled) < 0.1


@pytest.mark.parametrize(("rate_hz", "sub_steps"), [(1000.0, 1), (100.0, 1), (100.0, 10)])
def test_a_steer_sine_is_full_excitation_at_any_rate(rate_hz: float, sub_steps: int) -> None:
    e = _excitation(rate_hz, sub_steps, lambda t: 0.02 + 0.01 * math.sin(math.pi * t))
    # settled 1.5 s of real time after the start, sub-steps or not (window + 5 tau)
    assert np.all(e[: round(1.4 * rate_hz)] == 0.0)
    assert np.all(e[round(2.0 * rate_hz) :] == 1.0)


def _filtered_load_after(seconds: float, rate_hz: float, sub_steps: int) -> float:
    """Load filter output (tau 0.05 s) ``seconds`` after a 0 -> 1000 N step of every wheel."""
    aux = np.zeros(ad.aux_size(6))
    ad.aux_reset(aux, 6)
    out = np.empty(4)
    dt = 1.0 / rate_hz / sub_steps
    missing = np.full(4, math.nan)
    ad.advance_clocks(aux, 6, dt)
    ad.filter_loads(aux, np.zeros(4), 0.05, out)
    for _ in range(round(seconds * rate_hz)):
        for _ in range(sub_steps - 1):
            ad.advance_clocks(aux, 6, dt)
            ad.filter_loads(aux, missing, 0.05, out)
        ad.advance_clocks(aux, 6, dt)
        ad.filter_loads(aux, np.full(4, 1000.0), 0.05, out)
    return float(out[0])


def test_load_filter_time_constant_is_in_seconds_at_any_rate() -> None:
    # first order, tau 0.05 s: 1 - exp(-1) = 63 % after 0.05 s (Euler: 64 % at 1 kHz,
    # 67 % at 100 Hz), with or without prediction sub-steps between the loads
    at_1khz = _filtered_load_after(0.05, 1000.0, 1)
    assert at_1khz == pytest.approx(1000.0 * (1.0 - 0.98**50), rel=1e-9)
    for sub_steps in (1, 10):
        assert _filtered_load_after(0.05, 100.0, sub_steps) == pytest.approx(
            1000.0 * (1.0 - 0.8**5), rel=1e-9
        )


def test_r_adaptation_time_constant_is_in_seconds_at_any_rate() -> None:
    """After its first 1000 updates (the averaging start) the scale follows a 10x noise
    step with the time constant T = 1 s of real time at 1 kHz and at 100 Hz with sub-steps."""
    rng = np.random.default_rng(5)
    results = []
    for rate_hz, sub_steps in ((1000.0, 1), (100.0, 10)):
        aux = np.zeros(ad.aux_size(1))
        ad.aux_reset(aux, 1)
        R = np.eye(1)
        idx = np.zeros(1)
        dt = 1.0 / rate_hz / sub_steps
        scale = []
        for k in range(round(25.0 * rate_hz)):
            for _ in range(sub_steps):
                ad.advance_clocks(aux, 1, dt)
            t = k / rate_hz
            sigma = 1.0 if t < 20.0 else math.sqrt(10.0)
            s = aux[ad.A_RSCALE]
            ad.adapt_measurement_noise(
                aux, R, np.array([sigma * rng.standard_normal()]), np.array([[s]]), idx, 1,
                1.0, 1000.0, 0.0,
            )  # fmt: skip
            scale.append(aux[ad.A_RSCALE])
        scale = np.array(scale)
        # mean scale over 21-22 s: 1 + 9 (1 - e^-(t-20)) on average ~ 7.7
        window = slice(round(21.0 * rate_hz), round(22.0 * rate_hz))
        results.append(float(np.mean(scale[window])))
    assert results[0] == pytest.approx(7.7, rel=0.15)
    assert results[1] == pytest.approx(results[0], rel=0.15)


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("scenario", ["circle", "step"])
def test_steady_phases_of_a_100hz_log_meet_the_steady_targets(scenario: str, model: str) -> None:
    """Issue target (steady phases <= 0.3 deg and <= 40 % of the truth's RMS) at 100 Hz,
    BMW 320i (a test car: nothing was chosen on it), generic configuration."""
    values = {
        **load_yaml(ROOT / "config" / f"{model}.yaml"),
        **estimator_parameters("bmw_320i").parameter_values(),
    }
    result = score(
        replay_bag(bag_100hz(scenario, "bmw_320i"), build_configuration(values)),
        SCENARIOS[scenario],
    )
    assert result.steady_rms_deg <= 0.3
    assert result.steady_ratio <= 0.40
