"""A model is one module and one registry line: a toy model through the whole Estimator.

``toy_model`` (in test/) declares a linear 4-state, 2-input, 3-row model with the
package's model interface and registers it; nothing in the package names it. The
Estimator must then run it with every backend exactly as a textbook Kalman filter
would (the UKF of a linear model is the Kalman filter), with the model's input and
measurement mapping, initialisation and published numbers.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import toy_model

from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.models import get_model, model_names
from vehicle_state_estimator.settings import BACKEND_NAMES, UkfScaling, default_settings
from vehicle_state_estimator.signals import VehicleSignals
from vehicle_state_estimator.ukf.kernel import make_kernel

DT = 1e-3


def _run(steps: int, seed: int) -> tuple[list[VehicleSignals], list[np.ndarray], list[np.ndarray]]:
    """Signals of a simulated toy run, with the textbook KF's posterior after each step."""
    rng = np.random.default_rng(seed)
    A, B, H = toy_model.A, toy_model.B, toy_model.H
    Q = np.diag(toy_model.MODEL.default_process_noise)
    R = np.diag(toy_model.MODEL.default_measurement_noise(False))
    truth = np.array([0.3, -0.2, 0.05, 5.2e4])
    signals, xs, ps = [], [], []
    x = P = None
    for k in range(steps):
        u = np.array([0.02 * np.sin(k / 15), 0.5])
        truth = A @ truth + B @ u + rng.normal(0.0, np.sqrt(np.diag(Q)))
        z = H @ truth + rng.normal(0.0, np.sqrt(np.diag(R)))
        mask = np.array([True, k % 4 != 1, True])
        fy = np.array([z[1] if mask[1] else np.nan, z[2], 0.0, 0.0])
        signals.append(
            VehicleSignals(
                stamp=(k + 1) * DT,
                dt=DT,
                speed=10.0,
                yaw_rate=float(z[0]),
                steer=np.array([u[0], 0.0, 0.0, 0.0]),
                fx=np.array([u[1] * 1000.0, 0.0, 0.0, 0.0]),
                fy=fy,
            )
        )
        if x is None:  # the model's init_point: s0 from the first yaw rate
            x = np.array(toy_model.MODEL.default_initial_state)
            x[0] = z[0]
            P = np.diag(toy_model.MODEL.default_initial_covariance)
        x = A @ x + B @ u
        P = A @ P @ A.T + Q
        Hm = H[mask]
        S = Hm @ P @ Hm.T + R[np.ix_(mask, mask)]
        K = P @ Hm.T @ np.linalg.inv(S)
        x = x + K @ (z[mask] - Hm @ x)
        P = (np.eye(4) - K @ Hm) @ P
        xs.append(x.copy())
        ps.append(P.copy())
    return signals, xs, ps


def test_toy_model_is_registered_by_its_module_only():
    assert toy_model.NAME in model_names()
    assert get_model(toy_model.NAME) is toy_model.MODEL
    kernel, other = make_kernel(toy_model.MODEL), make_kernel(get_model("bicycle"))
    assert kernel.estimator_step is not other.estimator_step
    assert make_kernel(toy_model.MODEL) is kernel  # built once per model


@pytest.mark.parametrize("backend", BACKEND_NAMES)
def test_toy_model_through_the_estimator_equals_kalman_filter(backend):
    signals, xs, ps = _run(300, seed=4)
    # alpha = 1 keeps the sigma-point round-off small (alpha = 1e-3 costs ~6 digits)
    settings = replace(default_settings(toy_model.NAME, backend=backend), ukf=UkfScaling(1.0, 2.0))
    est = Estimator(settings)
    assert est.state_names == ("s0", "s1", "s2", "s3")
    assert est.measurement_names == ("z0", "z1", "z2")
    for k, s in enumerate(signals):
        e = est.step(s)
        assert not e.health.held
        want = ("z0", "z2") if k % 4 == 1 else ("z0", "z1", "z2")
        assert e.health.measurements_used == want
        assert e.health.nis_dof == len(want)
    np.testing.assert_allclose(e.state, xs[-1], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(e.covariance, ps[-1], rtol=1e-9, atol=1e-12)
    # published numbers by the model's pack_estimate and stiffness declaration
    assert e.sideslip == e.state[2]
    assert e.sideslip_variance == e.covariance[2, 2]
    assert e.cornering_stiffness == {"toy": e.state[3]}
    assert e.cornering_stiffness_variance == {"toy": e.covariance[3, 3]}
    np.testing.assert_array_equal(e.velocity, [10.0, e.state[1], e.state[0]])
    # log det S of the last update, against the textbook S of the rows used
    H = toy_model.H
    R = np.diag(toy_model.MODEL.default_measurement_noise(False))
    prior = toy_model.A @ ps[-2] @ toy_model.A.T + np.diag(toy_model.MODEL.default_process_noise)
    S = H @ prior @ H.T + R
    assert e.health.innovation_log_det == pytest.approx(np.linalg.slogdet(S)[1], rel=1e-9)
    assert e.health.gated_rows == ()
    assert np.isnan(e.health.excitation)


def test_toy_model_holds_without_speed():
    """A model without a speed state holds when the speed is missing (its declaration)."""
    signals, _, _ = _run(2, seed=1)
    est = Estimator(default_settings(toy_model.NAME))
    s = signals[0]
    held = est.step(
        VehicleSignals(
            stamp=s.stamp, dt=s.dt, speed=float("nan"), yaw_rate=s.yaw_rate,
            steer=s.steer, fx=s.fx, fy=s.fy,
        )
    )  # fmt: skip
    assert held.health.held
    assert "toy_linear model needs Vx" in held.health.hold_reason


def test_a_model_registered_by_a_teams_module_is_a_valid_model_parameter():
    """The parameter table lists the package's models; a check accepts any registered one.

    The table is built when ``parameters`` is imported, which may be before a team's
    module registers its model (here ``toy_model``): the model must still be accepted,
    and the documented list (README, YAML comments, descriptor) must not depend on
    which modules happened to be imported first.
    """
    from vehicle_state_estimator.models import PACKAGE_MODELS
    from vehicle_state_estimator.parameters import SPECS, check_value

    spec = SPECS["model"]
    assert spec.choices == PACKAGE_MODELS
    assert toy_model.NAME not in spec.choices and toy_model.NAME in model_names()
    assert check_value(spec, toy_model.NAME) == toy_model.NAME
    with pytest.raises(ValueError, match=rf"model must be one of .*'{toy_model.NAME}'"):
        check_value(spec, "no_such_model")
