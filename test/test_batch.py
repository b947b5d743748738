"""The batch replay (decode once, one compiled loop) against the per-message replay."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from bag_edits import rewrite

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.replay import arrays_cache, batch
from vehicle_state_estimator.replay.arrays import decode_bag
from vehicle_state_estimator.replay.batch import replay_bag_batch, run_compiled, run_reference
from vehicle_state_estimator.replay.run import replay_bag

ROOT = Path(__file__).resolve().parents[1]
BAGS = sorted((ROOT / "bags").glob("*.mcap"))
CONFIGS = {
    "four_wheel": ROOT / "config/bmw_320i.yaml",
    "bicycle": ROOT / "config/bmw_320i_bicycle.yaml",
}


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VSE_CACHE_DIR", str(tmp_path / "cache"))


def _config(model: str, measure_velocity: bool, **extra):
    values = load_yaml(CONFIGS[model])
    values["measure_velocity"] = measure_velocity
    values.update(extra)
    return build_configuration(values)


def _assert_same_estimates(expected: dict, actual: dict, tolerance: float) -> None:
    assert set(expected) == set(actual)
    for key, value in expected.items():
        a = np.asarray(value, dtype=float)
        b = np.asarray(actual[key], dtype=float)
        assert a.shape == b.shape, key
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        finite = np.isfinite(a)
        if finite.any():
            assert np.max(np.abs(a[finite] - b[finite])) <= tolerance, key


def _batch_replay(bag, config, monkeypatch):
    """``replay_bag_batch`` on the compiled path (arrays cached first, decoding forbidden)."""
    arrays_cache.load_arrays(bag, config)

    def no_decoding(*_args, **_kwargs):
        raise AssertionError("the batch replay decoded instead of using the cached arrays")

    with monkeypatch.context() as patch:
        patch.setattr(batch, "decode_replay", no_decoding)
        patch.setattr(batch, "decode_and_store", no_decoding)
        return replay_bag_batch(bag, config)


def _assert_same_counters(expected, actual) -> None:
    assert actual.steps == expected.steps > 0
    assert dict(actual.held) == dict(expected.held)
    assert actual.resets == expected.resets
    assert actual.covariance_repairs == expected.covariance_repairs
    assert actual.total_rejected() == expected.total_rejected()


@pytest.mark.parametrize("measure_velocity", [False, True])
@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
@pytest.mark.parametrize("bag", BAGS, ids=[b.stem for b in BAGS])
def test_batch_equals_per_message_on_sample_bags(bag, model, measure_velocity, monkeypatch):
    config = _config(model, measure_velocity)
    expected = replay_bag(bag, config)
    actual = _batch_replay(bag, config, monkeypatch)
    _assert_same_estimates(expected.estimates, actual.estimates, 1e-9)
    _assert_same_counters(expected.statistics, actual.statistics)
    assert actual.report()["sideslip_rms_deg"] == pytest.approx(
        expected.report()["sideslip_rms_deg"], rel=1e-9
    )
    assert np.array_equal(actual.steer, expected.steer)


def _faults(topic, t, message):
    """A 0.8 s gap, NaN and absurd inputs, a short and a long slow stretch.

    The long one (0.6 s) is held longer than ``resume_after_hold`` (0.5 s): the step
    after it re-initialises the motion states (``ukf.step.START_RESUME``).
    """
    if 1.0 <= t < 1.8:  # a gap longer than max_step_dt: timing restarts
        return None
    k = round(t * 1000)
    if topic == "/imu/data" and k % 97 == 0:
        message.angular_velocity.z = float("nan")  # rejected: non_finite
    if topic == "/wheel_forces/front_left" and k % 89 == 0:
        message.wrench.force.y = 1e6  # rejected: out_of_range
    if topic == "/vehicle/twist" and (0.5 <= t < 0.6 or 2.0 <= t < 2.6):
        message.twist.linear.x = 0.4  # below min_speed: held steps
    return 0, message


def _faulty_bag(source: Path, target: Path) -> None:
    """The first 3 s of ``source`` with ``_faults``."""
    rewrite(source, target, 3.0, _faults)


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_batch_equals_per_message_on_a_faulty_bag(tmp_path, model, monkeypatch):
    bag = tmp_path / "faulty.mcap"
    _faulty_bag(ROOT / "bags/dlc_80kmh.mcap", bag)
    config = _config(model, False)
    expected = replay_bag(bag, config)
    actual = _batch_replay(bag, config, monkeypatch)
    # A compiled run with other noise settings replays the same recorded steps.
    arrays = arrays_cache.load_arrays(bag, config)
    other = replace(config.filter, process_noise=config.filter.process_noise * 4.0)
    assert len(run_compiled(arrays, other).estimates["stamp"]) == len(expected.estimates["stamp"])
    stats = expected.statistics
    assert stats.total_rejected() > 20 and sum(stats.held.values()) > 50 and stats.resets >= 1
    _assert_same_estimates(expected.estimates, actual.estimates, 1e-9)
    _assert_same_counters(expected.statistics, actual.statistics)
    # the resume after the long hold ran in both: without it the estimates after 2.6 s differ
    never = replace(config.filter, resume_after_hold=0.0)
    assert len(run_compiled(arrays, never).estimates["stamp"]) == len(actual.estimates["stamp"])
    after = actual.estimates["stamp"] >= actual.estimates["stamp"][0] + 2.5  # none in 2.0-2.6
    moved = np.abs(run_compiled(arrays, never).estimates["sideslip"] - actual.estimates["sideslip"])
    assert moved[after].max() > 1e-4 and moved[~after].max() == 0.0


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_batch_equals_per_message_with_delayed_wheel_forces(tmp_path, model, monkeypatch):
    """``wheel_force_delay`` is applied once, where steps are assembled: both paths agree,
    on a faulty bag too, and the delay changes the estimates."""
    bag = tmp_path / "faulty.mcap"
    _faulty_bag(ROOT / "bags/dlc_80kmh.mcap", bag)
    config = _config(model, False, wheel_force_delay=0.02)
    expected = replay_bag(bag, config)
    actual = _batch_replay(bag, config, monkeypatch)
    _assert_same_estimates(expected.estimates, actual.estimates, 1e-9)
    _assert_same_counters(expected.statistics, actual.statistics)
    undelayed = replay_bag(bag, _config(model, False))
    first = min(len(undelayed.estimates["sideslip"]), len(actual.estimates["sideslip"]))
    moved = np.abs(undelayed.estimates["sideslip"][:first] - actual.estimates["sideslip"][:first])
    assert np.nanmax(moved) > 1e-4
    assert actual.report()["wheel_force_lag"]["configured_s"] == 0.02


def test_reference_loop_is_the_per_message_replay_exactly():
    config = _config("four_wheel", True)
    bag = ROOT / "bags/sine_80kmh.mcap"
    expected = replay_bag(bag, config)
    reference = run_reference(decode_bag(bag, config), config.filter)
    _assert_same_estimates(expected.estimates, reference.estimates, 0.0)


def test_cache_serves_the_same_arrays_without_decoding(tmp_path, monkeypatch):
    config = _config("four_wheel", False)
    bag = ROOT / "bags/dlc_80kmh.mcap"
    first = arrays_cache.load_arrays(bag, config)
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 1

    def no_decoding(*_):
        raise AssertionError("decoded although cached")

    monkeypatch.setattr(arrays_cache, "decode_replay", no_decoding)
    second = arrays_cache.load_arrays(bag, config)
    for name in ("stamp_ns", "dt", "speed", "yaw_rate", "steer", "fx", "fy", "fz"):
        assert np.array_equal(getattr(first, name), getattr(second, name), equal_nan=True)
    assert second.truth.keys() == first.truth.keys() and len(second.truth) > 5
    stats = second.statistics
    assert stats.inputs["imu"].accepted == first.statistics.inputs["imu"].accepted == 7000
    assert second.recorded_with == arrays_cache.config_hash(config) and second.published.all()
    # Another decoding configuration, or other bytes, is another key.
    other = _config("four_wheel", True)
    assert arrays_cache.cache_key("a", config) != arrays_cache.cache_key("a", other)
    assert arrays_cache.cache_key("a", config) != arrays_cache.cache_key("b", config)
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(bag.read_bytes())
    assert arrays_cache.content_hash(copy) == arrays_cache.content_hash(bag)  # content, not name
    copy.write_bytes(bag.read_bytes() + b"\0")
    assert arrays_cache.content_hash(copy) != arrays_cache.content_hash(bag)


def test_unreadable_cache_file_is_decoded_again(tmp_path):
    config = _config("bicycle", False)
    bag = ROOT / "bags/dlc_80kmh.mcap"
    arrays_cache.load_arrays(bag, config)
    (path,) = (tmp_path / "cache").glob("*.npz")
    path.write_bytes(b"not a zip")
    again = arrays_cache.load_arrays(bag, config)
    assert len(again) == 7000


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_innovation_log_det_against_an_independent_recomputation(model):
    """log det S of the compiled loop = log det of S recomputed in numpy from the prior."""
    from vehicle_state_estimator.estimator import Estimator
    from vehicle_state_estimator.models.parameters import SPEED, parameter_vector
    from vehicle_state_estimator.ukf.backend import UkfProblem
    from vehicle_state_estimator.ukf.sigma_points import sigma_points

    # the study's models without adaptation (the frozen configs of the golden test): the
    # recomputation below is the plain UKF (no load input, no scaled Q or R, no gate)
    golden = {"four_wheel": "bmw_320i.yaml", "bicycle": "bmw_320i_bicycle.yaml"}[model]
    values = load_yaml(ROOT / "test" / "golden" / golden)
    values["measure_velocity"] = True
    config = build_configuration(values)
    settings = config.filter
    arrays = decode_bag(ROOT / "bags/dlc_80kmh.mcap", config)
    run = run_compiled(arrays, settings)
    pb = UkfProblem.from_settings(settings)
    wm, wc, gamma = pb.weights
    estimator = Estimator(settings)
    checked = 0
    for k in range(1200):
        prior = estimator.step(arrays.signals(k))
        if k not in (300, 700, 1199):
            continue
        s = arrays.signals(k + 1)
        x, P = np.array(prior.state), np.array(prior.covariance)
        if model == "bicycle":
            u = np.array([s.steer[:2].mean(), s.steer[2:].mean(), s.fx[:2].sum(), s.fx[2:].sum()])
        else:
            u = np.concatenate([s.steer, s.fx])
        p = parameter_vector(settings.vehicle, 0.0)
        p[SPEED] = s.speed
        chi_f = pb.spec.process(sigma_points(x, np.linalg.cholesky(P), gamma), u, p, s.dt)
        xp = wm @ chi_f
        d = chi_f - xp
        Pp = (d.T * wc) @ d + settings.process_noise * (s.dt / settings.nominal_sample_time)
        zeta = pb.spec.measure(sigma_points(xp, np.linalg.cholesky(Pp), gamma), u, p, True)
        dz = zeta - wm @ zeta
        S = (dz.T * wc) @ dz + pb.R
        assert run.log_det[k + 1] == pytest.approx(np.linalg.slogdet(S)[1], abs=1e-6)
        checked += 1
    assert checked == 3
    ran = np.isfinite(run.log_det)
    assert ran.sum() == len(arrays) and np.all(run.nis[ran] > 0)
    # The estimator's own FilterHealth.innovation_log_det agrees (the reference loop).
    reference = run_reference(arrays, settings)
    assert np.max(np.abs(reference.log_det - run.log_det)) <= 1e-9
    assert reference.innovation_nll() == pytest.approx(run.innovation_nll(), rel=1e-12)


def test_warm_cache_decodes_several_bags_in_processes(tmp_path):
    config = _config("bicycle", False)
    bags = [ROOT / "bags/dlc_80kmh.mcap", ROOT / "bags/sine_80kmh.mcap"]
    arrays_cache.warm_cache(bags, config, jobs=2)
    assert all(arrays_cache.cache_path(bag, config).exists() for bag in bags)
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 2


def test_batch_replay_with_other_settings_than_recorded_is_the_per_message_replay(monkeypatch):
    """Cached arrays recorded with other parameters: the replay decodes (exact) and re-caches."""
    bag = ROOT / "bags/dlc_80kmh.mcap"
    recorded = _config("four_wheel", False)
    arrays_cache.load_arrays(bag, recorded)
    config = _config("four_wheel", False, min_speed=2.0)
    assert arrays_cache.cache_key("x", config) == arrays_cache.cache_key("x", recorded)
    calls = []
    real = batch.decode_and_store
    monkeypatch.setattr(batch, "decode_and_store", lambda *a: calls.append(a) or real(*a))
    result = replay_bag_batch(bag, config)
    assert len(calls) == 1
    assert result.report()["replay_path"] == "per-message (first replay of this bag)"
    _assert_same_estimates(replay_bag(bag, config).estimates, result.estimates, 0.0)
    again = arrays_cache.cached_arrays(bag, config)
    assert again is not None and again.recorded_with == arrays_cache.config_hash(config)


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_a_trial_takes_the_estimate_decisions_itself(tmp_path, model):
    """Arrays decoded with one min_speed, run with another: the held and published steps
    of the other's per-message replay (not the decoding's)."""
    bag = tmp_path / "faulty.mcap"
    _faulty_bag(ROOT / "bags/dlc_80kmh.mcap", bag)
    decoded = _config(model, False)
    arrays = decode_bag(bag, decoded)
    trial = _config(model, False, min_speed=22.21)  # about half the steps of the first 3 s
    expected = replay_bag(bag, trial)
    run = run_compiled(arrays, trial.filter)
    base = run_compiled(arrays, decoded.filter)
    assert sum(run.held.values()) > sum(base.held.values()) + 100
    assert len(run.estimates["stamp"]) < len(base.estimates["stamp"]) - 100
    _assert_same_estimates(expected.estimates, run.estimates, 1e-9)
    reference = run_reference(arrays, trial.filter)
    _assert_same_estimates(expected.estimates, reference.estimates, 1e-9)


def test_the_report_says_which_path_replayed_the_bag():
    config = _config("four_wheel", False)
    bag = ROOT / "bags/dlc_80kmh.mcap"
    first = replay_bag_batch(bag, config)
    second = replay_bag_batch(bag, config)
    assert first.report()["replay_path"] == "per-message (first replay of this bag)"
    assert second.report()["replay_path"] == "batch (cached arrays)"
    _assert_same_estimates(first.estimates, second.estimates, 1e-9)


def test_the_batch_setup_counts_the_loops_first_call(monkeypatch):
    """numba compiles the loop at its first call: the setup ran it on one step, so that
    the realtime factor leaves the build out (before: a cached-arrays replay after an
    update counted a minute of compiling as processing, realtime x 0.1, and no note)."""
    config = _config("four_wheel", False)
    bag = ROOT / "bags/dlc_80kmh.mcap"
    replay_bag_batch(bag, config)  # the arrays cached
    calls: list[int] = []
    run = batch.CompiledRunner.run

    def counted(self, arrays):  # noqa: ANN001, ANN202
        calls.append(len(arrays))
        return run(self, arrays)

    monkeypatch.setattr(batch.CompiledRunner, "run", counted)
    result = replay_bag_batch(bag, config)
    assert result.report()["replay_path"] == "batch (cached arrays)"
    assert calls == [1, 7000]
    assert len(decode_bag(bag, config).first(1)) == 1
    assert len(decode_bag(bag, config).first(10**9)) == 7000
