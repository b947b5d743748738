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
    from vehicle_state_estimator.ros.remapping import INPUT_ARGUMENTS

    assert declared | set(INPUT_ARGUMENTS) >= ARGUMENTS  # inputs are declared in a loop
    assert "remappings=remappings(context)" in text


def test_remapping_pairs() -> None:
    from vehicle_state_estimator.ros.remapping import remapping_pairs

    assert remapping_pairs({}) == []
    defaults = {"imu_topic": "imu/data", "wheel_forces_prefix": "wheel_forces/"}
    assert remapping_pairs(defaults) == []
    pairs = remapping_pairs(
        {
            "imu_topic": "/sensors/imu/data",
            "twist_topic": "can/vehicle_speed",
            "wheel_forces_prefix": "/chassis/wheel_forces",
        }
    )
    assert pairs == [
        ("imu/data", "/sensors/imu/data"),
        ("vehicle/twist", "can/vehicle_speed"),
        ("wheel_forces/front_left", "/chassis/wheel_forces/front_left"),
        ("wheel_forces/front_right", "/chassis/wheel_forces/front_right"),
        ("wheel_forces/rear_left", "/chassis/wheel_forces/rear_left"),
        ("wheel_forces/rear_right", "/chassis/wheel_forces/rear_right"),
    ]


def test_remappings_reach_the_node() -> None:
    rclpy = pytest.importorskip("rclpy")
    from vehicle_state_estimator.ros.node import VehicleStateEstimatorNode
    from vehicle_state_estimator.ros.remapping import remapping_pairs

    pairs = remapping_pairs(
        {"twist_topic": "can/vehicle_speed", "wheel_forces_prefix": "/chassis/wheel_forces"}
    )
    rules = [arg for a, b in pairs for arg in ("-r", f"{a}:={b}")]
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=90)
    try:
        node = VehicleStateEstimatorNode(
            context=context, cli_args=["--ros-args", "-r", "__ns:=/car1", *rules]
        )
        topics = node.topics
        node.destroy_node()
    finally:
        context.try_shutdown()
    assert topics["twist"] == "/car1/can/vehicle_speed"
    assert topics["wheel_rear_left"] == "/chassis/wheel_forces/rear_left"
    assert topics["imu"] == "/car1/imu/data"


def test_launch_description() -> None:
    pytest.importorskip("launch")
    pytest.importorskip("launch_ros")
    spec = importlib.util.spec_from_file_location("estimator_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    names = {getattr(a, "name", None) for a in description.entities}
    assert names >= ARGUMENTS
