"""Player -> node -> recorder on a sample bag: the live node's estimates equal vse-replay's.

Both run EstimationPipeline, so on the same messages the estimates must agree to
round-off; this test proves that the ROS wiring (QoS, conversions, publishing,
stamps) adds nothing and drops nothing.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import TwistWithCovarianceStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from vehicle_state_estimator.parameters import build_configuration, load_yaml  # noqa: E402
from vehicle_state_estimator.replay.run import replay_bag  # noqa: E402
from vehicle_state_estimator.ros.node import VehicleStateEstimatorNode  # noqa: E402
from vehicle_state_estimator.ros.player import BagPlayer, executor_sleep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "dlc_80kmh.mcap"
PARAMS = ROOT / "config" / "bmw_320i.yaml"
DOMAIN_ID = 20 + (os.getpid() + 11) % 80
DURATION_S = 1.5
KEEP_ALL = QoSProfile(
    history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE, depth=1
)
INPUT_TOPICS = [
    "/imu/data",
    "/vehicle/twist",
    "/steering/joint_states",
    *(f"/wheel_forces/{w}" for w in ("front_left", "front_right", "rear_left", "rear_right")),
]


def test_node_fed_by_the_player_matches_offline_replay(context):
    node = VehicleStateEstimatorNode(
        context=context,
        cli_args=[
            "--ros-args",
            "--params-file",
            str(PARAMS),
            "-p",
            "input_qos:=reliable",
            "-p",
            "use_sim_time:=true",
            # At maximum playback speed the topics arrive out of step by more than the
            # live default of 5 ms; a wider window waits for them (results on complete
            # data do not depend on the window).
            "-p",
            "sync_window:=5.0",
        ],
    )
    recorder = rclpy.create_node("vse_e2e_recorder", context=context)
    player_node = rclpy.create_node("vse_e2e_player", context=context)
    twists: list[TwistWithCovarianceStamped] = []
    sideslips: list[float] = []
    stiffness_rr: list[float] = []
    ns = "/vehicle_state_estimator"
    recorder.create_subscription(TwistWithCovarianceStamped, f"{ns}/twist", twists.append, KEEP_ALL)
    recorder.create_subscription(
        Float64, f"{ns}/sideslip_angle", lambda m: sideslips.append(m.data), KEEP_ALL
    )
    recorder.create_subscription(
        Float64,
        f"{ns}/cornering_stiffness/rear_right",
        lambda m: stiffness_rr.append(m.data),
        KEEP_ALL,
    )
    executor = SingleThreadedExecutor(context=context)
    for n in (node, recorder, player_node):
        executor.add_node(n)
    spin = executor_sleep(executor)
    try:
        player = BagPlayer(
            player_node, BAG, topics=INPUT_TOPICS, max_speed=True, duration_s=DURATION_S
        )
        assert player.wait_for_subscribers(sleep=spin)
        result = player.play(sleep=spin)
        stats = node.pipeline.statistics

        def received() -> dict[str, int]:
            return {
                topic: stats.inputs[name].received
                for name, topic in node.config.topics.items()
                if topic in result.published
            }

        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and (
            received() != result.published
            or min(len(twists), len(sideslips), len(stiffness_rr)) < stats.steps
            or stats.steps == 0
        ):
            spin(0.01)
        # Nothing dropped: every published input reached the pipeline.
        assert received() == result.published
        assert stats.total_rejected() == 0 and not stats.held
    finally:
        executor.shutdown()
        for n in (player_node, recorder, node):
            n.destroy_node()

    offline = replay_bag(BAG, build_configuration(load_yaml(PARAMS))).estimates
    live_stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in twists])
    count = live_stamps.size
    assert count >= DURATION_S * 1000 - 10
    offline_stamps = np.round(offline["stamp"][:count] * 1e9).astype(np.int64)
    assert np.all(np.abs(live_stamps - offline_stamps) <= 1000)  # same steps (float s vs ns)
    live_velocity = np.array(
        [[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z] for m in twists]
    )
    assert np.allclose(live_velocity, offline["velocity"][:count], rtol=1e-12, atol=1e-12)
    assert np.allclose(sideslips[:count], offline["sideslip"][:count], rtol=1e-12, atol=1e-15)
    assert np.allclose(stiffness_rr[:count], offline["stiffness/rear_right"][:count], rtol=1e-12)
    live_cov = np.array(
        [np.asarray(m.twist.covariance).reshape(6, 6)[np.ix_((0, 1, 5), (0, 1, 5))] for m in twists]
    )
    assert np.allclose(live_cov, offline["velocity_covariance"][:count], rtol=1e-12, atol=1e-18)
