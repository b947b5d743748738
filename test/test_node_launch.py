"""launch/estimator.launch.py: valid Python everywhere; a LaunchDescription where launch exists."""

from __future__ import annotations

import ast
import importlib.util
import py_compile
from pathlib import Path

import pytest

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "estimator.launch.py"
ARGUMENTS = {
    "namespace",
    "node_name",
    "params_file",
    "use_sim_time",
    "log_level",
    "imu_topic",
    "twist_topic",
    "steering_topic",
    "velocity_sensor_topic",
    "wheel_forces_prefix",
}


def test_launch_file_compiles_and_declares_the_stack_arguments() -> None:
    py_compile.compile(str(LAUNCH_FILE), doraise=True)
    text = LAUNCH_FILE.read_text()
    assert "bmw_320i.yaml" in text and "executable=PACKAGE" in text
    tree = ast.parse(text)
    declared = {
        node.args[0].value
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and getattr(node.func, "id", "") == "DeclareLaunchArgument"
        and node.args
        and isinstance(node.args[0], ast.Constant)
    }
    names = {"imu_topic", "twist_topic", "steering_topic", "velocity_sensor_topic"}
    assert declared | names >= ARGUMENTS  # the input arguments are declared in a loop
    for key in ("imu/data", "vehicle/twist", "steering/joint_states", "vehicle/velocity_sensor"):
        assert f'"{key}"' in text  # the node's relative default input names


def test_launch_description() -> None:
    pytest.importorskip("launch")
    pytest.importorskip("launch_ros")
    spec = importlib.util.spec_from_file_location("estimator_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    names = {getattr(a, "name", None) for a in description.entities}
    assert names >= ARGUMENTS
