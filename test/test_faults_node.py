"""Faults through the live node (over DDS, in one process): a smaller set than test_faults.

Uses the harness of test_node (a driver node publishing the inputs and recording the
outputs, a fresh estimator node per test).
"""

from __future__ import annotations

import math

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.exceptions import ParameterNotDeclaredException  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from test_node import (  # noqa: E402, F401 - fixtures used by name
    DOMAIN_ID,
    Harness,
    all_finite,
    driver,
    make_harness,
    rejected,
    stamp_msg,
)

from vehicle_state_estimator.diagnostics import ERROR, WARN  # noqa: E402


@pytest.fixture
def harness(make_harness) -> Harness:  # noqa: F811
    return make_harness()


def test_a_refused_wheel_degrades_at_once_and_the_filter_keeps_publishing(harness) -> None:
    harness.send(40)
    before = len(harness.driver.received["twist"])

    def nan_fy(k: int, m: dict) -> None:
        m["wheel_front_left"].wrench.force.y = math.nan

    harness.send(60, edit=nan_fy)
    stats = harness.node.pipeline.statistics
    assert rejected(harness, "wheel_front_left") == {"non_finite": 60}
    assert stats.degraded_steps >= 59 and stats.invalid_steps == 0
    twists = harness.wait_outputs("twist", before + 59)
    assert len({round(t.twist.twist.linear.y, 12) for t in twists[before:]}) > 30  # not frozen
    diag = harness.diagnostics()
    assert diag["filter"]["level"] == WARN and "wheel_front_left" in diag["filter"]["message"]
    assert any("estimate degraded" in w for w in harness.node.warnings)
    assert all_finite(harness)


def test_speed_zero_then_reversing_is_not_published(harness) -> None:
    harness.send(30)
    harness.spin_for(0.05)
    before = len(harness.driver.received["twist"])
    harness.send(30, speed=0.0)
    harness.send(30, speed=-5.0)
    harness.spin_for(0.1)
    assert len(harness.driver.received["twist"]) == before  # nothing frozen republished
    assert harness.node.pipeline.statistics.invalid_steps >= 59
    diag = harness.diagnostics()
    assert diag["filter"]["level"] == ERROR and "min_speed" in diag["filter"]["message"]
    harness.send(30)
    harness.wait_outputs("twist", before + 25)
    assert all_finite(harness)


@pytest.mark.parametrize("offset_s", [0.4, 3600.0])
def test_one_imu_stamp_ahead_is_refused_alone(harness, offset_s) -> None:
    harness.send(20)

    def ahead(k: int, m: dict) -> None:
        if k == 5:
            m["imu"].header.stamp = stamp_msg(harness.driver.t + offset_s)

    resets = harness.node.pipeline.statistics.resets
    harness.send(50, edit=ahead)
    assert sum(rejected(harness, "imu").values()) == 1
    assert harness.node.pipeline.statistics.resets == resets
    harness.wait_outputs("twist", 65)


def test_swapped_joint_names_are_refused(harness) -> None:
    harness.send(10)

    def swap(k: int, m: dict) -> None:
        if 3 <= k < 8:
            m["steering"].name = list(reversed(m["steering"].name))
            m["steering"].position = [0.011, 0.01]

    harness.send(20, edit=swap)
    assert rejected(harness, "steering") == {"joint_order_changed": 5}


def test_a_burst_40_ns_apart_is_refused_and_counted(make_harness) -> None:  # noqa: F811
    # Reliable inputs: the burst must reach the node whole (a best-effort link on a loaded
    # machine may lose part of 100 back-to-back messages: transport loss, not what is tested).
    harness = make_harness(input_qos="reliable")
    harness.send(10)
    imu = harness.driver.publishers["imu"]
    extra_count = 100

    def burst(k: int, m: dict) -> None:
        if k == 2:
            base = harness.driver.t
            for i in range(1, extra_count + 1):
                extra = type(m["imu"])()
                extra.header.stamp = stamp_msg(base + 40e-9 * i)
                extra.header.frame_id = "imu"
                extra.angular_velocity.z = 0.5
                imu.publish(extra)

    expected = harness.received_total() + 20 * len(harness.driver.publishers) + extra_count
    harness.send(20, edit=burst)
    # ``send`` waits for its own messages; the burst's are on top: wait for all of them.
    assert harness.spin_until(lambda: harness.received_total() >= expected)
    assert rejected(harness, "imu").get("too_close", 0) >= 90
    assert all_finite(harness)


def test_live_parameters(harness) -> None:
    (result,) = harness.node.set_parameters([Parameter("vehicle.mass", value=1500)])
    assert result.successful, result.reason  # an integer for a double
    assert harness.node.get_parameter("vehicle.mass").value == 1500.0
    (result,) = harness.node.set_parameters([Parameter("process_noise", value=[1e300] * 11)])
    assert not result.successful and "process_noise of vx" in result.reason
    assert not harness.node.set_parameters([Parameter("measurement_noise", value=[1e-300] * 6)])[
        0
    ].successful
    with pytest.raises(ParameterNotDeclaredException, match="no_such_parameter"):
        harness.node.set_parameters([Parameter("no_such_parameter", value=1.0)])


def test_reset_is_counted_once(harness) -> None:
    harness.send(20)
    resets = harness.node.pipeline.statistics.resets
    future = harness.driver.reset_client.call_async(Trigger.Request())
    assert harness.spin_until(future.done)
    harness.send(20)
    assert harness.node.pipeline.statistics.resets == resets + 1


def test_clean_input_counts_nothing_wrong(harness) -> None:
    # (the driver's stamps are not the node's wall clock, so inputs show as stale here;
    # the levels of clean runs are tested on the sample bags in test_faults_diagnostics)
    harness.send(300)
    diag = harness.diagnostics()
    assert harness.node.pipeline.statistics.status.level == "valid"
    for name in ("imu", "wheel_front_left", "steering"):
        values = diag[f"input {name}"]["values"]
        assert values["rejected"] == "0" and values["missed"] == "0", values
        assert float(values["rate_hz"]) == pytest.approx(1000.0, rel=0.01)
    assert diag["filter"]["values"]["validity"] == "valid"
