"""Process and measurement models against hand-written SPEC formulas (one Euler step)."""

import math

import numpy as np
import pytest

from vehicle_state_estimator.models import bicycle, four_wheel, measurement_names, state_names
from vehicle_state_estimator.models.parameters import parameter_vector
from vehicle_state_estimator.settings import VehicleParameters

M, IZ, LF, LR = 1530.0, 2315.3, 1.110, 1.670
DT = 1e-3


def test_names_and_lengths():
    assert state_names("bicycle") == ("beta", "r", "c_front", "c_rear")
    assert len(state_names("four_wheel")) == 11
    assert len(measurement_names("bicycle", False)) == 3
    assert measurement_names("bicycle", True)[0] == "beta"
    assert len(measurement_names("four_wheel", False)) == 6
    assert measurement_names("four_wheel", True)[:3] == ("vx", "vy", "r")
    with pytest.raises(ValueError, match="model"):
        state_names("tricycle")


def _bicycle_by_hand(beta, r, caf, car, df, dr, fxf, fxr, vx):
    af = df - beta - LF * r / vx
    ar = dr - beta + LR * r / vx
    fyf, fyr = caf * af, car * ar
    front = fyf * math.cos(df) + fxf * math.sin(df)
    rear = fyr * math.cos(dr) + fxr * math.sin(dr)
    beta_k = beta + DT * ((front + rear) / (M * vx) - r)
    r_k = r + DT * (LF * front - LR * rear) / IZ
    return [beta_k, r_k, caf, car], [r, fyf, fyr]


def test_bicycle_euler_step():
    x = np.array([0.01, 0.1, 1.0e5, 1.2e5])
    u = np.array([0.03, -0.005, 200.0, 100.0])
    p = parameter_vector(VehicleParameters(), 20.0)
    want_x, want_z = _bicycle_by_hand(*x, *u, 20.0)
    # hand numbers for the front slip: 0.03 - 0.01 - 1.11*0.1/20 = 0.01445 rad
    assert want_z[1] == pytest.approx(1.0e5 * 0.01445, rel=1e-12)
    np.testing.assert_allclose(bicycle.MODEL.process(x, u, p, DT), want_x, rtol=1e-13)
    np.testing.assert_allclose(bicycle.MODEL.measure(x, u, p, False), want_z, rtol=1e-13)
    np.testing.assert_allclose(bicycle.MODEL.measure(x, u, p, True), [0.01, *want_z], rtol=1e-13)
    out = np.empty(4)
    bicycle.process_points(x[None, :], u, p, DT, out[None, :])
    np.testing.assert_allclose(out, want_x, rtol=1e-13)
    zo = np.empty(4)
    bicycle.measure_point(x, u, p, True, zo)
    np.testing.assert_allclose(zo, [0.01, *want_z], rtol=1e-13)
    # vectorised over sigma points = row by row
    X = np.vstack([x, x * 1.01])
    np.testing.assert_allclose(
        bicycle.MODEL.process(X, u, p, DT)[1], bicycle.MODEL.process(x * 1.01, u, p, DT)
    )


def _four_wheel_by_hand(x, u, ef, er, sigma):
    vx, vy, r = x[0], x[1], x[2]
    pos = [(LF, ef / 2), (LF, -ef / 2), (-LR, er / 2), (-LR, -er / 2)]
    sfx = sfy = mz = 0.0
    fy_next = []
    for i, (xi, yi) in enumerate(pos):
        d, fx, fy, c = u[i], u[4 + i], x[3 + i], x[7 + i]
        fbx = fx * math.cos(d) - fy * math.sin(d)
        fby = fx * math.sin(d) + fy * math.cos(d)
        sfx += fbx
        sfy += fby
        mz += xi * fby - yi * fbx
        alpha = d - math.atan((vy + xi * r) / (vx - yi * r))
        if sigma > 0:
            g = min(DT * vx / sigma, 1.0)
            fy_next.append(fy + g * (c * alpha - fy))
        else:
            fy_next.append(c * alpha)
    return [
        vx + DT * (vy * r + sfx / M),
        vy + DT * (-vx * r + sfy / M),
        r + DT * mz / IZ,
        *fy_next,
        *x[7:],
    ]


@pytest.mark.parametrize(
    "ef,er,sigma", [(1.55, 1.55, 0.0), (1.60, 1.48, 0.0), (1.60, 1.48, 0.5), (1.55, 1.55, 1e-4)]
)
def test_four_wheel_euler_step(ef, er, sigma):
    x = np.array([22.0, 0.3, 0.2, 1500.0, 1300.0, 1100.0, 900.0, 5e4, 5.5e4, 7e4, 7.5e4])
    u = np.array([0.04, 0.035, 0.001, -0.001, 300.0, 250.0, -100.0, 50.0])
    veh = VehicleParameters(track_front=ef, track_rear=er, relaxation_length=sigma)
    p = parameter_vector(veh, 0.0)
    want = _four_wheel_by_hand(x, u, ef, er, sigma)
    np.testing.assert_allclose(four_wheel.MODEL.process(x, u, p, DT), want, rtol=1e-13)
    out = np.empty(11)
    four_wheel.process_points(x[None, :], u, p, DT, out[None, :])
    np.testing.assert_allclose(out, want, rtol=1e-13)
    np.testing.assert_allclose(
        four_wheel.MODEL.process(np.vstack([x, x]), u, p, DT)[1], want, rtol=1e-13
    )
    # measurement: states read directly
    np.testing.assert_array_equal(four_wheel.MODEL.measure(x, u, p, False), x[[0, 2, 3, 4, 5, 6]])
    zo = np.empty(7)
    four_wheel.measure_point(x, u, p, True, zo)
    np.testing.assert_array_equal(zo, x[:7])


def test_four_wheel_hand_number_fl_slip():
    # FL slip with Vx 20, Vy 0.5, r 0.2, lf 1.11, Ef/2 0.775, steer 0.05:
    # 0.05 - atan((0.5 + 0.222)/(20 - 0.155)) = 0.05 - atan(0.722/19.845)
    x = np.array([20.0, 0.5, 0.2, 0, 0, 0, 0, 6e4, 6e4, 6e4, 6e4])
    u = np.array([0.05, 0.05, 0, 0, 0, 0, 0, 0])
    p = parameter_vector(VehicleParameters(), 0.0)
    fl = 6e4 * (0.05 - math.atan(0.722 / 19.845))
    assert four_wheel.MODEL.process(x, u, p, DT)[3] == pytest.approx(fl, rel=1e-12)
    assert fl == pytest.approx(818.04, abs=0.05)  # atan(0.036382) = 0.036366


def test_relaxation_lags_and_clips():
    x = np.array([20.0, 0.0, 0.0, 0, 0, 0, 0, 6e4, 6e4, 6e4, 6e4])
    u = np.array([0.01, 0.01, 0, 0, 0, 0, 0, 0])
    inst = four_wheel.MODEL.process(x, u, parameter_vector(VehicleParameters(), 0.0), DT)[3]
    lag = four_wheel.MODEL.process(
        x, u, parameter_vector(VehicleParameters(relaxation_length=0.5), 0.0), DT
    )[3]
    # tau = 0.5/20 = 0.025 s, factor dt/tau = 0.04
    assert lag == pytest.approx(0.04 * inst, rel=1e-12)
    tiny = four_wheel.MODEL.process(
        x, u, parameter_vector(VehicleParameters(relaxation_length=1e-6), 0.0), DT
    )[3]
    assert tiny == pytest.approx(inst, rel=1e-12)  # factor clipped to 1


def test_axle_slip_angles():
    p = parameter_vector(VehicleParameters(), 20.0)
    a = bicycle.MODEL.axle_slip_angles(
        np.array([0.01, 0.1, 1e5, 1e5]), np.array([0.03, 0, 0, 0]), p
    )
    np.testing.assert_allclose(a, [0.03 - 0.01 - LF * 0.1 / 20, -0.01 + LR * 0.1 / 20])
