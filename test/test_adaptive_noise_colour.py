"""The adaptive R's colour factor (``ukf.adaptation``, ``adaptive_noise_colour_time``).

Fed innovations of known statistics directly (no filter), the colour factor must be
the analytic one: the power of an AR(1) normalised innovation (correlation rho per
sample) band-passed by the difference of two first-order low-passes, over the same for
white innovations; 1 for white innovations, and the slow, manoeuvre-like part of an
innovation must not count. Off (time 0) it must leave the factor at 1 (the R of a
release without it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vehicle_state_estimator.ukf import adaptation as ad

DT = 1e-3
COLOUR_TIME = 0.01
"""The shipped value (s; README, docs/accuracy.md)."""


def _colour_factors(rho: np.ndarray, colour_time: float, steps: int, seed: int) -> np.ndarray:
    """Feed each row an AR(1) unit-variance innovation of correlation rho[r]; return c_r."""
    m = rho.size
    rng = np.random.default_rng(seed)
    aux = np.zeros(ad.aux_size(m))
    ad.aux_reset(aux, m)
    R = np.eye(m)
    S = np.eye(m) * 4.0  # innovation variance: nu = y / 2
    idx = np.arange(m, dtype=float)
    nu = rng.normal(size=m)
    for _ in range(steps):
        nu = rho * nu + np.sqrt(1.0 - rho**2) * rng.normal(size=m)
        ad.advance_clocks(aux, m, DT)
        ad.adapt_measurement_noise(aux, R, 2.0 * nu, S, idx, m, 20.0, 1e6, colour_time)
    return aux[ad.A_RSCALE + ad.B_COLOUR * m : ad.A_RSCALE + (ad.B_COLOUR + 1) * m].copy()


def _band_power(rho: np.ndarray, h1: float, h2: float) -> np.ndarray:
    """E[(l1 - l2)^2] of unit AR(1) noise, l_i += h_i (nu - l_i) (geometric sums)."""
    a1, a2 = 1.0 - h1, 1.0 - h2

    def var(h: float, a: float) -> np.ndarray:
        return h * h / (1.0 - a * a) * (1.0 + a * rho) / (1.0 - a * rho)

    cross = 1.0 + a1 * rho / (1.0 - a1 * rho) + a2 * rho / (1.0 - a2 * rho)
    cov = h1 * h2 / (1.0 - a1 * a2) * cross
    return var(h1, a1) + var(h2, a2) - 2.0 * cov


def test_colour_factor_is_the_analytic_one_for_white_and_ar1_innovations():
    rho = np.array([0.0, 0.5, 0.9])
    colour_time = COLOUR_TIME
    h1, h2 = DT / colour_time, DT / (ad.COLOUR_SLOW_RATIO * colour_time)
    expected = _band_power(rho, h1, h2) / _band_power(np.zeros(1), h1, h2)
    assert expected[2] > 5.0  # a real test: strongly correlated noise, a large factor
    c = _colour_factors(rho, colour_time, 200_000, seed=3)
    assert c[0] == pytest.approx(1.0, abs=0.1)
    np.testing.assert_allclose(c[1:], expected[1:], rtol=0.15)


def test_slow_innovations_do_not_count_as_coloured_noise():
    """White innovations plus a slow sine (a manoeuvre's model error) give a factor ~1."""
    m = 1
    rng = np.random.default_rng(5)
    aux = np.zeros(ad.aux_size(m))
    ad.aux_reset(aux, m)
    R, S, idx = np.eye(1), np.eye(1), np.zeros(1)
    for k in range(100_000):
        nu = rng.normal() + 1.0 * np.sin(2.0 * np.pi * 0.5 * k * DT)  # 0.5 Hz, as a lane change
        ad.advance_clocks(aux, m, DT)
        ad.adapt_measurement_noise(aux, R, np.array([nu]), S, idx, m, 20.0, 1e6, COLOUR_TIME)
    assert aux[ad.A_RSCALE + ad.B_COLOUR * m] < 1.3  # analytic: 1.07 (against ~8 for 20 ms noise)


def test_colour_factor_off_stays_one():
    c = _colour_factors(np.array([0.0, 0.9]), 0.0, 2_000, seed=4)
    assert (c == 1.0).all()


@pytest.mark.parametrize(("scenario", "car"), [("step", "vw_vanagon"), ("circle", "bmw_320i")])
def test_colour_factor_holds_derived_force_logs_of_the_test_cars(scenario, car):
    """Forces derived from the IMU (``vse-simulate --noise derived``), test cars, 1 kHz.

    The generic configurations as shipped, ``adaptive_noise_colour_time: 0.01`` (chosen
    on the Ford; here the BMW 320i and VW Vanagon), follow the truth (bounds: guards set
    after seeing the test-car figures of another seed, 0.12-0.18 deg, ratio 0.16-0.45);
    with the factor off the four-wheel filter is worse than answering zero on such runs
    (ratio 1.3-4.3), so the factor must at least halve its error.
    """
    from accuracy_support import bag

    from vehicle_state_estimator.parameters import build_configuration, load_yaml
    from vehicle_state_estimator.replay.run import replay_bag
    from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS
    from vehicle_state_estimator.simulation.scoring import score
    from vehicle_state_estimator.simulation.vehicles import estimator_parameters

    root = Path(__file__).resolve().parents[1]
    path = bag(scenario, car, "derived")
    for model in ("four_wheel", "bicycle"):
        values = {
            **load_yaml(root / f"config/{model}.yaml"),
            **estimator_parameters(car).parameter_values(),
        }
        assert values["adaptive_noise_colour_time"] == COLOUR_TIME  # shipped on
        on = score(replay_bag(path, build_configuration(values)), SCENARIOS[scenario])
        assert on.rms_deg <= 0.25 and on.ratio <= 0.6, (model, on)
        if model == "four_wheel":
            values["adaptive_noise_colour_time"] = 0.0
            off = score(replay_bag(path, build_configuration(values)), SCENARIOS[scenario])
            assert on.rms_deg <= 0.5 * off.rms_deg, (on, off)
