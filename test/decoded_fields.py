"""What the fast CDR decoders must reproduce, and how decoded values are compared."""

import math

import numpy as np

# Attribute paths each fast decoder provides (what the adapters and the truth collector read).
FIELDS = {
    "sensor_msgs/msg/Imu": [
        "header.stamp.sec",
        "header.stamp.nanosec",
        *(f"angular_velocity.{a}" for a in "xyz"),
        *(f"linear_acceleration.{a}" for a in "xyz"),
    ],
    "geometry_msgs/msg/TwistStamped": [
        "header.stamp.sec",
        "header.stamp.nanosec",
        *(f"twist.linear.{a}" for a in "xyz"),
        *(f"twist.angular.{a}" for a in "xyz"),
    ],
    "geometry_msgs/msg/WrenchStamped": [
        "header.stamp.sec",
        "header.stamp.nanosec",
        *(f"wrench.force.{a}" for a in "xyz"),
    ],
    "sensor_msgs/msg/JointState": ["header.stamp.sec", "header.stamp.nanosec", "name", "position"],
    "std_msgs/msg/Float64": ["data"],
}


def get_path(obj, path):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def same_value(a, b):
    if isinstance(b, np.ndarray) or isinstance(a, tuple | list):
        a, b = list(a), list(np.asarray(b).tolist() if isinstance(b, np.ndarray) else b)
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b and type(a) is type(b) or (isinstance(a, float) and a == float(b))
