"""Instantaneous cornering stiffness dFy/dalpha and saturation per tyre (models.tyre_state).

Checked against the models' own tyre forces: dFy/dalpha equals the central difference
of the process model's tyre force w.r.t. the wheel's steer (alpha = delta - ...), and
the saturation indicator is 0 at zero slip and 1 at the slip of the force peak,
tan(pi / (2 Cs)) Cs mu / c.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.models import load_tyre as lt
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.tyre_state import tyre_state


def _parameters(mu: float) -> np.ndarray:
    p = np.zeros(pv.SIZE)
    p[pv.MASS], p[pv.YAW_INERTIA], p[pv.LF], p[pv.LR] = 1300.0, 2000.0, 1.2, 1.4
    p[pv.TRACK_FRONT] = p[pv.TRACK_REAR] = 1.5
    p[pv.SPEED], p[pv.TYRE_FRICTION], p[pv.TYRE_SHAPE] = 20.0, mu, 1.35
    return p


def _case(model: str, mu: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    spec = get_model(model)
    x = np.array(spec.default_initial_state, dtype=float)
    u = np.zeros(spec.n_input)
    if model.startswith("four_wheel"):
        x[0], x[1], x[2] = 20.0, -0.3, 0.25  # Vx, Vy m/s, r rad/s
        x[7:11] = (21.0, 19.0, 23.0, 18.0)  # c, 1/rad
        u[:4] = (0.05, 0.048, 0.0, 0.0)
        u[8:12] = (4200.0, 2600.0, 3600.0, 2400.0)
    else:
        x[0], x[1], x[2], x[3] = -0.01, 0.25, 20.0, 22.0  # beta, r, cf, cr
        u[0] = 0.05
        u[4:6] = (6800.0, 6000.0)
    if model.endswith("friction"):
        x[-1] = mu
    return x, u, _parameters(mu)


def _tyre_forces(model: str, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Tyre forces of the model at (x, u): the four-wheel f's Fy states, the bicycle's h rows."""
    spec = get_model(model)
    if model.startswith("four_wheel"):
        return spec.process(x, u, p, 1e-3)[3:7]
    return spec.measure(x, u, p, False)[1:3]


@pytest.mark.parametrize(
    "model", ["four_wheel_load", "four_wheel_friction", "bicycle_load", "bicycle_friction"]
)
@pytest.mark.parametrize("mu", [0.5, 1.0])
def test_slope_is_the_derivative_of_the_model_force(model, mu):
    x, u, p = _case(model, mu)
    slope, saturation = tyre_state(model, x, u, p)
    h = 1e-6
    for i in range(len(slope)):
        up, down = u.copy(), u.copy()
        up[i] += h
        down[i] -= h
        numeric = (_tyre_forces(model, x, up, p)[i] - _tyre_forces(model, x, down, p)[i]) / (2 * h)
        assert slope[i] == pytest.approx(numeric, rel=1e-5, abs=1e-3)
    assert np.all(saturation > 0.0) and np.all(saturation < 1.5)
    if mu == 0.5:  # the same slips are nearer the peak on a slippery road
        assert np.all(saturation > tyre_state(model, *_case(model, 1.0))[1])


def test_saturation_is_zero_in_the_linear_range_and_one_at_the_peak():
    c, fz, mu, cs = 20.0, 3000.0, 0.8, 1.35
    peak = math.tan(math.pi / (2 * cs)) * cs * mu / c
    assert lt.saturation(0.0, fz, c, mu, cs) == 0.0
    assert lt.saturation(peak, fz, c, mu, cs) == pytest.approx(1.0, abs=1e-12)
    assert lt.force(peak, fz, c, mu, cs) == pytest.approx(mu * fz, rel=1e-12)
    assert lt.saturation(1.5 * peak, fz, c, mu, cs) > 1.0


def test_models_without_a_force_peak_have_no_tyre_state():
    x, u, p = _case("four_wheel_load", 1.0)
    assert tyre_state("four_wheel", x[:11], u[:8], p) is None
