"""The yaw-rate process noise scaled by the gyro's sample interval (ukf.adaptation).

``yaw_rate_noise_interval_exponent`` k: the yaw-rate entry of Q holds for a gyro at
``nominal_sample_time`` T0 and is scaled by (T / T0)^k for a gyro sampled every T,
measured between its finite samples (``gyro_interval``). The shipped bicycle
configuration uses k = 0.5 from a third of the published value, so that a 100 Hz gyro
gets the published value and a 1 kHz one a third of it. Checked here: the interval,
the scaling, that it changes nothing at the nominal rate, that a 100 Hz log runs as
with the published Q, and against truth on a test car's tight circle at 1 kHz.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from accuracy_support import bag, bag_100hz, config_bag

from vehicle_state_estimator.models import state_names
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import low_speed_circle
from vehicle_state_estimator.simulation.scoring import score
from vehicle_state_estimator.simulation.vehicles import estimator_parameters
from vehicle_state_estimator.ukf import adaptation as ad

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED_YAW_RATE_Q = 1.53e-6
"""The bicycle's published yaw-rate process noise per 1 ms step, (rad/s)^2 (docs/models.md)."""
T0 = 0.001


def _interval(rate_hz: float, sub_steps: int, samples: int = 20) -> float:
    aux = np.zeros(ad.aux_size(3))
    ad.aux_reset(aux, 3)
    dt = 1.0 / rate_hz / sub_steps
    t = 0.0
    for _ in range(samples):
        for _ in range(sub_steps - 1):
            t = ad.gyro_interval(aux, math.nan, dt)
        t = ad.gyro_interval(aux, 0.1, dt)
    return t


def test_gyro_interval_is_the_time_between_finite_yaw_rates() -> None:
    assert _interval(1000.0, 1) == pytest.approx(0.001)
    # a 100 Hz log runs as nine prediction-only sub-steps and one with the yaw rate
    assert _interval(100.0, 10) == pytest.approx(0.010)
    assert _interval(50.0, 20) == pytest.approx(0.020)


def test_an_outage_keeps_the_previous_interval() -> None:
    aux = np.zeros(ad.aux_size(3))
    ad.aux_reset(aux, 3)
    assert ad.gyro_interval(aux, math.nan, 0.001) == 0.0  # none seen yet
    for _ in range(5):
        ad.gyro_interval(aux, 0.1, 0.001)
    for _ in range(500):  # 0.5 s without a yaw rate
        ad.gyro_interval(aux, math.nan, 0.001)
    assert ad.gyro_interval(aux, 0.1, 0.001) == pytest.approx(0.001)


def _q() -> np.ndarray:
    a = np.arange(1.0, 26.0).reshape(5, 5)
    return a @ a.T


def test_the_yaw_rate_row_and_column_scale_by_the_interval() -> None:
    q = _q()
    qs = q.copy()
    ad.scale_yaw_rate_noise(qs, 1, 0.010, T0, 0.5)
    w = 10.0**0.25  # sqrt((T / T0)^k) on the row and on the column
    expected = q.copy()
    expected[1, :] *= w
    expected[:, 1] *= w
    assert np.allclose(qs, expected, rtol=1e-14)
    assert qs[1, 1] == pytest.approx(q[1, 1] * math.sqrt(10.0))
    assert np.array_equal(np.delete(np.delete(qs, 1, 0), 1, 1), np.delete(np.delete(q, 1, 0), 1, 1))


@pytest.mark.parametrize(
    ("state", "interval", "exponent"),
    [(1, 0.010, 0.0), (-1, 0.010, 0.5), (1, 0.0, 0.5), (1, 0.0005, 0.5), (1, T0, 1.0)],
)
def test_no_scaling_without_exponent_state_interval_or_at_the_nominal_rate(
    state: int, interval: float, exponent: float
) -> None:
    q = _q()
    qs = q.copy()
    ad.scale_yaw_rate_noise(qs, state, interval, T0, exponent)
    assert np.array_equal(qs, q)


def test_an_outage_longer_than_the_cap_is_not_an_interval() -> None:
    q = _q()
    qs = q.copy()
    ad.scale_yaw_rate_noise(qs, 1, 5.0, T0, 1.0)  # clamped to GYRO_MAX_INTERVAL
    assert qs[1, 1] == pytest.approx(q[1, 1] * ad.GYRO_MAX_INTERVAL / T0)


def test_the_exponent_is_range_checked() -> None:
    values = load_yaml(ROOT / "config" / "bicycle.yaml")
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="yaw_rate_noise_interval_exponent"):
            build_configuration({**values, "yaw_rate_noise_interval_exponent": bad})


TIGHT_CIRCLE = low_speed_circle("r40_40kmh", "vw_vanagon")
"""A 40 m circle at 40 km/h of a test car (VW Vanagon, test seed), bearings at 1 kHz."""


def _values(car: str) -> dict[str, object]:
    """The shipped generic bicycle configuration with ``car``'s vehicle block."""
    return {
        **load_yaml(ROOT / "config" / "bicycle.yaml"),
        **estimator_parameters(car).parameter_values(),
    }


def _yaw_q(values: dict[str, object]) -> float:
    names = state_names(str(values["model"]))
    return float(values["process_noise"][names.index("r")])  # type: ignore[index]


def _with_yaw_q(values: dict[str, object], q_r: float, exponent: float) -> dict[str, object]:
    q = list(values["process_noise"])  # type: ignore[call-overload]
    q[state_names(str(values["model"])).index("r")] = q_r
    return {**values, "process_noise": q, "yaw_rate_noise_interval_exponent": exponent}


def _sideslip(bag: Path, values: dict[str, object]) -> np.ndarray:
    return replay_bag(bag, build_configuration(values)).estimates["sideslip"]


def test_at_the_nominal_rate_the_exponent_changes_nothing() -> None:
    path = bag("circle", "bmw_320i")
    shipped = _values("bmw_320i")
    off = _with_yaw_q(shipped, _yaw_q(shipped), 0.0)
    assert np.array_equal(_sideslip(path, shipped), _sideslip(path, off))


def test_a_100_hz_gyro_runs_with_the_published_yaw_rate_noise() -> None:
    path = bag_100hz("circle", "bmw_320i")
    shipped = _values("bmw_320i")
    assert shipped["yaw_rate_noise_interval_exponent"] == 0.5
    q_r = _yaw_q(shipped)
    assert q_r * math.sqrt(10.0) == pytest.approx(PUBLISHED_YAW_RATE_Q, rel=1e-3)
    published = _with_yaw_q(shipped, q_r * math.sqrt(10.0), 0.0)
    unscaled = _with_yaw_q(shipped, q_r, 0.0)
    a, b, c = (_sideslip(path, v) for v in (shipped, published, unscaled))
    # the same filter but for its first 10 ms (no interval known yet: Q as configured)
    assert np.max(np.abs(np.degrees(a - b))) < 1e-3
    assert np.max(np.abs(np.degrees(c - b))) > 1e-2


def test_a_third_of_the_random_walk_at_1_khz_holds_the_circle_entry() -> None:
    """Against truth, on a test car: the shipped bicycle on a tight circle at 1 kHz, and
    the same with the published yaw-rate Q at any rate (measured 0.318 against 0.425 deg:
    the stiffness drifts less low through the circle's entry)."""
    path = config_bag(TIGHT_CIRCLE.config, "spec", "r40_40kmh_vw_vanagon")
    shipped = _values("vw_vanagon")
    published = _with_yaw_q(shipped, PUBLISHED_YAW_RATE_Q, 0.0)
    rms = [
        score(replay_bag(path, build_configuration(values)), TIGHT_CIRCLE).rms_deg
        for values in (shipped, published)
    ]
    assert rms[0] < 0.85 * rms[1]
