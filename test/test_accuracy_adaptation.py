"""Unit checks of the excitation monitor, adaptive R and the load-aware tyre (ukf.adaptation,
models.load_tyre) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.ukf import adaptation as ad

LF, LR, V, DT = 1.2, 1.4, 25.0, 1e-3


def _run_excitation(steer_of_t, yaw_of_t, seconds, window=1.0, reference=0.002):
    aux = np.zeros(ad.aux_size(6))
    ad.aux_reset(aux, 6)
    out = []
    for k in range(round(seconds / DT)):
        t = k * DT
        steer = np.array([steer_of_t(t)] * 2 + [0.0, 0.0])
        out.append(
            ad.update_excitation(aux, steer, yaw_of_t(t), V, LF, LR, DT, window, reference, 0.1)
        )
    return np.array(out)


def test_excitation_zero_until_settled_then_zero_in_steady_cornering():
    e = _run_excitation(lambda t: 0.02, lambda t: 0.3, 4.0)
    assert np.all(e[: int(1.5 / DT) - 1] == 0.0)  # window + 5 filter time constants
    assert np.all(e[int(1.6 / DT) :] == 0.0)  # constant slip: no variation


def test_excitation_full_in_a_sine_and_decays_after_a_step():
    e = _run_excitation(lambda t: 0.02 * math.sin(2 * math.pi * 0.5 * t), lambda t: 0.0, 4.0)
    assert np.all(e[int(2.0 / DT) :] == 1.0)  # kinematic slip range 0.04 rad >> 0.002
    step = _run_excitation(lambda t: 0.02 if t > 2.0 else 0.0, lambda t: 0.0, 5.0)
    assert step[int(2.5 / DT)] == 1.0
    assert np.all(step[int(3.4 / DT) :] < 0.5)  # frozen a window (1 s) + ~4 low-pass tau later
    assert np.all(step[int(4.0 / DT) :] < 1e-3)


def test_excitation_disabled_is_one():
    aux = np.zeros(ad.aux_size(3))
    assert ad.update_excitation(aux, np.zeros(4), 0.0, V, LF, LR, DT, 0.0, 0.002, 0.1) == 1.0


def test_adaptive_noise_converges_to_the_true_variance_ratio():
    rng = np.random.default_rng(3)
    m = 2
    aux = np.zeros(ad.aux_size(m))
    ad.aux_reset(aux, m)
    R = np.diag([1.0, 4.0])
    hph = np.array([0.5, 1.0])  # prior part of S
    idx = np.array([0.0, 1.0])
    for _ in range(20000):
        s = aux[ad.A_RSCALE : ad.A_RSCALE + m]
        S = np.diag(hph + s * np.diag(R))
        y = rng.normal(0.0, np.sqrt(hph + np.array([100.0, 4.0]) * np.diag(R)))
        ad.advance_clocks(aux, m, DT)
        ad.adapt_measurement_noise(aux, R, y, S, idx, m, 1.0, 1000.0, 0.0)
    s = aux[ad.A_RSCALE : ad.A_RSCALE + m]
    assert s == pytest.approx([100.0, 4.0], rel=0.15)


def test_load_tyre():
    c, fz, mu, cs = 20.0, 3000.0, 1.0, 1.35
    small = 1e-4
    assert lt.force(small, fz, c, mu, cs) == pytest.approx(c * fz * small, rel=1e-5)
    assert lt.slope(0.0, fz, c, mu, cs) == pytest.approx(c * fz)
    assert lt.secant(0.0, fz, c, mu, cs) == pytest.approx(c * fz)
    peak = math.tan(math.pi / (2 * cs)) * cs * mu / c  # Cs atan(B alpha) = pi/2
    assert lt.force(peak, fz, c, mu, cs) == pytest.approx(mu * fz)
    assert lt.slope(peak, fz, c, mu, cs) == pytest.approx(0.0, abs=1e-6)
    h = 1e-6
    a = 0.05
    numeric = (lt.force(a + h, fz, c, mu, cs) - lt.force(a - h, fz, c, mu, cs)) / (2 * h)
    assert lt.slope(a, fz, c, mu, cs) == pytest.approx(numeric, rel=1e-6)
    assert lt.force(0.1, 0.0, c, mu, cs) == 0.0
