"""Our numba and numpy filters vs filterpy's UnscentedKalmanFilter, step by step.

Differences are measured relative to the filter's own standard deviation
(state) and sigma_i sigma_j (covariance). With the published alpha = 1e-3 the
sigma points sit 3e-3 sigma from a mean that is up to ~1e3 sigma from zero, and
Wm0 ~ -1e6, so ~6 of the 16 digits are lost: observed ~1e-6 sigma over 1000
steps. With alpha = 1 the same comparison agrees to ~1e-11 (bicycle) /
~1e-8 (four-wheel, cond(S) ~ 1e7): same maths, only round-off differs.
"""

import dataclasses

import numpy as np
import pytest

from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.settings import UkfScaling, default_settings


def _compare(signals, settings_of, backends):
    est = {b: Estimator(settings_of(b)) for b in ("filterpy", *backends)}
    worst_x = worst_p = 0.0
    for s in signals:
        out = {b: e.step(s) for b, e in est.items()}
        ref = out["filterpy"]
        assert not ref.health.held and not ref.health.reset
        sd = np.sqrt(np.diag(ref.covariance))
        for b in backends:
            worst_x = max(worst_x, float(np.max(np.abs(out[b].state - ref.state) / sd)))
            worst_p = max(
                worst_p,
                float(np.max(np.abs(out[b].covariance - ref.covariance) / np.outer(sd, sd))),
            )
            assert out[b].health.nis == pytest.approx(ref.health.nis, rel=1e-5, abs=1e-9)
    return worst_x, worst_p


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_published_tuning_1000_steps(core_sine_runs, model):
    signals = core_sine_runs[model].signals[400:1400]  # sine running, crossovers included
    wx, wp = _compare(signals, lambda b: default_settings(model, backend=b), ("numba", "numpy"))
    assert wx < 1e-5, wx
    assert wp < 1e-5, wp


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_alpha_one_velocity_variant_agrees_tighter(core_sine_runs, model):
    signals = core_sine_runs[model].signals[400:700]

    def settings_of(b):
        return dataclasses.replace(
            default_settings(model, True, backend=b), ukf=UkfScaling(1.0, 2.0, 0.0)
        )

    wx, wp = _compare(signals, settings_of, ("numba",))
    assert wx < 1e-7, wx
    assert wp < 1e-7, wp


def test_filterpy_backend_honours_freezing(core_sine_runs):
    signals = core_sine_runs["four_wheel"].signals[400:800]
    st = {
        b: dataclasses.replace(
            default_settings("four_wheel", backend=b), freeze_unobservable_stiffness=True
        )
        for b in ("numba", "filterpy")
    }
    est = {b: Estimator(s) for b, s in st.items()}
    frozen_steps = 0
    for s in signals:
        a, b = est["numba"].step(s), est["filterpy"].step(s)
        frozen_steps += not a.health.stiffness_observable
        sd = np.sqrt(np.diag(b.covariance))
        assert np.max(np.abs(a.state - b.state) / sd) < 1e-5
    assert frozen_steps > 10
