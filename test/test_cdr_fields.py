"""cdr_fields decodes every message of a sample bag exactly as rosbags' full deserialisation."""

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from vehicle_state_estimator.replay import cdr_fields

BAG = Path(__file__).resolve().parents[1] / "bags" / "dlc_80kmh.mcap"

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


def _get(obj, path):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _same(a, b):
    if isinstance(b, np.ndarray) or isinstance(a, tuple | list):
        a, b = list(a), list(np.asarray(b).tolist() if isinstance(b, np.ndarray) else b)
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b and type(a) is type(b) or (isinstance(a, float) and a == float(b))


@pytest.mark.skipif(not BAG.exists(), reason="sample bag not present")
def test_every_message_matches_full_deserialisation():
    seen: dict[str, int] = {}
    with Reader(BAG) as reader:
        for connection, _, raw in reader.messages():
            msgtype = connection.msgtype
            fast = cdr_fields.decode(raw, msgtype)
            if msgtype not in FIELDS:
                continue
            assert type(fast).__module__ == cdr_fields.__name__, msgtype  # the fast path ran
            full = cdr_fields._TYPESTORE.deserialize_cdr(raw, msgtype)
            for path in FIELDS[msgtype]:
                mine, ref = _get(fast, path), _get(full, path)
                assert _same(mine, ref), (connection.topic, path, mine, ref)
            seen[msgtype] = seen.get(msgtype, 0) + 1
    assert set(seen) == set(FIELDS), seen  # the bag exercises every fast decoder
    assert seen["geometry_msgs/msg/WrenchStamped"] >= 4 * 7000


def test_short_buffer_falls_back_to_rosbags():
    with pytest.raises(Exception):  # noqa: B017 - rosbags raises its own error types
        cdr_fields.decode(b"\x00\x01\x00\x00\x01", "geometry_msgs/msg/WrenchStamped")
