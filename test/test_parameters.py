import math
import re
from pathlib import Path

import numpy as np
import pytest

from vehicle_state_estimator.models import model_names
from vehicle_state_estimator.parameters import (
    PARAMETERS,
    SPECS,
    build_configuration,
    load_yaml,
    parse_override,
    read_only_changes,
)

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


def test_defaults_build_the_spec_filter():
    config = build_configuration({})
    assert config.filter.model == "four_wheel"
    assert np.allclose(np.diag(config.filter.process_noise)[:3], [5.55e-5, 1e-13, 1.53e-5])
    assert config.filter.vehicle.mass == 1530.0
    assert config.timing.trigger == "imu"


def test_full_matrix_and_diagonal_forms_are_equivalent():
    diag = [1e-3, 6.3458e3, 6.3458e3]
    a = build_configuration({"model": "bicycle", "measurement_noise": diag})
    b = build_configuration({"model": "bicycle", "measurement_noise": list(np.diag(diag).ravel())})
    assert np.array_equal(a.filter.measurement_noise, b.filter.measurement_noise)


@pytest.mark.parametrize(
    ("values", "fragment"),
    [
        ({"process_noise": [1.0, 2.0]}, "process_noise has 2 values"),
        ({"process_noise": [-1.0] * 11}, "below its minimum"),
        ({"measurement_noise": [math.nan] * 6}, "finite"),
        (
            {
                "model": "bicycle",
                "measurement_noise": [1.0, 2.0, 0.0, 3.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            },
            "symmetric",
        ),
        ({"vehicle.mass": 0.0}, "vehicle.mass"),
        ({"vehicle.mass": "heavy"}, "must be a number"),
        ({"model": "tricycle"}, "model must be one of"),
        ({"trigger": "gps"}, "trigger must be one of"),
        ({"stiffness_min": 5e5, "stiffness_max": 4e5}, "stiffness_min"),
        ({"no_such_parameter": 1}, "unknown parameter"),
        ({"initial_state": [0.0] * 3}, "initial_state has 3 values"),
    ],
)
def test_bad_values_are_refused_with_a_reason(values, fragment):
    with pytest.raises(ValueError, match=fragment):
        build_configuration(values)


def test_another_models_state_in_the_file_is_named_with_the_way_out():
    """-p model:=bicycle on a four-wheel file said only "initial_state has 12 values;
    needs 4" (a newcomer audit)."""
    values = {**load_yaml(CONFIG_DIR / "bmw_320i.yaml"), "model": "bicycle"}
    with pytest.raises(ValueError) as raised:
        build_configuration(values)
    said = str(raised.value)
    assert said.startswith("initial_state has 12 values; needs 4 for model bicycle")
    assert "12 is the state of four_wheel_friction" in said
    assert "config/bicycle.yaml" in said
    # a length no model has: the plain reason
    with pytest.raises(ValueError, match=r"initial_state has 3 values; needs 11$"):
        build_configuration({"initial_state": [0.0] * 3})


def test_read_only_changes_are_detected():
    old = build_configuration({}).values
    assert read_only_changes(old, {**old, "model": "bicycle"}) == ["model"]
    assert read_only_changes(old, {**old, "vehicle.mass": 1600.0}) == []


def test_parse_override_uses_yaml_syntax():
    assert parse_override("vehicle.mass=1600") == ("vehicle.mass", 1600)
    assert parse_override("process_noise=[1, 2]") == ("process_noise", [1, 2])
    with pytest.raises(ValueError, match="unknown"):
        parse_override("nope=1")


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.yaml")), ids=lambda p: p.name)
def test_config_files_build_and_comment_every_parameter(path):
    values = load_yaml(path)
    config = build_configuration(values)
    assert config.filter.model in model_names()
    assert set(values) == set(SPECS), f"{path.name} should list every parameter"
    lines = path.read_text().splitlines()
    for spec in PARAMETERS:
        leaf = spec.name.split(".")[-1]
        index = next(i for i, line in enumerate(lines) if re.match(rf"\s*{leaf}:", line))
        assert lines[index - 1].lstrip().startswith("#"), f"{spec.name} has no comment"


def test_config_dir_holds_the_supplied_vehicles():
    names = {p.stem for p in CONFIG_DIR.glob("*.yaml")}
    assert {"d_class_sedan", "bmw_320i"} <= names


def test_readme_parameter_table_is_generated_from_the_schema():
    from vehicle_state_estimator.parameters import markdown_table

    readme = (CONFIG_DIR.parent / "README.md").read_text()
    assert markdown_table() in readme, "run: python scripts/update_readme.py"


def test_settings_defaults_agree_with_the_table():
    """Every settings field with a parameter has the table's default (one source of truth)."""
    from dataclasses import MISSING, fields

    from msg_adapters.inputs import InputLimits
    from vehicle_state_estimator.settings import FilterSettings, UkfScaling, VehicleParameters
    from vehicle_state_estimator.step_assembler import TimingSettings

    checked = 0
    for cls, prefix in (
        (FilterSettings, ""),
        (VehicleParameters, "vehicle."),
        (UkfScaling, "ukf."),
        (TimingSettings, ""),
        (InputLimits, "limits."),
    ):
        for f in fields(cls):
            name = (
                "ukf_backend"
                if (cls is FilterSettings and f.name == "backend")
                else prefix + f.name
            )
            if name in SPECS and f.default is not MISSING:
                default = f.default
                if SPECS[name].kind == "double_array":  # a ROS list, a tuple field
                    default = list(default)
                assert SPECS[name].default == default, name
                checked += 1
    assert checked >= 25
    # and build_configuration of the defaults gives exactly those defaults
    config = build_configuration({})
    assert config.filter.vehicle == VehicleParameters()
    assert config.filter.ukf == UkfScaling()
    assert config.timing == TimingSettings()
    assert config.filter.min_speed == FilterSettings.min_speed
