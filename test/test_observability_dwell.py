"""``observability_dwell_time``: the stiffness is frozen once an axle's slip has stayed small.

- ``ukf.adaptation.low_slip_time`` counts the time an axle's |slip| has been at or
  below the threshold and restarts at 0 when it is not;
- on the synthetic sine (1 kHz, zero crossings twice a period), with
  ``freeze_unobservable_stiffness``: a dwell of 0 freezes the stiffness on every step
  the instantaneous flag says unobservable (the previous behaviour, checked step by
  step), a dwell of 20 ms on fewer steps, each the end of at least 20 ms below the
  threshold, one longer than every crossing on none;
- the setting is range-checked.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.parameters import build_configuration
from vehicle_state_estimator.settings import default_settings
from vehicle_state_estimator.ukf import adaptation as ad

THRESHOLD = float(np.deg2rad(0.2))


def test_low_slip_time_counts_and_restarts():
    aux = np.zeros(ad.aux_size(6))
    assert ad.low_slip_time(aux, 0, True, 0.001) == pytest.approx(0.001)
    assert ad.low_slip_time(aux, 0, True, 0.01) == pytest.approx(0.011)
    assert ad.low_slip_time(aux, 1, True, 0.002) == pytest.approx(0.002)  # its own axle
    assert ad.low_slip_time(aux, 0, False, 0.001) == 0.0
    assert ad.low_slip_time(aux, 1, True, 0.002) == pytest.approx(0.004)
    ad.aux_reset(aux, 6)
    assert ad.low_slip_time(aux, 1, True, 0.001) == pytest.approx(0.001)


def _frozen_steps(signals, dwell: float) -> tuple[np.ndarray, np.ndarray]:
    """Per step: front stiffness unchanged by the step; the unobservable flag."""
    settings = dataclasses.replace(
        default_settings("four_wheel"),
        freeze_unobservable_stiffness=True,
        observability_slip_threshold=THRESHOLD,
        observability_dwell_time=dwell,
    )
    est = Estimator(settings)
    c_prev = None
    frozen, flagged = [], []
    for s in signals:
        e = est.step(s)
        c = np.array([e.cornering_stiffness["front_left"], e.cornering_stiffness["front_right"]])
        # frozen: only the predict's rounding moves it (~1e-5 N/rad; an update >= 2 N/rad)
        frozen.append(c_prev is not None and np.max(np.abs(c - c_prev)) < 1e-3)
        flagged.append(not e.health.stiffness_observable)
        c_prev = c
    return np.array(frozen), np.array(flagged)


def test_dwell_delays_the_freeze(core_sine_runs):
    signals = core_sine_runs["four_wheel"].signals[400:4400]  # 4 s: 8 crossings per axle
    frozen0, flagged0 = _frozen_steps(signals, 0.0)
    assert frozen0.sum() > 50
    # dwell 0: frozen exactly where the front axle is unobservable; the flag covers both
    # axles, so every frozen step is flagged
    assert not np.any(frozen0 & ~flagged0)
    frozen20, flagged20 = _frozen_steps(signals, 0.02)
    assert 0 < frozen20.sum() < frozen0.sum()
    # at 1 kHz a step frozen under a 20 ms dwell ends >= 20 steps with the front slip
    # low, so with the (both-axle) unobservable flag set
    for k in np.flatnonzero(frozen20):
        assert k >= 19 and flagged20[k - 19 : k + 1].all(), k
    frozen_long, _ = _frozen_steps(signals, 1.0)  # longer than any crossing of a 0.5 Hz sine
    assert frozen_long.sum() == 0


@pytest.mark.parametrize("bad", [-0.1, 11.0, float("nan")])
def test_dwell_is_range_checked(bad):
    with pytest.raises(ValueError, match="observability_dwell_time"):
        build_configuration({"observability_dwell_time": bad})
