"""The replay's estimates as the node's output topics, in a bag beside the input.

Topic names are those of a node named ``vehicle_state_estimator`` (``~/sideslip_angle``
-> ``/vehicle_state_estimator/sideslip_angle``), so Foxglove or PlotJuggler layouts
made for the live node work on replays too. Log time = estimate stamp.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msg_adapters.outputs import (
    OutputTypes,
    float64_message,
    twist_with_covariance_message,
)
from vehicle_state_estimator.bag_writer import TYPESTORE, BagWriter
from vehicle_state_estimator.frames import cog_to_base_link
from vehicle_state_estimator.signals import FloatArray

NODE_NAMESPACE = "/vehicle_state_estimator"

_T = TYPESTORE.types
ROSBAGS_TYPES = OutputTypes(
    Time=_T["builtin_interfaces/msg/Time"],
    Header=_T["std_msgs/msg/Header"],
    Float64=_T["std_msgs/msg/Float64"],
    Vector3=_T["geometry_msgs/msg/Vector3"],
    Twist=_T["geometry_msgs/msg/Twist"],
    TwistWithCovariance=_T["geometry_msgs/msg/TwistWithCovariance"],
    TwistWithCovarianceStamped=_T["geometry_msgs/msg/TwistWithCovarianceStamped"],
    KeyValue=_T["diagnostic_msgs/msg/KeyValue"],
    DiagnosticStatus=_T["diagnostic_msgs/msg/DiagnosticStatus"],
    DiagnosticArray=_T["diagnostic_msgs/msg/DiagnosticArray"],
)


def write_estimates(
    path: Path, estimates: dict[str, FloatArray], frame_id: str = "base_link", cog_x: float = 0.0
) -> None:
    """Write sideslip, per-tyre stiffness and twist-with-covariance topics to ``path``.

    The twist is moved from the CoG to the origin of ``frame_id`` as the node does
    (``frames.cog_x``: Vy_bl = Vy - r * cog_x; docs/frames.md).
    """
    tyres = [key.split("/", 1)[1] for key in estimates if key.startswith("stiffness/")]
    with BagWriter(path) as writer:
        for i, stamp in enumerate(estimates["stamp"]):
            log_ns = round(float(stamp) * 1e9)
            writer.write(
                f"{NODE_NAMESPACE}/sideslip_angle",
                log_ns,
                float64_message(ROSBAGS_TYPES, estimates["sideslip"][i]),
            )
            for tyre in tyres:
                writer.write(
                    f"{NODE_NAMESPACE}/cornering_stiffness/{tyre}",
                    log_ns,
                    float64_message(ROSBAGS_TYPES, estimates[f"stiffness/{tyre}"][i]),
                )
            velocity, covariance = cog_to_base_link(
                estimates["velocity"][i], np.asarray(estimates["velocity_covariance"][i]), cog_x
            )
            writer.write(
                f"{NODE_NAMESPACE}/twist",
                log_ns,
                twist_with_covariance_message(
                    ROSBAGS_TYPES, float(stamp), frame_id, velocity, covariance
                ),
            )
