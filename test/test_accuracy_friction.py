"""The road-friction-state models (``four_wheel_friction``, ``bicycle_friction``).

They are the generic configurations' models; their mu state and its noise were chosen
on the Ford Escort tuning runs (limit, circle, step; docs/accuracy.md); here they are
checked on the test cars against the same configuration with the ``*_load`` model
(mu fixed at ``vehicle.tyre_friction`` 1.0, its own default stiffness noise).

- f and h equal the load-aware model's at the same mu (the state only moves mu);
- near the limit (mu 0.5 road, >= 0.9 mu g), both models: the issue's target, RMS
  <= 0.3 deg, asserted as the issue states it (reached 0.17-0.27 deg), and mu
  converges to the road's 0.5 within 0.05;
- guard (set after seeing the figures): four-wheel below half the ``*_load`` figure.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from accuracy_support import bag
from test_accuracy_targets import GENERIC

from vehicle_state_estimator.config_file import model_defaults
from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay import estimate_log
from vehicle_state_estimator.replay.run import replay_bag
from vehicle_state_estimator.simulation.accuracy_suite import SCENARIOS, TEST_CARS
from vehicle_state_estimator.simulation.scoring import Score, score
from vehicle_state_estimator.simulation.vehicles import estimator_parameters

FRICTION = {"four_wheel": "four_wheel_friction", "bicycle": "bicycle_friction"}
LOAD = {"four_wheel": "four_wheel_load", "bicycle": "bicycle_load"}


def _params() -> np.ndarray:
    p = np.zeros(pv.SIZE)
    p[pv.MASS], p[pv.YAW_INERTIA], p[pv.LF], p[pv.LR] = 1300.0, 2000.0, 1.2, 1.4
    p[pv.TRACK_FRONT] = p[pv.TRACK_REAR] = 1.5
    p[pv.SPEED], p[pv.TYRE_SHAPE] = 20.0, 1.35
    return p


@pytest.mark.parametrize("model", list(FRICTION))
def test_f_and_h_equal_the_load_model_at_the_same_mu(model):
    friction, load = get_model(FRICTION[model]), get_model(LOAD[model])
    rng = np.random.default_rng(3)
    wheels = 4 if model == "four_wheel" else 2
    x = np.array(load.default_initial_state, dtype=float)
    x[0] = 20.0 if model == "four_wheel" else 0.02  # Vx or beta
    x[1] = 0.3 if model == "four_wheel" else 0.1  # Vy or r
    u = np.zeros(load.n_input)
    u[:wheels] = 0.04  # steer, rad
    u[-wheels:] = rng.uniform(2500.0, 4500.0, wheels) * (4 // wheels)  # loads, N
    for mu in (0.4, 1.1):
        p = _params()
        p[pv.TYRE_FRICTION] = mu
        xm = np.append(x, mu)
        np.testing.assert_allclose(
            friction.process(xm, u, p, 1e-3)[:-1], load.process(x, u, p, 1e-3), rtol=0, atol=1e-9
        )
        assert friction.process(xm, u, p, 1e-3)[-1] == mu
        np.testing.assert_allclose(
            friction.measure(xm, u, p, False), load.measure(x, u, p, False), rtol=0, atol=1e-9
        )


@functools.cache
def _run(car: str, model: str, which: str) -> tuple[Score, float]:
    """Score of the limit run and the final mu ("friction": generic config, or "load")."""
    values = {**load_yaml(GENERIC[model]), **estimator_parameters(car).parameter_values()}
    if which == "load":
        values.update(model=LOAD[model], **model_defaults(LOAD[model], False))
    mus: list[float] = []
    append = estimate_log.EstimateLog.append

    def keep_mu(self, estimate):  # the last state entry is mu in the friction models
        mus.append(float(estimate.state[-1]))
        return append(self, estimate)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(estimate_log.EstimateLog, "append", keep_mu)
        replay = replay_bag(bag("limit", car), build_configuration(values))
    return score(replay, SCENARIOS["limit"]), (mus[-1] if which == "friction" else np.nan)


@pytest.mark.parametrize("car", TEST_CARS)
def test_four_wheel_friction_state_near_the_limit(car):
    s, mu = _run(car, "four_wheel", "friction")
    assert s.rms_deg <= 0.3  # the target
    assert abs(mu - 0.5) <= 0.05  # the run's road friction
    assert s.rms_deg < 0.5 * _run(car, "four_wheel", "load")[0].rms_deg  # guard


@pytest.mark.parametrize("car", TEST_CARS)
def test_bicycle_friction_state_near_the_limit(car):
    s, mu = _run(car, "bicycle", "friction")
    assert s.rms_deg <= 0.3  # the target
    assert abs(mu - 0.5) <= 0.05  # the run's road friction
