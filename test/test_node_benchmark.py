"""benchmark_node: a short, slow run (200 Hz, 0.5 s) checks that the figures are produced."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("rclpy")

from vehicle_state_estimator.ros import benchmark_node  # noqa: E402


def test_benchmark_smoke() -> None:
    report = benchmark_node.run("events", rate_hz=200.0, duration_s=0.5, warmup_s=0.2)
    assert report["sent"] == 7 * 140
    assert report["dropped"] == 0, report
    assert report["received_per_input"]["imu"] == 140
    assert report["outputs_received"] >= 130
    for key in ("p50", "p99", "max"):
        assert math.isfinite(report["latency_ms"][key]) and report["latency_ms"][key] > 0
    assert 0.0 < report["node_cpu_share"] < 2.0
