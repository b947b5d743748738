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
from vehicle_state_estimator.signals import WHEELS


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


def _estimates(config: str) -> list:
    """Estimates of the generic config over 0.5 s of a constant left turn (1 kHz)."""
    from pathlib import Path

    from vehicle_state_estimator.estimator import Estimator
    from vehicle_state_estimator.parameters import build_configuration, load_yaml
    from vehicle_state_estimator.signals import VehicleSignals

    root = Path(__file__).resolve().parents[1]
    values = {**load_yaml(root / "config" / config)}
    estimator = Estimator(build_configuration(values).filter)
    out = []
    for k in range(500):
        out.append(
            estimator.step(
                VehicleSignals(
                    stamp=k * 1e-3,
                    dt=1e-3,
                    speed=20.0,
                    yaw_rate=0.2,
                    steer=np.array([0.03, 0.028, 0.0, 0.0]),
                    fx=np.zeros(4),
                    fy=np.array([2200.0, 1400.0, 1900.0, 1200.0]),
                    fz=np.array([4300.0, 3100.0, 3900.0, 2800.0]),
                    sensor_vx=math.nan,
                    sensor_vy=math.nan,
                )
            )  # fmt: skip
        )
    return out


def test_the_estimate_carries_each_tyres_slope_and_saturation():
    estimate = _estimates("four_wheel.yaml")[-1]
    x = estimate.state
    assert set(estimate.tyre_slope) == set(estimate.cornering_stiffness)
    vx, vy, r = estimate.velocity
    names = list(estimate.state_names)
    mu = x[names.index("mu")]
    settings_p = _parameters(mu)  # the checks below use the generic vehicle block
    from vehicle_state_estimator.parameters import defaults

    d = defaults()
    lf, lr = d["vehicle.cog_to_front_axle"], d["vehicle.cog_to_rear_axle"]
    half = 0.5 * d["vehicle.track_front"], 0.5 * d["vehicle.track_rear"]
    positions = ((lf, half[0]), (lf, -half[0]), (-lr, half[1]), (-lr, -half[1]))
    steer = (0.03, 0.028, 0.0, 0.0)
    loads = (4300.0, 3100.0, 3900.0, 2800.0)
    for i, tyre in enumerate(WHEELS):
        xi, yi = positions[i]
        alpha = steer[i] - math.atan((vy + xi * r) / (vx - yi * r))
        c = x[names.index(f"c_{tyre}")]
        cs = settings_p[pv.TYRE_SHAPE]
        # the measured loads, low-passed by the filter (50 ms): settled after 0.5 s
        assert estimate.tyre_slope[tyre] == pytest.approx(
            lt.slope(alpha, loads[i], c, mu, cs), rel=1e-4
        )
        assert estimate.tyre_saturation[tyre] == pytest.approx(
            lt.saturation(alpha, loads[i], c, mu, cs), rel=1e-4, abs=1e-6
        )


def test_bicycle_estimate_carries_the_axles_and_the_plain_model_none():
    estimate = _estimates("bicycle.yaml")[-1]
    assert set(estimate.tyre_slope) == {"front", "rear"}
    assert all(0.0 < v < 1.0 for v in estimate.tyre_saturation.values())
    assert _estimates("d_class_sedan.yaml")[-1].tyre_slope is None


class _Publisher:
    def __init__(self, topic: str) -> None:
        self.topic, self.messages = topic, []

    def publish(self, message) -> None:
        self.messages.append(message)

    def get_subscription_count(self) -> int:
        return 1


class _Node:
    """The two calls EstimatePublishers makes of an rclpy node."""

    def __init__(self) -> None:
        self.publishers: dict[str, _Publisher] = {}

    def create_publisher(self, _type, topic: str, _qos) -> _Publisher:
        self.publishers[topic] = _Publisher(topic)
        return self.publishers[topic]


@pytest.mark.parametrize(("config", "model"), [("four_wheel.yaml", "four_wheel_friction")])
def test_tyre_topics_carry_slope_and_saturation(config, model):
    pytest.importorskip("rclpy")
    from vehicle_state_estimator.ros.outputs import EstimatePublishers

    node = _Node()
    outputs = EstimatePublishers(node, model, "base_link", 1)
    estimate = _estimates(config)[-1]
    assert outputs.publish(estimate)
    for tyre in WHEELS:
        (message,) = node.publishers[f"~/tyre/{tyre}"].messages
        assert message.vector.x == estimate.tyre_slope[tyre]  # N/rad
        assert message.vector.y == estimate.tyre_saturation[tyre]
        assert message.header.frame_id == "base_link"
    plain = EstimatePublishers(_Node(), "four_wheel", "base_link", 1)
    assert plain._tyre == {}  # the linear tyre has no force peak: no tyre topics
