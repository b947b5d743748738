"""Start the vehicle_state_estimator node in a vehicle stack.

    ros2 launch vehicle_state_estimator estimator.launch.py
    ros2 launch vehicle_state_estimator estimator.launch.py namespace:=car1 \
        params_file:=/path/to/vehicle.yaml use_sim_time:=true log_level:=debug \
        imu_topic:=/sensors/imu/data wheel_forces_prefix:=/chassis/wheel_forces

Arguments:
    namespace: namespace of the node; its relative input topics and its outputs move
        with it (``car1`` -> /car1/imu/data, /car1/vehicle_state_estimator/twist).
    params_file: ROS 2 parameter file; keyed ``/**:`` it applies whatever the namespace.
    use_sim_time: use /clock (bag playback) instead of the system clock.
    log_level: debug, info, warn, error or fatal.
    node_name: name of the node (its private topics are ~/... = <namespace>/<node_name>/...).
    <input>_topic, wheel_forces_prefix: remappings of the inputs. Each input is
        subscribed under its relative default name (imu/data, vehicle/twist,
        steering/joint_states, wheel_forces/<wheel>, vehicle/velocity_sensor); a value
        other than that default remaps it (absolute: used as it is; relative: in the
        namespace).
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vehicle_state_estimator.ros.remapping import (
    INPUT_ARGUMENTS,
    WHEEL_FORCES_PREFIX,
    remapping_pairs,
)

PACKAGE = "vehicle_state_estimator"


def remappings(context: LaunchContext) -> list[tuple[str, str]]:
    """The inputs' remappings from the launch arguments (see remapping_pairs)."""
    names = [*INPUT_ARGUMENTS, "wheel_forces_prefix"]
    return remapping_pairs({n: LaunchConfiguration(n).perform(context) for n in names})


def _node(context: LaunchContext) -> list[Node]:
    return [
        Node(
            package=PACKAGE,
            executable=PACKAGE,
            name=LaunchConfiguration("node_name"),
            namespace=LaunchConfiguration("namespace"),
            parameters=[
                LaunchConfiguration("params_file"),
                {"use_sim_time": LaunchConfiguration("use_sim_time")},
            ],
            remappings=remappings(context),
            arguments=["--ros-args", "--log-level", LaunchConfiguration("log_level")],
            output="screen",
            emulate_tty=True,
        )
    ]


def generate_launch_description() -> LaunchDescription:
    """The arguments above and the node."""
    default_params = os.path.join(get_package_share_directory(PACKAGE), "config", "bmw_320i.yaml")
    arguments = [
        DeclareLaunchArgument("namespace", default_value="", description="Node namespace"),
        DeclareLaunchArgument("node_name", default_value=PACKAGE, description="Node name"),
        DeclareLaunchArgument(
            "params_file",
            default_value=default_params,
            description="ROS 2 parameter file (keyed /**: ros__parameters:)",
        ),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false", description="Use /clock (bag playback)"
        ),
        DeclareLaunchArgument(
            "log_level", default_value="info", description="debug, info, warn, error or fatal"
        ),
        DeclareLaunchArgument(
            "wheel_forces_prefix",
            default_value=WHEEL_FORCES_PREFIX,
            description="Prefix of the four geometry_msgs/WrenchStamped wheel-force topics "
            "(<prefix>/front_left ...)",
        ),
        *(
            DeclareLaunchArgument(argument, default_value=default, description=text)
            for argument, (default, text) in INPUT_ARGUMENTS.items()
        ),
    ]
    return LaunchDescription([*arguments, OpaqueFunction(function=_node)])
