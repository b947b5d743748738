"""Estimator behaviour: convergence, holds, masking, health, settings, retune, reset."""

import dataclasses
import math

import numpy as np
import pytest
from conftest import CORE_STIFFNESS
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.models import four_wheel
from vehicle_state_estimator.models.parameters import parameter_vector
from vehicle_state_estimator.models.synthetic import generate, ramp_hold_steer
from vehicle_state_estimator.settings import (
    FilterSettings,
    UkfScaling,
    VehicleParameters,
    default_settings,
)
from vehicle_state_estimator.signals import AXLES, WHEELS, VehicleSignals


def _run(est, signals):
    return [est.step(s) for s in signals]


def _sig(**kw):
    base = dict(
        stamp=0.0,
        dt=1e-3,
        speed=20.0,
        yaw_rate=0.05,
        steer=np.array([0.02, 0.02, 0, 0]),
        fx=np.zeros(4),
        fy=np.array([600.0, 550.0, 500.0, 450.0]),
    )
    base.update(kw)
    return VehicleSignals(**base)


@pytest.fixture(scope="module")
def core_estimators():
    return {m: Estimator(default_settings(m)) for m in ("bicycle", "four_wheel")}


# --- convergence on model-generated data --------------------------------------------
@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_transient_sine_converges(core_sine_runs, core_estimators, model):
    run = core_sine_runs[model]
    est = core_estimators[model]
    est.reset()
    out = _run(est, run.signals)
    keys = AXLES if model == "bicycle" else WHEELS
    true_c = dict(zip(keys, CORE_STIFFNESS[model], strict=True))
    last = out[-2000:]
    for k in keys:
        mean_c = np.mean([e.cornering_stiffness[k] for e in last])
        assert mean_c == pytest.approx(true_c[k], rel=0.10), k
    beta = np.array([e.sideslip for e in out[4000:]])
    rms = np.sqrt(np.mean((beta - run.true_sideslip[4000:]) ** 2))
    assert np.rad2deg(rms) < 0.1  # study: 0.29 deg (bicycle) on real data
    assert not any(e.health.held or e.health.reset for e in out)
    assert all(np.all(np.isfinite(e.state)) for e in out[::100])
    # the crossovers are reported as unobservable, the peaks as observable
    obs = np.array([e.health.stiffness_observable for e in out])
    assert 0.3 < obs.mean() < 0.95


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_steady_state_with_velocity_measured(model):
    run = generate(model, 5000, ramp_hold_steer(np.deg2rad(2.0)), CORE_STIFFNESS[model], seed=2)
    out = _run(Estimator(default_settings(model, measure_velocity=True)), run.signals)
    keys = AXLES if model == "bicycle" else WHEELS
    for k, c in zip(keys, CORE_STIFFNESS[model], strict=True):
        assert out[-1].cornering_stiffness[k] == pytest.approx(c, rel=0.10)
    rms = np.sqrt(
        np.mean((np.array([e.sideslip for e in out[2500:]]) - run.true_sideslip[2500:]) ** 2)
    )
    assert np.rad2deg(rms) < 0.05


# --- holds ----------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
@pytest.mark.parametrize(
    "bad,reason",
    [
        (dict(speed=0.3), "min_speed"),
        (dict(speed=0.0), "min_speed"),
        (dict(speed=-5.0), "min_speed"),
        (dict(dt=0.0), "dt"),
        (dict(dt=float("nan")), "dt"),
        (dict(dt=-1e-3), "dt"),
        (dict(steer=np.array([np.nan, 0, 0, 0])), "steer"),
        (dict(fx=np.array([0, np.inf, 0, 0])), "fx"),
    ],
)
def test_hold_keeps_state(core_estimators, model, bad, reason):
    est = core_estimators[model]
    est.reset()
    for _ in range(5):
        before = est.step(_sig())
    held = est.step(_sig(**bad))
    assert held.health.held and reason in held.health.hold_reason
    np.testing.assert_array_equal(held.state, before.state)
    np.testing.assert_array_equal(held.covariance, before.covariance)
    assert np.all(np.isfinite(held.state))
    after = est.step(_sig())
    assert not after.health.held


def test_bicycle_nan_speed_holds_four_wheel_drops_row(core_estimators):
    b = core_estimators["bicycle"]
    b.reset()
    b.step(_sig())
    assert b.step(_sig(speed=float("nan"))).health.held
    f = core_estimators["four_wheel"]
    f.reset()
    f.step(_sig())
    e = f.step(_sig(speed=float("nan")))
    assert not e.health.held and "vx" not in e.health.measurements_used and e.health.nis_dof == 5


# --- missing measurements ---------------------------------------------------------------
def test_nan_fy_row_dropped_equals_reduced_filter():
    s = default_settings("four_wheel")
    est = Estimator(s)
    est.step(_sig())
    x0, P0 = est._x.copy(), est._P.copy()  # noqa: SLF001 - the reference starts from the same prior
    sig = _sig(fy=np.array([610.0, np.nan, 505.0, 449.0]), yaw_rate=0.051)
    e = est.step(sig)
    assert e.health.measurements_used == (
        "vx",
        "r",
        "fy_front_left",
        "fy_rear_left",
        "fy_rear_right",
    )
    # independent reference: filterpy with a 5-row h and R built by hand
    p = parameter_vector(VehicleParameters(), 20.0)
    u = np.array([0.02, 0.02, 0, 0, 0, 0, 0, 0])
    rows = [0, 2, 3, 5, 6]
    pts = MerweScaledSigmaPoints(11, alpha=1e-3, beta=2.0, kappa=0.0)
    ukf = UnscentedKalmanFilter(
        11,
        5,
        1e-3,
        hx=lambda x: x[rows],
        fx=lambda x, dt: four_wheel.MODEL.process(x, u, p, dt),
        points=pts,
    )
    ukf.x, ukf.P, ukf.Q = x0, P0, np.array(s.process_noise)
    ukf.R = np.array(s.measurement_noise)[np.ix_([0, 1, 2, 4, 5], [0, 1, 2, 4, 5])]
    ukf.predict()
    ukf.update(np.array([20.0, 0.051, 610.0, 505.0, 449.0]))
    np.testing.assert_allclose(e.state, ukf.x, rtol=1e-7)
    np.testing.assert_allclose(e.covariance, ukf.P, rtol=1e-5, atol=1e-9 * np.abs(ukf.P).max())


def test_bicycle_axle_row_dropped_and_all_missing_is_predict_only(core_estimators):
    est = core_estimators["bicycle"]
    est.reset()
    est.step(_sig())
    e = est.step(_sig(fy=np.array([600.0, 550.0, np.nan, 450.0])))
    assert e.health.measurements_used == ("r", "fy_front")
    e = est.step(_sig(fy=np.full(4, np.nan), yaw_rate=float("nan")))
    assert e.health.measurements_used == () and math.isnan(e.health.nis) and not e.health.held


# --- numerical health ---------------------------------------------------------------------
@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_broken_covariance_is_repaired_or_reset(core_estimators, model):
    est = core_estimators[model]
    est.reset()
    for _ in range(3):
        est.step(_sig())
    n = est._P.shape[0]  # noqa: SLF001 - fault injection
    broken = est._P.copy()  # noqa: SLF001
    broken[0, 1] = broken[1, 0] = 3 * np.sqrt(broken[0, 0] * broken[1, 1])
    est._P = broken  # noqa: SLF001
    e = est.step(_sig())
    assert e.health.covariance_repaired and not e.health.reset
    assert np.all(np.isfinite(e.state)) and np.all(np.linalg.eigvalsh(e.covariance) > 0)
    est._P = np.full((n, n), np.nan)  # noqa: SLF001
    e = est.step(_sig(speed=21.0))
    assert e.health.reset and np.all(np.isfinite(e.state))
    np.testing.assert_array_equal(e.covariance, est.settings.initial_covariance)
    if model == "four_wheel":
        assert e.state[0] == 21.0  # speed kept from the measurement
    assert not est.step(_sig()).health.reset


def test_stiffness_clamped():
    s = dataclasses.replace(
        default_settings("four_wheel"), stiffness_min=5.9e4, stiffness_max=6.1e4
    )
    est = Estimator(s)
    for _ in range(50):
        e = est.step(_sig(fy=np.array([3000.0, 3000.0, 10.0, 10.0])))
    c = np.array(list(e.cornering_stiffness.values()))
    assert np.all(c >= 5.9e4) and np.all(c <= 6.1e4)
    assert c.max() == 6.1e4 or c.min() == 5.9e4


# --- first step, outputs, retune, reset --------------------------------------------------------
def test_first_step_initialises_from_measurements():
    est = Estimator(default_settings("four_wheel"))
    e = est.step(_sig(speed=31.0, dt=1e-3))
    assert e.state[0] == pytest.approx(31.0, abs=0.05)
    assert e.state[3] == pytest.approx(600.0, abs=60)
    assert e.velocity[0] == e.state[0] and e.sideslip == pytest.approx(
        math.atan2(e.state[1], e.state[0])
    )
    assert set(e.cornering_stiffness) == set(WHEELS)
    vx, vy = e.state[0], e.state[1]
    g = np.array([-vy, vx]) / (vx**2 + vy**2)
    assert e.sideslip_variance == pytest.approx(g @ e.covariance[:2, :2] @ g)


def test_bicycle_outputs():
    est = Estimator(default_settings("bicycle"))
    e = est.step(_sig(speed=25.0))
    beta = e.state[0]
    np.testing.assert_allclose(e.velocity, [25.0, 25.0 * math.tan(beta), e.state[1]])
    assert e.velocity_covariance[1, 1] == pytest.approx(
        (25.0 / math.cos(beta) ** 2) ** 2 * e.covariance[0, 0]
    )
    assert e.velocity_covariance[0, 0] == 0.0
    assert set(e.cornering_stiffness) == set(AXLES)


def test_retune_keeps_state_and_reset_reinitialises():
    est = Estimator(default_settings("four_wheel"))
    twin = Estimator(default_settings("four_wheel"))
    for _ in range(20):
        e = est.step(_sig())
        twin.step(_sig())
    s2 = dataclasses.replace(
        est.settings, measurement_noise=np.array(est.settings.measurement_noise) * 4.0
    )
    est.retune(s2)
    assert est.settings is s2
    np.testing.assert_array_equal(est._x, e.state)  # noqa: SLF001 - state kept
    np.testing.assert_array_equal(est._P, e.covariance)  # noqa: SLF001
    sig = _sig(fy=np.array([700.0, 650.0, 450.0, 400.0]))
    a, b = est.step(sig), twin.step(sig)
    assert a.health.nis == pytest.approx(b.health.nis / 4.0, rel=0.2)  # the new R is in force
    assert not np.allclose(a.state, b.state, rtol=1e-9)
    with pytest.raises(ValueError, match="model"):
        est.retune(default_settings("bicycle"))
    with pytest.raises(ValueError, match="measure_velocity"):
        est.retune(default_settings("four_wheel", measure_velocity=True))
    with pytest.raises(ValueError, match="backend"):
        est.retune(default_settings("four_wheel", backend="numpy"))
    est.reset()
    e3 = est.step(_sig(speed=12.5))
    fresh = Estimator(s2).step(_sig(speed=12.5))
    np.testing.assert_array_equal(e3.state, fresh.state)
    np.testing.assert_array_equal(e3.covariance, fresh.covariance)
    assert e3.state[0] == pytest.approx(12.5, abs=0.05)


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_a_hold_longer_than_resume_after_hold_restarts_the_motion_states(model):
    """After 0.6 s of holds (> resume_after_hold 0.5 s) r restarts from its measurement
    with its initial variance and the stiffness goes on; after 0.4 s the filter goes on
    as it does with resume_after_hold 0 (never)."""
    settings = default_settings(model)
    assert settings.resume_after_hold == 0.5
    never = dataclasses.replace(settings, resume_after_hold=0.0)
    names = Estimator(settings).state_names
    r = names.index("r")
    stiff = names.index("c_front" if model == "bicycle" else "c_front_left")
    for hold_steps, resumes in ((400, False), (600, True)):
        runs = {}
        for label, st in (("default", settings), ("never", never)):
            est = Estimator(st)
            for _ in range(300):
                before = est.step(_sig())
            for _ in range(hold_steps):
                assert est.step(_sig(speed=0.0)).health.held
            runs[label] = est.step(_sig())
        resumed, kept = runs["default"], runs["never"]
        if not resumes:
            np.testing.assert_array_equal(resumed.state, kept.state)
            np.testing.assert_array_equal(resumed.covariance, kept.covariance)
            continue
        # r restarted from the initial variance, not that of a converged filter
        first = Estimator(settings).step(_sig())
        assert resumed.covariance[r, r] > 3.0 * kept.covariance[r, r]
        # the stiffness keeps what it learnt (one step from before the hold), not x0
        assert resumed.state[stiff] == pytest.approx(before.state[stiff], rel=1e-2)
        assert resumed.state[stiff] != pytest.approx(first.state[stiff], rel=1e-2)


def test_process_noise_scales_with_dt():
    a, b = Estimator(default_settings("four_wheel")), Estimator(default_settings("four_wheel"))
    a.step(_sig())
    b.step(_sig())
    nan_fy = dict(fy=np.full(4, np.nan), yaw_rate=float("nan"), speed=float("nan"))
    pa = a.step(_sig(dt=1e-3, **nan_fy)).covariance
    pb = b.step(_sig(dt=4e-3, **nan_fy)).covariance
    # stiffness is a random walk: its variance grows by exactly Q * dt / 1 ms
    q = default_settings("four_wheel").process_noise[7, 7]
    assert pb[7, 7] - pa[7, 7] == pytest.approx(3 * q, rel=1e-6)


# --- settings validation -------------------------------------------------------------------
def _bad(**kw):
    return dataclasses.replace(default_settings("bicycle"), **kw)


@pytest.mark.parametrize(
    "kw,field",
    [
        (dict(model="tricycle"), "model"),
        (dict(backend="cuda"), "backend"),
        (dict(process_noise=np.eye(3)), "process_noise"),
        (dict(measurement_noise=np.eye(4)), "measurement_noise"),
        (dict(initial_state=np.zeros(5)), "initial_state"),
        (dict(initial_state=np.array([0, 0, np.nan, 1e5])), "initial_state"),
        (dict(initial_state=np.array([0, 0, 1.0, 1e5])), "initial_state"),
        (dict(process_noise=np.diag([1e-12, -1.0, 1.0, 1.0])), "process_noise"),
        (
            dict(
                process_noise=np.array([[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            ),
            "process_noise",
        ),
        (
            dict(
                process_noise=np.array([[1, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            ),
            "process_noise",
        ),
        (dict(measurement_noise=np.diag([1.0, np.inf, 1.0])), "measurement_noise"),
        (dict(initial_covariance=np.diag([1.0, 1.0, 1.0, 0.0])), "initial_covariance"),
        (dict(ukf=UkfScaling(alpha=0.0)), "alpha"),
        (dict(ukf=UkfScaling(alpha=1.5)), "alpha"),
        (dict(min_speed=0.0), "min_speed"),
        (dict(nominal_sample_time=float("nan")), "nominal_sample_time"),
        (dict(stiffness_min=2e6), "stiffness_min"),
        (dict(observability_slip_threshold=-1.0), "observability_slip_threshold"),
    ],
)
def test_settings_validation_names_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        _bad(**kw)


def test_default_settings_shapes():
    for model, n, m in (("bicycle", 4, 3), ("four_wheel", 11, 6)):
        for mv in (False, True):
            s = default_settings(model, mv)
            assert isinstance(s, FilterSettings)
            assert s.process_noise.shape == (n, n)
            assert s.measurement_noise.shape == (m + mv, m + mv)
            assert not s.process_noise.flags.writeable
    assert default_settings("bicycle", True).measurement_noise[0, 0] == pytest.approx(3e-6)
    assert default_settings("four_wheel", True).measurement_noise[1, 1] == pytest.approx(4e-4)


@pytest.mark.parametrize("model", ["bicycle", "four_wheel"])
def test_the_warm_up_compiles_the_signature_the_steps_call(model):
    """Building an Estimator compiles (or loads) the step the node calls: the first
    message of a fresh install must not stall while numba compiles a second signature
    (nor the first standstill, the standstill bias learner's)."""
    from vehicle_state_estimator.models import get_model
    from vehicle_state_estimator.ukf.adaptation import learn_standstill_bias
    from vehicle_state_estimator.ukf.kernel import make_kernel

    est = Estimator(default_settings(model))
    dispatcher = make_kernel(get_model(model)).estimator_step
    signatures = list(dispatcher.signatures)
    standstill = list(learn_standstill_bias.signatures)
    assert len(signatures) >= 1 and len(standstill) >= 1
    est.step(_sig())  # START_FRESH
    est.step(_sig(stamp=1e-3))  # START_RUNNING
    est.step(_sig(stamp=2e-3, speed=float("nan")))  # no speed measured
    est.step(_sig(stamp=2.5e-3, speed=0.0, fz=np.full(4, 3000.0)))  # standstill hold
    est.reset()
    est.step(_sig(stamp=3e-3))
    assert list(dispatcher.signatures) == signatures
    assert list(learn_standstill_bias.signatures) == standstill
