"""UKF core: sigma points, linear-case exactness, covariance health."""

import dataclasses

import numpy as np
import pytest
import toy_model

from vehicle_state_estimator.models.parameters import SPEED
from vehicle_state_estimator.settings import UkfScaling, default_settings
from vehicle_state_estimator.ukf import health
from vehicle_state_estimator.ukf.backend import StepInputs, UkfProblem
from vehicle_state_estimator.ukf.backends import make_backend
from vehicle_state_estimator.ukf.filterpy_backend import FilterpyUkf
from vehicle_state_estimator.ukf.numba_ukf import NumbaUkf
from vehicle_state_estimator.ukf.numpy_ukf import NumpyUkf
from vehicle_state_estimator.ukf.sigma_points import merwe_weights, sigma_points


@pytest.mark.parametrize("n", [4, 11])
@pytest.mark.parametrize(
    "scaling", [UkfScaling(), UkfScaling(0.5, 2.0, 1.0), UkfScaling(1.0, 0, 0)]
)
def test_weights_and_points_reproduce_gaussian(n, scaling):
    wm, wc, gamma = merwe_weights(n, scaling)
    assert wm.sum() == pytest.approx(1.0, abs=1e-9)
    lam = scaling.alpha**2 * (n + scaling.kappa) - n
    assert gamma == pytest.approx(np.sqrt(n + lam))
    assert wc[0] - wm[0] == pytest.approx(1 - scaling.alpha**2 + scaling.beta)
    rng = np.random.default_rng(n)
    a = rng.normal(size=(n, n))
    P = a @ a.T + n * np.eye(n)
    x = rng.normal(size=n)
    chi = sigma_points(x, np.linalg.cholesky(P), gamma)
    assert chi.shape == (2 * n + 1, n)
    mean = wm @ chi
    d = chi - mean
    cov = (d.T * wc) @ d
    np.testing.assert_allclose(
        mean, x, rtol=0, atol=1e-9 * (1 + np.abs(x).max()) / scaling.alpha**2
    )
    np.testing.assert_allclose(cov, P, rtol=1e-6 if scaling.alpha < 0.01 else 1e-12, atol=1e-9)


# --- linear model (test/toy_model.py) through the UKF core vs a textbook Kalman filter
A, B, H = toy_model.A, toy_model.B, toy_model.H
BACKEND_CLASSES = {"numpy": NumpyUkf, "numba": NumbaUkf, "filterpy": FilterpyUkf}


def _linear_problem(scaling):
    s = dataclasses.replace(default_settings(toy_model.NAME), ukf=scaling)
    pb = UkfProblem.from_settings(s)
    R = np.diag([0.04, 0.09, 0.01])
    n = 4
    return dataclasses.replace(
        pb, R=R, angle_x=np.zeros(n, bool), lo=np.full(n, -np.inf), hi=np.full(n, np.inf)
    )


@pytest.mark.parametrize("backend", sorted(BACKEND_CLASSES))
@pytest.mark.parametrize("scaling", [UkfScaling(), UkfScaling(1.0, 2.0, 0.0)])
def test_linear_case_equals_textbook_kalman_filter(scaling, backend):
    pb = _linear_problem(scaling)
    ukf = BACKEND_CLASSES[backend](pb)
    rng = np.random.default_rng(5)
    Q = np.diag([1e-4, 2e-4, 1e-5, 3e-4])
    x = np.array([1.0, -0.5, 0.2, 0.0])
    P = np.diag([1.0, 2.0, 0.5, 1.0])
    xk, Pk = x.copy(), P.copy()
    for k in range(200):
        u = np.array([np.sin(k / 10), 1.0, 0, 0])
        z = rng.normal(size=3)
        mask = np.array([True, k % 3 != 0, True])
        r = ukf.step(x, P, StepInputs(u, np.zeros(8), 1e-3, z, mask, Q, np.zeros(4, bool)))
        x, P = r.x, r.P
        # textbook KF
        xk = A @ xk + B @ u[:2]
        Pk = A @ Pk @ A.T + Q
        Hm = H[mask]
        S = Hm @ Pk @ Hm.T + pb.R[np.ix_(mask, mask)]
        K = Pk @ Hm.T @ np.linalg.inv(S)
        xk = xk + K @ (z[mask] - Hm @ xk)
        Pk = (np.eye(4) - K @ Hm) @ Pk
        assert r.used == mask.sum()
    np.testing.assert_allclose(x, xk, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(P, Pk, rtol=1e-9, atol=1e-10)
    assert r.log_det == pytest.approx(np.linalg.slogdet(S)[1], rel=1e-6)


def test_frozen_rows_keep_state_and_use_general_covariance():
    pb = _linear_problem(UkfScaling(1.0, 2.0, 0.0))
    ukf = NumpyUkf(pb)
    Q = np.eye(4) * 1e-4
    x = np.zeros(4)
    P = np.eye(4)
    freeze = np.array([False, False, True, False])
    z = np.array([1.0, 1.0, 1.0])
    r = ukf.step(x, P, StepInputs(np.zeros(4), np.zeros(8), 1e-3, z, np.ones(3, bool), Q, freeze))
    xp = A @ x
    Pp = A @ P @ A.T + Q
    S = H @ Pp @ H.T + pb.R
    K = Pp @ H.T @ np.linalg.inv(S)
    K[2] = 0.0
    ImKH = np.eye(4) - K @ H
    joseph = ImKH @ Pp @ ImKH.T + K @ pb.R @ K.T
    assert r.x[2] == pytest.approx(xp[2])
    np.testing.assert_allclose(r.P, joseph, rtol=1e-9, atol=1e-12)


# --- health ------------------------------------------------------------------------
def test_cholesky_into_matches_numpy_and_flags_failure():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(6, 6))
    P = a @ a.T + np.eye(6)
    L = np.empty((6, 6))
    assert health.cholesky_into(P, L, 6)
    np.testing.assert_allclose(L, np.linalg.cholesky(P), rtol=1e-12)
    bad = P.copy()
    bad[0, 0] = -1.0
    assert not health.cholesky_into(bad, L, 6)
    bad[0, 0] = np.nan
    assert not health.cholesky_into(bad, L, 6)


def test_cholesky_into_factors_the_leading_block_only():
    """The update factors the m x m leading block of an S laid out for every row."""
    rng = np.random.default_rng(2)
    a = rng.normal(size=(4, 4))
    S = np.full((6, 6), np.nan)  # entries outside the block must not be read
    S[:4, :4] = a @ a.T + np.eye(4)
    L = np.full((6, 6), -7.0)
    assert health.cholesky_into(S, L, 4)
    np.testing.assert_allclose(L[:4, :4], np.linalg.cholesky(S[:4, :4]), rtol=1e-12)
    assert (L[4:, :] == -7.0).all() and (L[:, 4:] == -7.0).all()  # nothing written outside


@pytest.mark.parametrize("impl", ["numpy", "numba"])
def test_repair_makes_pd_and_keeps_healthy_matrix(impl):
    fn = health.repair_covariance if impl == "numpy" else health.repair_covariance_jit
    P = np.diag([1e-8, 1.0, 1e9])
    np.testing.assert_allclose(fn(P, np.ones(3)), P, rtol=1e-8)
    broken = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, -5.0]])
    rep = fn(broken, np.array([1.0, 1.0, 7.0]))
    assert np.all(np.linalg.eigvalsh(rep) > 0)
    np.testing.assert_allclose(rep, rep.T)
    assert rep[2, 2] == pytest.approx(7.0)  # negative variance replaced by the fallback


def test_wrap_angle():
    np.testing.assert_allclose(
        health.wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi / 2, 0.1])),
        [np.pi, np.pi, -np.pi / 2, 0.1],
    )
    assert health.wrap_angle_scalar(-np.pi) == pytest.approx(np.pi)


@pytest.mark.parametrize("backend", ["numba", "numpy", "filterpy"])
def test_backend_repairs_broken_covariance(backend):
    s = default_settings("four_wheel", backend=backend)
    be = make_backend(s)
    x = np.array(s.initial_state, dtype=float)
    P = np.array(s.initial_covariance, dtype=float)
    P[0, 1] = P[1, 0] = 10.0  # |corr| > 1: indefinite
    z = np.array([20.0, 0.0, 0, 0, 0, 0])
    params = UkfProblem.from_settings(s).params_template
    inputs = StepInputs(
        np.zeros(8), params, 1e-3, z, np.ones(6, bool), s.process_noise, np.zeros(11, bool)
    )
    r = be.step(x, P, inputs)
    assert r.status == health.REPAIRED
    assert np.all(np.isfinite(r.x)) and np.all(np.linalg.eigvalsh(r.P) > 0)
    P[2, 2] = np.nan
    r = be.step(x, P, inputs)
    assert r.status == health.FAILED


@pytest.mark.parametrize("mv", [False, True])
@pytest.mark.parametrize("scaling", [UkfScaling(), UkfScaling(1.0, 2.0, 0.0)])
def test_linear_measurement_shortcut_equals_sigma_point_moments(mv, scaling):
    """Four-wheel h picks states: zp = xp[sel], S = Pp[sel, sel] + R, Pxz = Pp[:, sel].

    The numba kernel uses these instead of sigma points through h; here they are
    checked against the kernel's own sigma-point moments (round-off only: with the
    published alpha = 1e-3 the sigma-point sums lose ~6 digits).
    """
    from vehicle_state_estimator.models import bicycle, four_wheel
    from vehicle_state_estimator.ukf.kernel import make_kernel

    st = dataclasses.replace(default_settings("four_wheel", measure_velocity=mv), ukf=scaling)
    pb = UkfProblem.from_settings(st)
    n, m = pb.n, pb.m
    sel = np.array(four_wheel.MODEL.measured_states(mv), dtype=float)
    assert pb.linear_h
    np.testing.assert_array_equal(pb.h_sel, sel)
    assert bicycle.MODEL.measured_states(mv) is None
    np.testing.assert_array_equal(
        four_wheel.MODEL.measure(np.arange(n, dtype=float), np.zeros(8), np.zeros(8), mv), sel
    )
    rng = np.random.default_rng(7)
    sd = np.array([20.0, 0.5, 0.2, *(3e2,) * 4, *(5e3,) * 4])
    a = rng.normal(size=(n, n))
    Pp = (a @ a.T + n * np.eye(n)) * np.outer(sd, sd) / n
    xp = np.array([25.0, 0.3, 0.1, 800.0, -700.0, 1200.0, -900.0, 6e4, 6e4, 9e4, 9e4])
    L = np.linalg.cholesky(Pp)
    p = np.array(pb.params_template, dtype=float)
    p[SPEED] = xp[0]
    ns = 2 * n + 1
    S = np.array(pb.R, dtype=float)
    Pxz = np.empty((n, m))
    zp = np.empty(m)
    make_kernel(four_wheel.MODEL).sigma_update_moments(  # the kernel's sigma-point branch
        xp, L, np.zeros(8), p, pb.weights.gamma, pb.weights.wm, pb.weights.wc,
        np.arange(m, dtype=float), m, np.zeros(n), np.zeros(m), False, False, mv,
        np.empty((ns, n)), np.empty(m), np.empty((ns, m)), zp, np.empty(n), np.empty(m), S, Pxz,
    )  # fmt: skip
    isel = sel.astype(int)
    rtol = 1e-5 if scaling.alpha < 0.01 else 1e-12
    scale = np.sqrt(np.outer(np.diag(Pp), np.diag(Pp)))
    assert np.max(np.abs(zp - xp[isel]) / sd[isel]) < rtol
    assert np.max(np.abs(S - (Pp[np.ix_(isel, isel)] + pb.R)) / scale[np.ix_(isel, isel)]) < rtol
    assert np.max(np.abs(Pxz - Pp[:, isel]) / scale[:, isel]) < rtol
