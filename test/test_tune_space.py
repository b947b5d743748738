"""The search space of vse-tune: families, factors on Q and R, parameters, bounds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.tune import space as sp

ROOT = Path(__file__).resolve().parents[1]


def _config(path: str, **extra):
    values = load_yaml(ROOT / path)
    values.update(extra)
    return build_configuration(values)


@pytest.mark.parametrize("measure_velocity", [False, True])
@pytest.mark.parametrize("path", ["config/bmw_320i.yaml", "config/bmw_320i_bicycle.yaml"])
def test_every_state_and_row_belongs_to_one_family(path, measure_velocity):
    config = _config(path, measure_velocity=measure_velocity)
    model = get_model(config.filter.model)
    for kind, names in (
        ("process", model.state_names),
        ("measurement", model.measurement_names(measure_velocity)),
    ):
        owners = [
            [f.name for f in sp.FAMILIES if f.matrix == kind and i in f.indices(names)]
            for i in range(len(names))
        ]
        assert all(len(o) == 1 for o in owners), dict(zip(names, owners, strict=True))
    space = sp.build_space(config)
    expected = {"q.lateral", "q.yaw_rate", "q.stiffness", "r.yaw_rate", "r.force"}
    if any(n.startswith("fy_") for n in model.state_names):  # the two-track models
        expected |= {"q.force", "r.speed"}
    if measure_velocity:
        expected |= {"r.velocity"}
    assert set(space.names()) == expected


def test_factors_scale_the_family_entries_and_keep_correlations():
    config = _config("config/bmw_320i.yaml", measure_velocity=True)
    q = np.diag(np.array(config.filter.process_noise).diagonal()).copy()
    q[1, 2] = q[2, 1] = 0.5 * np.sqrt(q[1, 1] * q[2, 2])  # a Vy-r correlation
    values = dict(config.values)
    values["process_noise"] = q.ravel().tolist()
    config = build_configuration(values)
    space = sp.build_space(config)
    point = {**space.base_point(), "q.lateral": 4.0, "q.stiffness": 9.0, "r.force": 0.01}
    point["r.velocity"] = 25.0
    tuned = build_configuration(space.values(point, config)).filter
    expected_q = q.copy()
    d = np.ones(q.shape[0])  # [vx, vy, r, fy x4, c x4 (, mu)]
    d[1], d[7:11] = 2.0, 3.0
    expected_q = d[:, None] * expected_q * d[None, :]
    assert np.allclose(tuned.process_noise, expected_q, rtol=1e-12, atol=0)
    r0 = np.diag(config.filter.measurement_noise)
    r1 = np.diag(tuned.measurement_noise)
    # rows [vx, vy, r, fy x4]: forces x0.01, the velocity-sensor row x25, the rest kept
    assert np.allclose(r1, r0 * np.array([1, 25, 1, 0.01, 0.01, 0.01, 0.01]), rtol=1e-12)
    assert np.allclose(space.values(space.base_point(), config)["process_noise"], q.ravel())


def test_a_named_parameter_is_searched_as_its_value():
    config = _config("config/bmw_320i.yaml")
    space = sp.build_space(config, ["vehicle.relaxation_length=0.01:1", "q.stiffness=1:1e4"])
    dims = {d.name: d for d in space.dimensions}
    assert (dims["q.stiffness"].low, dims["q.stiffness"].high) == (1.0, 1e4)
    assert dims["vehicle.relaxation_length"].family is None
    values = space.values({**space.base_point(), "vehicle.relaxation_length": 0.3}, config)
    assert build_configuration(values).filter.vehicle.relaxation_length == 0.3


def test_parameters_decided_per_trial_can_be_searched():
    """min_speed and the innovation gate act inside the compiled run of each trial."""
    from vehicle_state_estimator.replay.arrays_cache import decoding_values

    config = _config("config/bmw_320i.yaml")
    decoding = tuple(decoding_values(config))
    space = sp.build_space(config, ["min_speed=1:5", "innovation_gate=3:8"], decoding)
    assert {"min_speed", "innovation_gate"} <= {d.name for d in space.dimensions}
    for name in ("max_sideslip", "input_hold_time", "max_steer_rate", "model"):
        with pytest.raises(sp.SpaceError, match=name):
            sp.build_space(config, [f"{name}=0.1:1"], decoding)


def test_adaptation_settings_are_searched_only_when_named():
    """Not in the default space (module docstring: the innovation optimum over them is
    far from the best sideslip); ``--space`` adds one searched as its value."""
    config = _config("config/four_wheel.yaml")
    adaptation = {
        "excitation_window", "excitation_reference", "adaptive_noise_time_constant",
        "adaptive_noise_colour_time",
    }  # fmt: skip
    assert not adaptation & set(sp.build_space(config).names())
    space = sp.build_space(config, ["adaptive_noise_colour_time=0.002:0.05"])
    d = {d.name: d for d in space.dimensions}["adaptive_noise_colour_time"]
    assert d.family is None and (d.low, d.high) == (0.002, 0.05)
    assert d.base == config.values["adaptive_noise_colour_time"]


def test_storage_passwords_are_masked_in_messages_and_reports():
    from vehicle_state_estimator.tune.study import masked

    assert masked("postgresql://tuner:secret@db.example.org/vse") == (
        "postgresql://tuner:***@db.example.org/vse"
    )
    assert masked("sqlite:///study.db") == "sqlite:///study.db"
    assert masked("journal:out/TUNED.optuna.log") == "journal:out/TUNED.optuna.log"


@pytest.mark.parametrize("path", ["config/four_wheel.yaml", "config/bicycle.yaml"])
def test_low_passed_forces_search_only_r_with_the_force_r_from_its_base_up(path):
    config = _config(path)
    space = sp.build_space(config)
    narrowed, changed = sp.for_low_passed_forces(space, set())
    assert {d.name for d in narrowed.dimensions} == {
        d.name for d in space.dimensions if d.name.startswith("r.")
    }
    force = next(d for d in narrowed.dimensions if d.name == "r.force")
    assert (force.low, force.high) == (1.0, sp.FAMILY_BOUNDS[1])
    assert set(changed) == {d.name for d in space.dimensions if d.name.startswith("q.")} | {
        "r.force"
    }
    # a family the user bounds (--space) is searched as bounded
    named = sp.build_space(config, ["q.stiffness=0.1:10", "r.force=0.01:100"])
    kept, changed = sp.for_low_passed_forces(named, {"q.stiffness", "r.force"})
    bounds = {d.name: (d.low, d.high) for d in kept.dimensions}
    assert bounds["q.stiffness"] == (0.1, 10.0) and bounds["r.force"] == (0.01, 100.0)
    assert "q.stiffness" not in changed and "r.force" not in changed
