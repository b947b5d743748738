"""Build input messages as rosbags dataclasses (the adapters read attributes only)."""

from __future__ import annotations

import numpy as np
from rosbags.typesys import Stores, get_typestore

T = get_typestore(Stores.ROS2_JAZZY).types
JOINTS = ["front_left_steer", "front_right_steer", "rear_left_steer", "rear_right_steer"]


def header(stamp: float, frame: str = "base_link"):
    ns = round(stamp * 1e9)
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame
    )


def vector(x: float = 0.0, y: float = 0.0, z: float = 0.0):
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def imu(stamp: float, yaw_rate: float, ay: float = 0.0):
    return T["sensor_msgs/msg/Imu"](
        header=header(stamp),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.array([-1.0] + [0.0] * 8),
        angular_velocity=vector(z=yaw_rate),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vector(y=ay),
        linear_acceleration_covariance=np.zeros(9),
    )


def twist(stamp: float, vx: float, vy: float = 0.0):
    return T["geometry_msgs/msg/TwistStamped"](
        header=header(stamp),
        twist=T["geometry_msgs/msg/Twist"](linear=vector(vx, vy), angular=vector()),
    )


def wrench(stamp: float, fx: float, fy: float, fz: float):
    return T["geometry_msgs/msg/WrenchStamped"](
        header=header(stamp, "wheel"),
        wrench=T["geometry_msgs/msg/Wrench"](force=vector(fx, fy, fz), torque=vector()),
    )


def joint_state(stamp: float, angles, names=None):
    names = list(JOINTS if names is None else names)
    return T["sensor_msgs/msg/JointState"](
        header=header(stamp),
        name=names,
        position=np.asarray(angles, dtype=float),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
