"""The vehicle_state_estimator node in one process: topics in, estimates and diagnostics out.

A private rclpy Context on a domain of its own (and localhost-only discovery) keeps
parallel test runs apart. A "driver" node publishes the inputs over DDS and records
the outputs; a fresh estimator node is created for each test.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from conftest import start_module  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import TwistStamped, TwistWithCovarianceStamped, WrenchStamped  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from vehicle_state_estimator.estimator import Estimator  # noqa: E402
from vehicle_state_estimator.parameters import (  # noqa: E402
    SPECS,
    build_configuration,
    defaults,
    load_yaml,
)
from vehicle_state_estimator.ros.node import VehicleStateEstimatorNode  # noqa: E402
from vehicle_state_estimator.signals import WHEELS  # noqa: E402

DOMAIN_ID = 100 + os.getpid() % 100
ROOT = Path(__file__).resolve().parents[1]
NS = "/vehicle_state_estimator"
DT = 0.001
INPUT_TOPICS = {
    "imu": ("/imu/data", Imu),
    "twist": ("/vehicle/twist", TwistStamped),
    "steering": ("/steering/joint_states", JointState),
    **{f"wheel_{w}": (f"/wheel_forces/{w}", WrenchStamped) for w in WHEELS},
}


def stamp_msg(t: float) -> Time:
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def step_messages(
    t: float, speed: float = 20.0, steer: float = 0.01, yaw_rate: float | None = None
) -> dict[str, object]:
    """One step of plausible inputs (a gentle left turn) stamped at t, by input name."""
    r = speed * steer / 2.78 if yaw_rate is None else yaw_rate
    stamp = stamp_msg(t)
    imu = Imu()
    imu.header.stamp, imu.header.frame_id = stamp, "base_link"
    imu.angular_velocity.z = r
    imu.orientation_covariance[0] = -1.0
    twist = TwistStamped()
    twist.header.stamp, twist.header.frame_id = stamp, "base_link"
    twist.twist.linear.x = speed
    steering = JointState()
    steering.header.stamp = stamp
    steering.name = [f"{w}_steer" for w in WHEELS[:2]]  # rear joints absent: 0 rad
    steering.position = [steer, steer]
    messages: dict[str, object] = {"imu": imu, "twist": twist, "steering": steering}
    lateral = 1530.0 * speed * r / 4.0
    for w in WHEELS:
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, f"{w}_wheel"
        wrench.wrench.force.x = 50.0
        wrench.wrench.force.y = lateral
        wrench.wrench.force.z = 3750.0
        messages[f"wheel_{w}"] = wrench
    return messages


class Driver:
    """Publishes the inputs and records every output of the estimator node."""

    def __init__(self, context: object) -> None:
        self.node = rclpy.create_node("vse_test_driver", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.publishers = {
            name: self.node.create_publisher(cls, topic, qos)
            for name, (topic, cls) in INPUT_TOPICS.items()
        }
        self.clock = self.node.create_publisher(Clock, "/clock", 10)
        self.received: dict[str, list] = defaultdict(list)
        outputs = {
            "twist": (f"{NS}/twist", TwistWithCovarianceStamped),
            "sideslip": (f"{NS}/sideslip_angle", Float64),
            "diagnostics": ("/diagnostics", DiagnosticArray),
            **{w: (f"{NS}/cornering_stiffness/{w}", Float64) for w in ("front", "rear", *WHEELS)},
        }
        for key, (topic, cls) in outputs.items():
            self.node.create_subscription(
                cls, topic, lambda msg, key=key: self.received[key].append(msg), 1000
            )
        self.reset_client = self.node.create_client(Trigger, f"{NS}/reset")
        self.t = 1_000_000.0  # s: message time of the next step

    def clear(self) -> None:
        self.received.clear()


@pytest.fixture(scope="module")
def driver(context):
    d = Driver(context)
    yield d
    d.node.destroy_node()


class Harness:
    """A fresh estimator node, the driver, and an executor spun from the test thread."""

    def __init__(self, context: object, driver: Driver, node: VehicleStateEstimatorNode) -> None:
        self.driver = driver
        self.node = node
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(driver.node)
        self.executor.add_node(node)
        driver.clear()

    def spin_until(self, condition: Callable[[], bool], timeout: float = 5.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.005)
        return condition()

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def wait_connected(self) -> None:
        pubs = self.driver.publishers.values()
        subs = self.node._inputs
        assert self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs))
        assert self.spin_until(lambda: all(s.get_publisher_count() > 0 for s in subs))
        twist = self.node.outputs._twist
        assert self.spin_until(lambda: twist.get_subscription_count() > 0)

    def received_total(self) -> int:
        return sum(s.received for s in self.node.pipeline.statistics.inputs.values())

    def send(
        self,
        steps: int,
        skip: tuple[str, ...] = (),
        edit: Callable[[int, dict[str, object]], None] | None = None,
        **kwargs: float,
    ) -> None:
        """Publish ``steps`` steps (1 ms apart) in batches and spin until the node took them all."""
        d = self.driver
        for start in range(0, steps, 20):
            before = self.received_total()
            sent = 0
            for k in range(start, min(start + 20, steps)):
                messages = step_messages(d.t, **kwargs)
                if edit is not None:
                    edit(k, messages)
                for name, msg in messages.items():
                    if name not in skip:
                        d.publishers[name].publish(msg)
                        sent += 1
                d.t += DT
            target = before + sent
            assert self.spin_until(lambda t=target: self.received_total() >= t), (
                f"node received {self.received_total() - before} of {sent} messages"
            )

    def wait_outputs(self, key: str, count: int, timeout: float = 5.0) -> list:
        assert self.spin_until(lambda: len(self.driver.received[key]) >= count, timeout), (
            f"{key}: {len(self.driver.received[key])} < {count}"
        )
        return self.driver.received[key]

    def diagnostics(self) -> dict[str, dict]:
        """The newest /diagnostics message as status name -> {level, message, values}."""
        before = len(self.driver.received["diagnostics"])
        self.wait_outputs("diagnostics", before + 1)
        msg = self.driver.received["diagnostics"][-1]
        return {
            s.name.split(": ", 1)[1]: {
                "level": s.level[0] if isinstance(s.level, bytes) else s.level,
                "message": s.message,
                "values": {kv.key: kv.value for kv in s.values},
            }
            for s in msg.status
        }

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.remove_node(self.driver.node)
        self.node.destroy_node()
        self.executor.shutdown()


@pytest.fixture
def make_harness(context, driver):
    made: list[Harness] = []

    def make(**overrides: object) -> Harness:
        params = [Parameter("diagnostics_period", value=0.1)]
        params += [Parameter(k, value=v) for k, v in overrides.items()]
        node = VehicleStateEstimatorNode(context=context, parameter_overrides=params)
        harness = Harness(context, driver, node)
        made.append(harness)
        harness.wait_connected()
        return harness

    yield make
    for harness in made:
        harness.close()


@pytest.fixture
def harness(make_harness) -> Harness:
    return make_harness()


def rejected(h: Harness, name: str) -> dict[str, int]:
    return dict(h.node.pipeline.statistics.inputs[name].rejected)


def all_finite(h: Harness) -> bool:
    twists = h.driver.received["twist"]
    floats = [m.data for k in ("sideslip", *WHEELS) for m in h.driver.received[k]]
    values = [v for m in twists for v in (*m.twist.covariance, m.twist.twist.linear.y)]
    return all(math.isfinite(v) for v in (*floats, *values))


# ----------------------------------------------------------------------------- outputs


def test_outputs_for_every_step(harness: Harness) -> None:
    t0 = harness.driver.t
    harness.send(100)
    twists = harness.wait_outputs("twist", 99)
    harness.wait_outputs("sideslip", 99)
    for w in WHEELS:
        harness.wait_outputs(w, 99)
    assert harness.node.outputs.tyres == WHEELS  # four-wheel: per-wheel topics only
    last = twists[-1]
    assert last.header.frame_id == "base_link"
    stamp = last.header.stamp.sec + 1e-9 * last.header.stamp.nanosec
    assert t0 < stamp <= harness.driver.t  # stamped with the estimate (message) time
    assert last.twist.twist.linear.x == pytest.approx(20.0, abs=0.5)
    cov = np.array(last.twist.covariance).reshape(6, 6)
    assert cov[0, 0] > 0 and cov[5, 5] > 0 and cov[2, 2] == 1e6
    beta = harness.driver.received["sideslip"][-1].data
    assert abs(beta) < 0.05  # rad: a gentle turn
    stiffness = harness.driver.received["front_left"][-1].data
    assert 1e3 <= stiffness <= 1e6  # N/rad, within the clamp
    assert all_finite(harness)
    assert harness.node.outputs.statistics.skipped_non_finite == 0


def test_bicycle_publishes_axle_stiffness(make_harness) -> None:
    h = make_harness(model="bicycle")
    h.send(40)
    h.wait_outputs("front", 39)
    h.wait_outputs("rear", 39)
    assert h.node.outputs.tyres == ("front", "rear")


def test_diagnostics_report_inputs_and_filter(harness: Harness) -> None:
    harness.send(200)
    # the first /diagnostics after the send can have been published before the node
    # took its last messages (in flight meanwhile: 199 received); the next one cannot
    harness.diagnostics()
    diag = harness.diagnostics()
    assert set(diag) >= {"filter", "outputs", "input imu", "input wheel_rear_right"}
    imu = diag["input imu"]["values"]
    assert int(imu["received"]) == 200 and int(imu["rejected"]) == 0
    assert float(imu["rate_hz"]) == pytest.approx(1000.0, rel=0.01)
    filt = diag["filter"]["values"]
    assert int(filt["steps"]) >= 199
    for key in ("nis_mean_per_dof", "nis_band_low", "nis_band_high", "step_time_us_p50"):
        assert math.isfinite(float(filt[key])), key
    assert filt["stiffness_observable"] in ("true", "false")
    assert int(diag["outputs"]["values"]["published"]) >= 199
    # the recent log checks run in the node (test_recent_log_checks.py): 0.2 s is too
    # little to tell anything yet
    assert harness.node._pipeline.runs_recent_log_checks
    assert filt["wheel_force_lag_ms"] == "nan" and filt["lateral_balance"] == "nan"


def test_diagnostics_follow_sim_time(make_harness) -> None:
    h = make_harness(use_sim_time=True)
    sim = 5000.0
    for _ in range(50):
        h.driver.clock.publish(Clock(clock=stamp_msg(sim)))
        h.spin_for(0.01)
        sim += 0.01
        if h.driver.received["diagnostics"]:
            break
    msg = h.wait_outputs("diagnostics", 1)[-1]
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    assert 5000.0 <= stamp <= sim + 1e-6


# ----------------------------------------------------------------------------- services


def test_reset_service(harness: Harness) -> None:
    harness.send(50)
    client = harness.driver.reset_client
    assert harness.spin_until(client.service_is_ready)
    future = client.call_async(Trigger.Request())
    assert harness.spin_until(future.done)
    assert future.result().success
    assert harness.node.pipeline.statistics.resets == 1
    before = len(harness.driver.received["twist"])
    harness.send(20)  # the filter starts again and publishes
    harness.wait_outputs("twist", before + 15)


# ----------------------------------------------------------------------------- parameters


def test_descriptors_come_from_the_table(harness: Harness) -> None:
    (model, mass, noise, decimation) = harness.node.describe_parameters(
        ["model", "vehicle.mass", "process_noise", "publish_decimation"]
    )
    assert model.read_only and "four_wheel" in model.additional_constraints
    assert "[kg]" in mass.description and not mass.read_only
    assert mass.floating_point_range[0].from_value == SPECS["vehicle.mass"].minimum
    assert noise.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert harness.node.get_parameter("process_noise").value is not None
    assert decimation.integer_range[0].from_value == 1
    assert harness.node.get_parameter("steering.joint_names").value == [
        f"{w}_steer" for w in WHEELS
    ]


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("process_noise", [1.0, 2.0, 3.0], "process_noise has 3 values"),
        ("process_noise", [-1.0] * 11, "below its minimum"),
        ("measurement_noise", [float("nan")] * 6, "finite"),
        ("initial_covariance", [float(i) for i in range(121)], "not symmetric"),
        ("vehicle.mass", float("nan"), ""),
        ("vehicle.mass", -5.0, ""),
        ("stiffness_min", 2.0e6, "stiffness_min must be below stiffness_max"),
        ("steering.joint_names", ["a", "b"], ""),
        ("model", "bicycle", ""),
        ("trigger", "nonsense", "trigger must be one of"),
        ("lateral_force_offsets", [300.0, 0.0, 0.0], "lateral_force_offsets has 3 values"),
        ("lateral_force_offsets", [4000.0, 0.0, 0.0, 0.0], "above its maximum"),
    ],
)
def test_invalid_change_is_refused_and_old_value_stays(
    harness: Harness, name: str, value: object, reason: str
) -> None:
    old = harness.node.get_parameter(name).value
    config = harness.node.config
    (result,) = harness.node.set_parameters([Parameter(name, value=value)])
    assert not result.successful
    assert result.reason
    assert reason in result.reason
    assert harness.node.get_parameter(name).value == old
    assert harness.node.config is config


def test_every_refusal_is_logged_with_its_reason(harness: Harness, monkeypatch) -> None:
    """rclpy's own refusals (range, type, read-only) as well as the node's whole-set one."""
    logged: list[str] = []
    monkeypatch.setattr(harness.node.get_logger(), "warning", logged.append)
    changes = [
        [Parameter("min_speed", value=-1.0)],  # outside its descriptor's range
        [Parameter("min_speed", value="fast")],  # a string for a double
        [Parameter("topics.imu", value="/other")],  # read-only
        [Parameter("stiffness_min", value=2.0e6)],  # the whole set: above stiffness_max
    ]
    for change in changes:
        (result,) = harness.node.set_parameters(change)
        assert not result.successful
    result = harness.node.set_parameters_atomically([Parameter("min_speed", value=-1.0)])
    assert not result.successful  # the parameter service's path
    assert len(logged) == 5, logged
    for line, change in zip(logged, [*changes, changes[0]], strict=True):
        assert line.startswith(f"parameter change refused ({change[0].name}): ")
        assert len(line) > len(f"parameter change refused ({change[0].name}): ") + 5


def test_refused_atomic_change_as_a_whole(harness: Harness) -> None:
    # Each value alone is fine; together stiffness_min >= stiffness_max.
    result = harness.node.set_parameters_atomically(
        [Parameter("stiffness_min", value=5.0e5), Parameter("stiffness_max", value=4.0e5)]
    )
    assert not result.successful and "stiffness_min" in result.reason
    assert harness.node.get_parameter("stiffness_max").value == SPECS["stiffness_max"].default


def test_live_change_takes_effect_at_the_next_step(harness: Harness) -> None:
    harness.send(30)
    assert not harness.node.pipeline.statistics.held
    (result,) = harness.node.set_parameters([Parameter("min_speed", value=30.0)])
    assert result.successful, result.reason
    harness.send(10)
    held = harness.node.pipeline.statistics.held
    assert sum(held.values()) >= 9, held  # 20 m/s is now below the minimum
    (result,) = harness.node.set_parameters([Parameter("min_speed", value=1.0)])
    assert result.successful, result.reason
    results = harness.node.set_parameters(
        [Parameter("frame_id", value="chassis"), Parameter("publish_decimation", value=5)]
    )
    assert all(r.successful for r in results)
    harness.send(50)
    harness.spin_for(0.05)
    chassis = [m for m in harness.driver.received["twist"] if m.header.frame_id == "chassis"]
    assert 9 <= len(chassis) <= 11  # every 5th of 50 steps, in the new frame
    (result,) = harness.node.set_parameters(
        [Parameter("process_noise", value=[1e-4, 1e-13, 1e-5, *[1e-4] * 4, *[1e5] * 4])]
    )
    assert result.successful, result.reason
    assert harness.node.pipeline.estimator.settings.process_noise[7, 7] == 1e5
    (result,) = harness.node.set_parameters(
        [Parameter("lateral_force_offsets", value=[300.0, 0.0, -20.0, 0.0])]
    )
    assert result.successful, result.reason
    assert harness.node.pipeline.estimator.settings.lateral_force_offsets == (300, 0, -20, 0)
    harness.send(20)
    health = harness.node.pipeline.statistics.last_lateral_force_offsets
    assert health[0] == pytest.approx(300.0) and health[2] == pytest.approx(-20.0)


def test_params_file(context, tmp_path) -> None:
    path = tmp_path / "vehicle.yaml"
    path.write_text(
        "vehicle_state_estimator:\n"
        "  ros__parameters:\n"
        "    model: bicycle\n"
        "    vehicle:\n"
        "      mass: 1600\n"  # an integer for a double: accepted
        "    process_noise: [1.0e-12, 1.5e-6, 1.5e5, 1.1e5]\n"
        "    steering:\n"
        "      mode: ackermann\n"
    )
    node = VehicleStateEstimatorNode(
        context=context, cli_args=["--ros-args", "--params-file", str(path)]
    )
    try:
        assert node.config.filter.model == "bicycle"
        assert node.config.filter.vehicle.mass == 1600.0
        assert node.config.steering.mode == "ackermann"
        assert node.config.filter.process_noise[2, 2] == 1.5e5
    finally:
        node.destroy_node()


def test_invalid_params_file_fails_to_start(context, tmp_path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("vehicle_state_estimator:\n  ros__parameters:\n    process_noise: [1.0, 2.0]\n")
    with pytest.raises(ValueError, match="process_noise"):
        VehicleStateEstimatorNode(
            context=context, cli_args=["--ros-args", "--params-file", str(path)]
        )


# ----------------------------------------------------------------------------- bad input


def set_nan_yaw_rate(k: int, m: dict) -> None:
    if k % 10 == 3:
        m["imu"].angular_velocity.z = float("nan")


def test_non_finite_fields_are_rejected(harness: Harness) -> None:
    def edit(k: int, m: dict) -> None:
        set_nan_yaw_rate(k, m)
        if k % 10 == 5:
            m["wheel_front_left"].wrench.force.y = float("inf")
        if k % 10 == 7:
            m["twist"].twist.linear.x = float("nan")

    harness.send(100, edit=edit)
    assert rejected(harness, "imu") == {"non_finite": 10}
    assert rejected(harness, "wheel_front_left") == {"non_finite": 10}
    assert rejected(harness, "twist") == {"non_finite": 10}
    diag = harness.diagnostics()
    assert diag["input imu"]["values"]["rejected.non_finite"] == "10"
    assert diag["input imu"]["level"] == 1
    assert int(diag["filter"]["values"]["rejected_messages"]) == 30
    assert any("imu message rejected (non_finite)" in w for w in harness.node.warnings)
    harness.wait_outputs("twist", 85)
    assert all_finite(harness)


def test_absurd_magnitudes_are_rejected(harness: Harness) -> None:
    def edit(k: int, m: dict) -> None:
        if k == 4:
            m["twist"].twist.linear.x = 1000.0
        if k == 5:
            m["imu"].angular_velocity.z = 50.0
        if k == 6:
            m["wheel_rear_right"].wrench.force.z = 1e6
        if k == 7:
            m["steering"].position = [1.2, 1.2]  # beyond the physical steer range

    harness.send(20, edit=edit)
    for name in ("twist", "imu", "wheel_rear_right", "steering"):
        assert rejected(harness, name) == {"out_of_range": 1}, name
    assert any("out_of_range" in w for w in harness.node.warnings)


def test_missing_front_steer_joint_is_rejected(harness: Harness) -> None:
    def edit(k: int, m: dict) -> None:
        if k == 2:
            m["steering"].name = ["front_left_steer", "something_else"]

    harness.send(10, edit=edit)
    assert rejected(harness, "steering") == {"missing_joint": 1}


def test_stamps_backwards_and_jumping(harness: Harness) -> None:
    harness.send(20)
    harness.driver.t -= 0.010  # 10 ms back: every input refuses its stamps for 10 steps
    harness.send(20)
    # 10 refused: not after the previous stamp, or (float rounding) a few ns after it
    refused = rejected(harness, "imu")
    assert sum(refused.values()) == 10 and set(refused) <= {"stamp_not_increasing", "too_close"}
    resets = harness.node.pipeline.statistics.resets
    harness.driver.t += 2.0  # a forward gap beyond max_step_dt re-initialises the filter
    harness.send(20)
    assert harness.node.pipeline.statistics.resets == resets + 1
    harness.driver.t -= 5.0  # a clock reset far back also restarts
    harness.send(20)
    assert harness.node.pipeline.statistics.resets == resets + 2
    assert any("stamp_not_increasing" in w for w in harness.node.warnings)
    assert all_finite(harness)


def test_silent_wheel_topic_is_stale(harness: Harness) -> None:
    harness.send(30)
    harness.send(100, skip=("wheel_rear_right",))
    stats = harness.node.pipeline.statistics
    assert stats.inputs["wheel_rear_right"].stale_steps > 40
    diag = harness.diagnostics()
    status = diag["input wheel_rear_right"]
    assert status["level"] == 1 and status["message"].startswith("stale")
    assert int(status["values"]["stale_steps"]) > 40
    assert any("wheel_rear_right: stale" in w for w in harness.node.warnings)
    assert all_finite(harness)


def test_a_status_that_stays_the_same_is_logged_once_not_every_period(harness) -> None:
    """A node up before its inputs: "no message yet" once per input, not once a second.

    Diagnostics every 0.1 s for 2.5 s; the topic carries each period, the log each kind
    of message once (again after ``STATUS_REMINDER_PERIOD``) and again when it changes.
    """
    harness.spin_for(2.5)
    lines = [w for w in harness.node.warnings if "input imu: no message yet" in w]
    assert len(lines) == 1, harness.node.warnings
    assert harness.diagnostics()["input imu"]["message"] == "no message yet"
    harness.send(30)
    harness.send(100, skip=("wheel_rear_right",))
    stale = [w for w in harness.node.warnings if "wheel_rear_right: stale" in w]
    assert len(stale) == 1  # the age in the message changes every period, its kind does not


def test_a_flapping_status_is_logged_at_most_once_a_second(harness, monkeypatch) -> None:
    """OK / problem alternating every period: one line a second, as the old throttle;
    a new kind of problem a second later is logged; the same kind again only after 10 s."""
    from vehicle_state_estimator.diagnostics import OK, WARN
    from vehicle_state_estimator.ros import node as node_module

    clock = {"t": 1000.0}
    monkeypatch.setattr(node_module.time, "monotonic", lambda: clock["t"])
    node = harness.node
    before = len(node.warnings)

    def tick(level: int, message: str, dt: float = 0.1) -> None:
        clock["t"] += dt
        node._log_status(level, "x: input imu", message)  # noqa: SLF001 - the unit

    for k in range(9):  # 0.9 s of flapping
        tick(WARN if k % 2 == 0 else OK, f"rate {900 + k}.0 Hz outside [900.0, 1100.0] Hz")
    assert len(node.warnings) - before == 1
    tick(WARN, "stale: last message 0.012 s ago", dt=0.2)  # a new kind, 1.1 s later
    assert len(node.warnings) - before == 2
    for _ in range(50):  # the same kind for 5 s: not again
        tick(WARN, "stale: last message 0.512 s ago")
    assert len(node.warnings) - before == 2
    tick(WARN, "stale: last message 6.0 s ago", dt=5.0)  # 10.1 s after: a reminder
    assert len(node.warnings) - before == 3


def test_wheel_never_seen_does_not_block(make_harness) -> None:
    h = make_harness()
    h.send(60, skip=("wheel_front_left",))
    twists = h.wait_outputs("twist", 40)  # released by the sync window, the row dropped
    assert twists
    diag = h.diagnostics()
    assert diag["input wheel_front_left"]["level"] == 3  # STALE: no message yet
    assert all_finite(h)


def test_low_speed_and_reversing_hold(harness: Harness) -> None:
    harness.send(20)
    harness.send(20, speed=0.3)
    harness.send(20, speed=-5.0)
    held = harness.node.pipeline.statistics.held
    assert sum(held.values()) >= 38, held
    assert any("filter held" in w for w in harness.node.warnings)
    diag = harness.diagnostics()
    assert any(k.startswith("held.") for k in diag["filter"]["values"])
    assert all_finite(harness)


def test_covariance_loss_and_non_finite_estimate_are_not_published(harness: Harness) -> None:
    """The estimator's own repair is the core's test; here: the node counts, logs, skips."""
    estimator = harness.node.pipeline.estimator
    real_step = estimator.step
    calls = {"n": 0}

    def broken_step(signals):  # noqa: ANN001, ANN202
        estimate = real_step(signals)
        calls["n"] += 1
        if calls["n"] % 2:
            return estimate
        health = replace(estimate.health, covariance_repaired=True, reset=True)
        return replace(estimate, sideslip=float("nan"), health=health)

    estimator.step = broken_step
    harness.send(40)
    stats = harness.node.pipeline.statistics
    assert stats.covariance_repairs >= 19 and stats.resets >= 19
    # The pipeline already withholds them (invalid: the filter reset), counted.
    assert stats.invalid_steps >= 19 and stats.divergences >= 19
    harness.spin_for(0.05)
    assert all_finite(harness)
    diag = harness.diagnostics()
    assert int(diag["filter"]["values"]["covariance_repairs"]) >= 19
    assert int(diag["filter"]["values"]["invalid_steps"]) >= 19
    assert any("diverged" in w for w in harness.node.warnings)


def test_reliable_input_qos(make_harness) -> None:
    h = make_harness(input_qos="reliable")
    qos = h.node._inputs[0].qos_profile
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    h.send(40)
    h.wait_outputs("twist", 39)


def test_default_input_qos_is_sensor_data(harness: Harness) -> None:
    qos = harness.node._inputs[0].qos_profile
    assert qos.reliability == qos_profile_sensor_data.reliability
    assert qos.durability == qos_profile_sensor_data.durability


# ----------------------------------------------------------------------------- main()


def test_main_refuses_invalid_parameters(tmp_path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("vehicle_state_estimator:\n  ros__parameters:\n    min_speed: -1.0\n")
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "vehicle_state_estimator.ros.node",
            "--ros-args",
            "--params-file",
            str(path),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1
    assert "min_speed" in done.stderr


def test_main_runs_and_stops_on_sigint(tmp_path) -> None:
    # The node process loads the default model's kernels from the on-disk cache; build
    # them here first, or a cold cache (a fresh clone, 20-100 s on a loaded machine)
    # keeps the node compiling for longer than the window below.
    Estimator(build_configuration(defaults()).filter)
    process = start_module(
        "vehicle_state_estimator.ros.node",
        ["--ros-args", "-p", "diagnostics_period:=0.1"],
        DOMAIN_ID + 1,
    )
    try:
        lines = []
        end = time.monotonic() + 30
        while time.monotonic() < end:
            line = process.stdout.readline()
            lines.append(line)
            if "no filter step yet" in line:  # the diagnostics timer runs under spin
                break
        process.send_signal(signal.SIGINT)
        process.wait(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    output = "".join(lines)
    assert "started: model four_wheel" in output
    assert "no filter step yet" in output
    assert process.returncode == 0


def test_sigint_while_messages_flow_stops_cleanly(tmp_path) -> None:
    """Ctrl-C on a node in the middle of a bag, then on the player: exit 0, no error line.

    A KeyboardInterrupt raised in an input's callback, or a publish on the context the
    Ctrl-C shut down, was reported as a failed callback (or a traceback and exit 1).
    """
    Estimator(build_configuration(load_yaml(ROOT / "config/bmw_320i.yaml")).filter)
    node = start_module(
        "vehicle_state_estimator.ros.node",
        ["--ros-args", "--params-file", str(ROOT / "config/bmw_320i.yaml")],
        DOMAIN_ID + 2,
    )
    player = None
    try:
        lines = []
        end = time.monotonic() + 60
        while time.monotonic() < end:
            line = node.stdout.readline()
            lines.append(line)
            if "started:" in line:
                break
        player = start_module(
            "vehicle_state_estimator.ros.player",
            [str(ROOT / "bags/dlc_80kmh.mcap"), "--loop"],
            DOMAIN_ID + 2,
        )
        time.sleep(6.0)  # the player starts (about 2 s) and plays
        node.send_signal(signal.SIGINT)
        rest, _ = node.communicate(timeout=20)
        assert player is not None
        player.send_signal(signal.SIGINT)
        played, _ = player.communicate(timeout=20)
    finally:
        for process in (node, player):
            if process is not None and process.poll() is None:
                process.kill()
    output = "".join(lines) + rest
    received = re.search(r"stopped: (\d+) message\(s\) received", output)
    assert received is not None and int(received.group(1)) > 1000, output  # mid-stream
    assert node.returncode == 0 and player.returncode == 0, output + played
    for text in ("Traceback", "Exception in", "FATAL", "context is invalid"):
        assert text not in output and text not in played


def test_velocity_sensor_only_for_the_variant(context) -> None:
    topics = {}
    for variant in (False, True):
        node = VehicleStateEstimatorNode(
            context=context, parameter_overrides=[Parameter("measure_velocity", value=variant)]
        )
        topics[variant] = [s.topic_name for s in node._inputs]
        node.destroy_node()
    assert "/vehicle/velocity_sensor" not in topics[False]
    assert "/vehicle/velocity_sensor" in topics[True] and len(topics[True]) == 8


def test_ackermann_steering_input(make_harness) -> None:
    h = make_harness(**{"steering.mode": "ackermann"})

    def edit(k: int, m: dict) -> None:
        m["steering"].name, m["steering"].position = ["front_steer"], [0.02]

    h.send(30, edit=edit)
    assert not rejected(h, "steering")
    h.wait_outputs("twist", 29)


def test_unexpected_input_frame_is_counted_and_warned_once(make_harness) -> None:
    h = make_harness()

    def edit(k: int, m: dict) -> None:
        m["imu"].header.frame_id = "imu_link"

    h.send(30, edit=edit)
    assert h.node.frame_mismatches == {"imu": 30}
    assert sum("frame_id 'imu_link'" in w for w in h.node.warnings) == 1, list(h.node.warnings)
    # a diagnostics message published while the last messages were still queued can
    # arrive first (CI: '29'): the count is read from the next ones, until all 30 are in
    frames = h.diagnostics()["frames"]
    for _ in range(5):
        if frames["values"]["mismatches.imu"] == "30":
            break
        frames = h.diagnostics()["frames"]
    assert frames["values"]["mismatches.imu"] == "30"
    assert frames["values"]["expected.imu"] == "base_link"
    assert frames["level"] == 1  # WARN


def test_frames_status_returns_to_ok_once_the_frames_are_right(make_harness) -> None:
    """Mismatches are judged over the diagnostics window, as every other count."""
    h = make_harness(diagnostics_period=0.05, rate_window=3)

    def edit(k: int, m: dict) -> None:
        m["imu"].header.frame_id = "imu_link"

    h.send(20, edit=edit)
    assert h.diagnostics()["frames"]["level"] == 1  # WARN
    h.send(20)  # the expected frames again: after a whole window the status is OK
    # A window is 3 periods, so the status is OK from the 4th message after the last
    # mismatch; on a loaded machine messages published before it may still be queued
    # for the driver, hence the allowance of a few more.
    levels = []
    while len(levels) < 12 and (not levels or levels[-1] != 0):
        levels.append(h.diagnostics()["frames"]["level"])
    assert levels[-1] == 0, levels
    assert all(level == 0 for level in (h.diagnostics()["frames"]["level"] for _ in range(3)))
    assert h.node.frame_mismatches == {"imu": 20}  # the lifetime count stays in the values
