"""Start the vehicle_state_estimator node with a vehicle configuration file.

    ros2 launch vehicle_state_estimator estimator.launch.py
    ros2 launch vehicle_state_estimator estimator.launch.py config:=/path/to/vehicle.yaml \
        use_sim_time:=true
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default_config = os.path.join(
        get_package_share_directory("vehicle_state_estimator"), "config", "bmw_320i.yaml"
    )
    config = LaunchConfiguration("config")
    use_sim_time = LaunchConfiguration("use_sim_time")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "config",
                default_value=default_config,
                description="ROS 2 parameter file (vehicle_state_estimator: ros__parameters:)",
            ),
            DeclareLaunchArgument(
                "use_sim_time",
                default_value="false",
                description="Use /clock (bag playback) instead of the system clock",
            ),
            Node(
                package="vehicle_state_estimator",
                executable="vehicle_state_estimator",
                name="vehicle_state_estimator",
                parameters=[config, {"use_sim_time": use_sim_time}],
                output="screen",
                emulate_tty=True,
            ),
        ]
    )
