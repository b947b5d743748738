"""The rclpy side of the message contracts: input types, QoS, and the output-builder types.

``msg_adapters`` reads and builds messages of any implementation; this module names
the rclpy classes the node subscribes to and publishes, and the QoS profiles.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Twist,
    TwistStamped,
    TwistWithCovariance,
    TwistWithCovarianceStamped,
    Vector3,
    WrenchStamped,
)
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Header

from msg_adapters.outputs import OutputTypes
from vehicle_state_estimator.step_assembler import (
    IMU,
    STEERING,
    TWIST,
    VELOCITY_SENSOR,
    WHEEL_INPUTS,
)

OUTPUT_TYPES = OutputTypes(
    Time=Time,
    Header=Header,
    Float64=Float64,
    Vector3=Vector3,
    Twist=Twist,
    TwistWithCovariance=TwistWithCovariance,
    TwistWithCovarianceStamped=TwistWithCovarianceStamped,
    KeyValue=KeyValue,
    DiagnosticStatus=DiagnosticStatus,
    DiagnosticArray=DiagnosticArray,
)
"""rclpy message classes for the ``msg_adapters.outputs`` builders."""

INPUT_TYPES: dict[str, type] = {
    IMU: Imu,
    TWIST: TwistStamped,
    STEERING: JointState,
    VELOCITY_SENSOR: TwistStamped,
    **{name: WrenchStamped for name in WHEEL_INPUTS},
}
"""Pipeline input name -> rclpy message class of its topic."""

INPUT_QUEUE_DEPTH = 1000
"""Subscription queue of every input: 1 s at 1 kHz, so a node starved of CPU for a while
(a shared machine) queues its inputs instead of dropping them."""

OUTPUT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""QoS of every output: reliable, depth 10."""


def input_qos(mode: str) -> QoSProfile:
    """QoS of the input subscriptions for ``input_qos`` = 'sensor_data' or 'reliable'.

    'sensor_data' is rclpy's ``qos_profile_sensor_data`` (best effort, volatile: it
    matches reliable and best-effort publishers) with the queue deepened to
    ``INPUT_QUEUE_DEPTH``. 'reliable' is reliable and KEEP_ALL: a reader that falls
    behind holds its writers back instead of losing samples (what a bag replay at
    maximum speed needs).
    """
    if mode == "reliable":
        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL,
            depth=INPUT_QUEUE_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=INPUT_QUEUE_DEPTH,
        reliability=qos_profile_sensor_data.reliability,
        durability=qos_profile_sensor_data.durability,
    )
