"""Plant wrapper: signs, frames, units and consistency with the plant's own dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("vehiclemodels", reason="the simulator is the optional [sim] extra")
import vehiclemodels.utils.tire_model as package_tyre  # noqa: E402
import vehiclemodels.vehicle_dynamics_mb as package_mb  # noqa: E402

from vehicle_state_estimator.simulation.plant import SimulationDivergedError  # noqa: E402
from vehicle_state_estimator.simulation.runner import SimulationConfig, simulate  # noqa: E402
from vehicle_state_estimator.simulation.truth import (  # noqa: E402
    MIN_SLIP_ANGLE,
    instantaneous_stiffness,
    secant_stiffness,
)
from vehicle_state_estimator.simulation.tyres import (  # noqa: E402
    formula_lateral_smooth,
    smoothed_tyre_model,
)
from vehicle_state_estimator.simulation.vehicles import (  # noqa: E402
    all_estimator_parameters,
    estimator_parameters,
    plant_parameters,
)

RATE = 500.0


@pytest.fixture(scope="module")
def left_step():
    """A 2 deg left step steer at 80 km/h, 3 s at 500 Hz."""
    cfg = SimulationConfig(
        maneuver="step", speed_kmh=80.0, amplitude_deg=2.0, duration=3.0, rate_hz=RATE,
        truth_rate_hz=100.0, settle_time=1.5,
    )  # fmt: skip
    return simulate(cfg)


def test_left_turn_signs(left_step):
    r = left_step
    late = r.t > 2.0
    assert np.all(r.steer[late, :2] > 0.0)
    assert np.all(r.steer[:, 2:] == 0.0)
    assert np.all(r.yaw_rate[late] > 0.05)  # counter-clockwise
    assert np.all(r.ay[late] > 3.0)  # towards the left
    assert np.all(r.fy[late] > 0.0)  # all four tyres push left
    assert np.all(r.alpha[late] > 0.0)  # Fy = C*alpha, C > 0
    assert np.all(r.vy[late] < 0.0)  # high speed: rear slides out, beta < 0 (ISO physics)
    np.testing.assert_allclose(r.sideslip, np.arctan2(r.vy, r.vx), atol=1e-15)
    assert np.all(r.roll[late] > 0.0)  # body rolls to the right (outwards)
    assert np.all(r.fz[late, 0] < r.fz[late, 1])  # inner (left) wheels unloaded
    assert np.all(r.fz[late, 2] < r.fz[late, 3])
    # the path bends left in the global frame too
    assert r.y[-1] > 1.0 and r.yaw[-1] > 0.0
    # steady speed held by the controller, Vx in m/s
    np.testing.assert_allclose(r.vx, 80.0 / 3.6, atol=0.3)


def test_units_plausible(left_step):
    r = left_step
    p = plant_parameters("bmw_320i")
    np.testing.assert_allclose(np.sum(r.fz[0]), p.m * 9.81, rtol=0.01)  # loads in N
    assert np.all(np.abs(r.steer) < math.radians(3.0))  # rad


def test_slip_angle_matches_spec_formula(left_step):
    r = left_step
    e = estimator_parameters("bmw_320i")
    vx, vy, yr = r.vx, r.vy, r.yaw_rate
    spec = np.column_stack(
        [
            r.steer[:, 0] - np.arctan((vy + e.lf * yr) / (vx - e.track_front * yr / 2)),
            r.steer[:, 1] - np.arctan((vy + e.lf * yr) / (vx + e.track_front * yr / 2)),
            r.steer[:, 2] - np.arctan((vy - e.lr * yr) / (vx - e.track_rear * yr / 2)),
            r.steer[:, 3] - np.arctan((vy - e.lr * yr) / (vx + e.track_rear * yr / 2)),
        ]
    )
    steady = r.t > 2.0  # the plant adds small unsprung-roll terms while the body rolls
    np.testing.assert_allclose(r.alpha[steady], spec[steady], atol=math.radians(0.05))


def _central(values: np.ndarray, dt: float) -> np.ndarray:
    return (values[2:] - values[:-2]) / (2.0 * dt)


def test_forces_explain_the_plant_accelerations(left_step):
    """Recomputed tyre forces / m equal the plant's accelerations from finite differences.

    SAE states: x[3] = Vx, x[5] = r, x[10] = Vy (sprung), x[15]/x[20] = front/rear
    unsprung Vy. ay_i = dVy_i/dt + Vx*r per body; the whole car is mass weighted.
    """
    r = left_step
    p = plant_parameters("bmw_320i")
    x = r.states
    dt = 1.0 / RATE
    vx, yaw_rate = x[1:-1, 3], x[1:-1, 5]
    ay_bodies = [_central(x[:, i], dt) + vx * yaw_rate for i in (10, 15, 20)]
    ay_sae = (p.m_s * ay_bodies[0] + p.m_uf * ay_bodies[1] + p.m_ur * ay_bodies[2]) / p.m
    ay_fd = -ay_sae  # SAE -> REP-103
    np.testing.assert_allclose(r.ay[1:-1], ay_fd, atol=0.02)
    # the sprung-mass-only lateral acceleration is close to it (roll / compliance dynamics)
    np.testing.assert_allclose(r.ay[1:-1], -ay_bodies[0], atol=0.5)
    # longitudinal: dVx/dt - r*Vy = sum(Fbx)/m
    ax_fd = _central(x[:, 3], dt) - yaw_rate * x[1:-1, 10]
    np.testing.assert_allclose(r.ax[1:-1], ax_fd, atol=0.02)
    # yaw: Iz dr/dt = sum(x_i Fby_i - y_i Fbx_i), REP-103 wheel positions
    e = estimator_parameters("bmw_320i")
    xi = np.array([e.lf, e.lf, -e.lr, -e.lr])
    yi = np.array([e.track_front, -e.track_front, e.track_rear, -e.track_rear]) / 2
    moment = np.sum(xi * r.fby - yi * r.fbx, axis=1)
    np.testing.assert_allclose(moment[1:-1] / e.yaw_inertia, _central(r.yaw_rate, dt), atol=0.02)


def test_stiffness_truth(left_step):
    r = left_step
    sec = secant_stiffness(r)
    inst = instantaneous_stiffness(r)
    late = r.t > 2.0
    np.testing.assert_allclose(sec[late, 0], r.fy[late, 0] / r.alpha[late, 0])
    mean_front = 0.5 * (r.alpha[late, 0] + r.alpha[late, 1])
    np.testing.assert_allclose(sec[late, 4], (r.fy[late, 0] + r.fy[late, 1]) / mean_front)
    assert np.all(sec[late] > 0.0)
    assert np.all(np.isnan(sec[np.abs(r.alpha[:, 0]) < MIN_SLIP_ANGLE, 0]))
    # instantaneous: positive, the axle is the sum, and below the secant once the curve bends
    assert np.all(inst > 0.0)
    np.testing.assert_allclose(inst[:, 4], inst[:, 0] + inst[:, 1])
    assert np.all(inst[late, 1] < sec[late, 1])
    # proportional to load (the package has no load degression): C/Fz nearly constant
    ratio = inst[0, :4] / r.fz[0]
    np.testing.assert_allclose(ratio, ratio.mean(), rtol=0.03)


def test_mu_scales_peak_coefficients():
    p1 = plant_parameters("bmw_320i", 1.0)
    p5 = plant_parameters("bmw_320i", 0.5)
    assert p5.tire.p_dy1 == pytest.approx(0.5 * p1.tire.p_dy1)
    assert p5.tire.p_dx1 == pytest.approx(0.5 * p1.tire.p_dx1)
    assert plant_parameters("bmw_320i").tire.p_dy1 == p1.tire.p_dy1  # no shared state


def test_smoothed_camber_sign():
    tire = plant_parameters("bmw_320i").tire
    alpha, fz = 0.0, 4000.0
    for gamma in (-0.05, -0.01, 0.01, 0.05):  # far from zero: identical to the package
        expected = package_tyre.formula_lateral(alpha, gamma, fz, tire)
        np.testing.assert_allclose(
            formula_lateral_smooth(alpha, gamma, fz, tire), expected, rtol=1e-6
        )
    # continuous across zero: the package jumps by ~100 N, the smoothed one does not
    jump_pkg = (
        package_tyre.formula_lateral(alpha, 1e-7, fz, tire)[0]
        - package_tyre.formula_lateral(alpha, -1e-7, fz, tire)[0]
    )
    jump_smooth = (
        formula_lateral_smooth(alpha, 1e-7, fz, tire)[0]
        - formula_lateral_smooth(alpha, -1e-7, fz, tire)[0]
    )
    assert abs(jump_pkg) > 100.0
    assert abs(jump_smooth) < 1.0
    # the swap is scoped
    before = package_mb.tireModel
    with smoothed_tyre_model():
        assert package_mb.tireModel.formula_lateral is formula_lateral_smooth
    assert package_mb.tireModel is before


BLOW_UPS = [
    # (manoeuvre, amplitude deg, mu, duration s, expected message)
    ("sine", 5.0, 0.3, 4.0, "spinning"),  # mu 0.3 at 120 km/h: the car spins
    ("step", 8.0, 1.0, 3.0, "wheel lift"),  # huge dry step at 120 km/h: the inner rear lifts
]


@pytest.mark.parametrize(("maneuver", "amplitude", "mu", "duration", "message"), BLOW_UPS)
def test_blown_up_run_raises(maneuver, amplitude, mu, duration, message):
    cfg = SimulationConfig(
        maneuver=maneuver, speed_kmh=120.0, mu=mu, amplitude_deg=amplitude, frequency_hz=0.7,
        duration=duration, rate_hz=200.0, truth_rate_hz=100.0, settle_time=1.5,
    )  # fmt: skip
    with pytest.raises(SimulationDivergedError, match=message):
        simulate(cfg)


def test_estimator_parameters():
    bmw = estimator_parameters("bmw_320i")
    p = plant_parameters("bmw_320i")
    assert bmw.mass == pytest.approx(p.m_s + p.m_uf + p.m_ur, rel=1e-6)
    assert bmw.yaw_inertia == p.I_z
    assert (bmw.lf, bmw.lr, bmw.track_front, bmw.track_rear) == (p.a, p.b, p.T_f, p.T_r)
    assert set(all_estimator_parameters()) == {"bmw_320i", "ford_escort", "vw_vanagon"}
    with pytest.raises(ValueError):
        estimator_parameters("trabant")
