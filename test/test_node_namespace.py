"""The node in a vehicle stack: namespaced and renamed nodes read their parameter file,
relative topics resolve in the namespace (and follow remappings), ~/twist is the CoG
twist moved to base_link, and the stamped outputs carry value, variance and stamp."""

from __future__ import annotations

import math
import os
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import (  # noqa: E402
    TwistStamped,
    TwistWithCovarianceStamped,
    Vector3Stamped,
    WrenchStamped,
)
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from test_node import step_messages  # noqa: E402

from vehicle_state_estimator.parameters import load_yaml  # noqa: E402
from vehicle_state_estimator.ros.node import VehicleStateEstimatorNode  # noqa: E402
from vehicle_state_estimator.signals import WHEELS  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "config" / "bmw_320i.yaml"
FILE_MASS = load_yaml(CONFIG)["vehicle.mass"]  # 1093.295 kg, not the built-in 1530
DOMAIN_ID = 20 + os.getpid() % 60
TYPES = {
    "imu": Imu,
    "twist": TwistStamped,
    "steering": JointState,
    **{f"wheel_{w}": WrenchStamped for w in WHEELS},
}


def make_node(context, *ros_args: str) -> VehicleStateEstimatorNode:
    return VehicleStateEstimatorNode(context=context, cli_args=["--ros-args", *ros_args])


def spin_until(executor, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end and not condition():
        executor.spin_once(timeout_sec=0.005)
    return condition()


def test_namespaced_node_reads_a_slash_star_star_file(context) -> None:
    assert FILE_MASS != 1530.0
    node = make_node(context, "-r", "__ns:=/car1", "--params-file", str(CONFIG))
    try:
        assert node.get_fully_qualified_name() == "/car1/vehicle_state_estimator"
        assert node.get_parameter("vehicle.mass").value == pytest.approx(FILE_MASS)
        assert node.config.filter.vehicle.mass == pytest.approx(FILE_MASS)
        assert not any("no parameter came" in w for w in node.warnings)
        # relative inputs resolve in the namespace, outputs in the node's private one
        assert node.topics["imu"] == "/car1/imu/data"
        assert node.topics["wheel_rear_right"] == "/car1/wheel_forces/rear_right"
        assert node.outputs._twist.topic_name == "/car1/vehicle_state_estimator/twist"
    finally:
        node.destroy_node()


def test_renamed_node_reads_its_file(context) -> None:
    node = make_node(context, "-r", "__node:=front_estimator", "--params-file", str(CONFIG))
    try:
        assert node.get_name() == "front_estimator"
        assert node.get_parameter("vehicle.mass").value == pytest.approx(FILE_MASS)
        assert node.outputs._sideslip.topic_name == "/front_estimator/sideslip_angle"
    finally:
        node.destroy_node()


def test_namespaced_file_key_and_a_file_for_another_node(context, tmp_path) -> None:
    keyed = tmp_path / "car2.yaml"
    keyed.write_text(
        "/car2/vehicle_state_estimator:\n  ros__parameters:\n    vehicle.mass: 999.0\n"
    )
    node = make_node(context, "-r", "__ns:=/car2", "--params-file", str(keyed))
    try:
        assert node.get_parameter("vehicle.mass").value == 999.0
        assert load_yaml(keyed, namespace="/car2")["vehicle.mass"] == 999.0
    finally:
        node.destroy_node()
    # the same file for a node in another namespace applies to nothing: said at start
    node = make_node(context, "-r", "__ns:=/car3", "--params-file", str(keyed))
    try:
        assert node.get_parameter("vehicle.mass").value == 1530.0
        assert any("no parameter came" in w and "/car3/" in w for w in node.warnings)
    finally:
        node.destroy_node()
    with pytest.raises(ValueError, match="no 'ros__parameters' section applies"):
        load_yaml(keyed, namespace="/car3")


def test_remapped_input_topic(context) -> None:
    node = make_node(context, "-r", "__ns:=/car1", "-r", "imu/data:=/sensors/imu")
    try:
        assert node.topics["imu"] == "/sensors/imu"
        assert node.topics["twist"] == "/car1/vehicle/twist"
    finally:
        node.destroy_node()


class Recorder:
    """Publishes inputs into /car1 and records the node's outputs."""

    def __init__(self, context) -> None:
        self.node = rclpy.create_node("vse_ns_test_driver", namespace="/car1", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        topics = {"imu": "imu/data", "twist": "vehicle/twist", "steering": "steering/joint_states"}
        topics.update({f"wheel_{w}": f"wheel_forces/{w}" for w in WHEELS})
        self.publishers = {
            name: self.node.create_publisher(TYPES[name], topic, qos)
            for name, topic in topics.items()
        }
        self.received: dict[str, list] = defaultdict(list)
        base = "/car1/vehicle_state_estimator"
        outputs = {
            "twist": (f"{base}/twist", TwistWithCovarianceStamped),
            "sideslip": (f"{base}/sideslip_angle", Float64),
            "sideslip_var": (f"{base}/sideslip_angle/with_variance", Vector3Stamped),
            "c_rl": (f"{base}/cornering_stiffness/rear_left", Float64),
            "c_rl_var": (f"{base}/cornering_stiffness/rear_left/with_variance", Vector3Stamped),
        }
        for key, (topic, cls) in outputs.items():
            self.node.create_subscription(
                cls, topic, lambda msg, key=key: self.received[key].append(msg), 1000
            )


def test_twist_in_base_link_and_stamped_outputs(context) -> None:
    cog_x = 1.4227  # base_link at the rear axle: the CoG is lr ahead of it
    node = make_node(
        context, "-r", "__ns:=/car1", "--params-file", str(CONFIG), "-p", f"frames.cog_x:={cog_x}"
    )
    rec = Recorder(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(rec.node)
    try:
        assert spin_until(
            executor, lambda: all(p.get_subscription_count() for p in rec.publishers.values())
        )
        outputs = node.outputs
        stamped = [outputs._sideslip_stamped, outputs._stiffness_stamped["rear_left"]]
        assert spin_until(
            executor,
            lambda: all(p.get_subscription_count() > 0 for p in [outputs._twist, *stamped]),
        )
        t = 2000.0
        steps = 60
        for _ in range(steps):
            for name, msg in step_messages(t, yaw_rate=0.3).items():
                rec.publishers[name].publish(msg)
            t += 0.001
        keys = ("twist", "sideslip", "sideslip_var", "c_rl", "c_rl_var")
        assert spin_until(executor, lambda: all(len(rec.received[k]) >= steps - 1 for k in keys))
    finally:
        executor.shutdown()
        rec.node.destroy_node()
        node.destroy_node()
    assert not node.frame_mismatches  # the test inputs carry the default frames
    count = min(len(rec.received[k]) for k in keys)
    for i in range(count):
        twist = rec.received["twist"][i]
        vx, vy_bl = twist.twist.twist.linear.x, twist.twist.twist.linear.y
        r = twist.twist.twist.angular.z
        beta = rec.received["sideslip"][i].data  # CoG sideslip = atan2(Vy_cog, Vx)
        # rigid body: v_bl = v_cog + omega x (0 - p_cog) with p_cog = (cog_x, 0, 0)
        v_cog = np.array([vx, vx * math.tan(beta), 0.0])
        v_bl = v_cog + np.cross([0.0, 0.0, r], [-cog_x, 0.0, 0.0])
        assert twist.header.frame_id == "base_link"
        assert vy_bl == pytest.approx(v_bl[1], rel=1e-9, abs=1e-12)
        stamped = rec.received["sideslip_var"][i]
        assert stamped.header.stamp == twist.header.stamp  # the input step's stamp
        assert stamped.vector.x == beta
        assert stamped.vector.y > 0.0 and math.isfinite(stamped.vector.y)  # rad^2
        c = rec.received["c_rl_var"][i]
        assert c.header.stamp == twist.header.stamp
        assert c.vector.x == rec.received["c_rl"][i].data
        assert 0.0 < c.vector.y < 1e12  # (N/rad)^2
    assert abs(rec.received["twist"][-1].twist.twist.angular.z) > 0.1  # transfer exercised
    # nobody listens to the other tyres' with_variance topics: not built, not published
    assert node.outputs._stamped_wanted["front_left"] is False


def test_cog_to_base_link_against_sampled_rigid_body_motion() -> None:
    from vehicle_state_estimator.frames import cog_to_base_link

    rng = np.random.default_rng(7)
    mean = np.array([22.0, -0.4, 0.35])
    a = rng.normal(size=(3, 3))
    cov = a @ a.T * 1e-3
    cog_x = 1.3
    velocity, covariance = cog_to_base_link(mean, cov, cog_x)
    samples = rng.multivariate_normal(mean, cov, size=200_000)
    # each sample: v_bl = v_cog + omega x (p_bl - p_cog), p_bl - p_cog = (-cog_x, 0, 0)
    omega = np.column_stack([np.zeros(len(samples)), np.zeros(len(samples)), samples[:, 2]])
    moved = samples.copy()
    moved[:, :2] += np.cross(omega, [-cog_x, 0.0, 0.0])[:, :2]
    assert np.allclose(velocity, mean + [0.0, -mean[2] * cog_x, 0.0], rtol=0, atol=1e-12)
    assert np.allclose(covariance, np.cov(moved.T), rtol=0.02, atol=2e-5)


@pytest.mark.parametrize(
    ("key", "namespace", "node_name", "applies"),
    [
        ("/**", "/", "vehicle_state_estimator", True),
        ("/**", "/car1", "front", True),
        ("vehicle_state_estimator", "/", "vehicle_state_estimator", True),
        ("vehicle_state_estimator", "/car1", "vehicle_state_estimator", False),
        ("/car1/vehicle_state_estimator", "/car1", "vehicle_state_estimator", True),
        ("/car1/*", "/car1", "vehicle_state_estimator", True),
        ("/**/vehicle_state_estimator", "/car1/front", "vehicle_state_estimator", True),
        ("/car2/**", "/car1", "vehicle_state_estimator", False),
    ],
)
def test_load_yaml_node_keys(tmp_path, key, namespace, node_name, applies) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(f'"{key}":\n  ros__parameters:\n    vehicle:\n      mass: 1200.0\n')
    if applies:
        assert load_yaml(path, node_name, namespace) == {"vehicle.mass": 1200.0}
    else:
        with pytest.raises(ValueError, match="applies to node"):
            load_yaml(path, node_name, namespace)


def test_later_matching_section_wins(tmp_path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    vehicle.mass: 1200.0\n    min_speed: 2.0\n"
        "/car1/vehicle_state_estimator:\n  ros__parameters:\n    vehicle.mass: 900.0\n"
    )
    values = load_yaml(path, namespace="/car1")
    assert values == {"vehicle.mass": 900.0, "min_speed": 2.0}


def test_unknown_set_name_suggests_the_dotted_one() -> None:
    from vehicle_state_estimator.parameters import parse_override

    with pytest.raises(ValueError, match=r"did you mean vehicle\.mass\?"):
        parse_override("mass=1200")
    with pytest.raises(ValueError, match=r"did you mean ukf\.alpha"):
        parse_override("ukf.alpah=0.01")
    assert parse_override("vehicle.mass=1200") == ("vehicle.mass", 1200)


def test_replay_output_bag_moves_the_twist_like_the_node(tmp_path) -> None:
    from rosbags.highlevel import AnyReader

    from vehicle_state_estimator.replay.output_bag import write_estimates

    velocity = np.array([[20.0, 0.3, 0.25], [21.0, -0.2, -0.4]])
    cov = np.stack([np.diag([1e-3, 2e-3, 3e-4])] * 2)
    estimates = {
        "stamp": np.array([10.0, 10.001]),
        "sideslip": np.arctan2(velocity[:, 1], velocity[:, 0]),
        "velocity": velocity,
        "velocity_covariance": cov,
    }
    path = tmp_path / "out.mcap"
    write_estimates(path, estimates, "base_link", cog_x=1.5)
    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic.endswith("/twist")]
        twists = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections)]
    for msg, (vx, vy, r) in zip(twists, velocity, strict=True):
        assert msg.twist.twist.linear.y == pytest.approx(vy - r * 1.5, abs=1e-12)
        assert msg.twist.twist.linear.x == vx and msg.twist.twist.angular.z == r
        full = np.asarray(msg.twist.covariance).reshape(6, 6)
        assert full[1, 1] == pytest.approx(2e-3 + 1.5**2 * 3e-4)  # var(Vy - 1.5 r)
        assert full[1, 5] == pytest.approx(-1.5 * 3e-4)


def test_status_names_carry_the_namespace(context) -> None:
    """Two cars' estimators on one /diagnostics: their statuses' names differ."""
    names: dict[str, list[str]] = {}
    for ns in ("/car1", "/car2"):
        node = make_node(context, "-r", f"__ns:={ns}", "--params-file", str(CONFIG))
        sent: list = []
        node._diagnostics.publish = sent.append  # the message, not the topic, is checked
        try:
            node._publish_diagnostics()
            names[ns] = [s.name for s in sent[-1].status]
            # the logger names the node; the line does not repeat it
            assert node.warnings and not any("vehicle_state_estimator:" in w for w in node.warnings)
            assert any(w.startswith("input imu: no message yet") for w in node.warnings)
        finally:
            node.destroy_node()
    prefix = "car1/vehicle_state_estimator: "
    assert f"{prefix}filter" in names["/car1"] and f"{prefix}input imu" in names["/car1"]
    assert all(n.startswith(prefix) for n in names["/car1"])
    assert not set(names["/car1"]) & set(names["/car2"])
