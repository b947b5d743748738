"""EstimationPipeline.ingest_many is ingest applied message by message."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from msg_factory import imu, joint_state, twist, wrench

from vehicle_state_estimator.parameters import build_configuration, load_yaml
from vehicle_state_estimator.pipeline import EstimationPipeline, InputStatistics, expected_inputs
from vehicle_state_estimator.replay.bag_source import read_contents
from vehicle_state_estimator.replay.run import INPUT_TYPES
from vehicle_state_estimator.replay.truth import TRUTH_TOPICS
from vehicle_state_estimator.step_assembler import IMU, STEERING, TWIST, WHEEL_INPUTS

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "dlc_80kmh.mcap"
CONFIG = ROOT / "config" / "bmw_320i.yaml"


def _bag_inputs(config, limit: int) -> list[tuple[str, object]]:
    topic_to_input = {config.topics[name]: name for name in expected_inputs(config)}
    required = {topic: INPUT_TYPES[name] for topic, name in topic_to_input.items()}
    contents = read_contents(BAG, required, TRUTH_TOPICS)
    return [(topic_to_input[topic], message) for topic, message in contents.messages[:limit]]


def _with_bad_messages(items: list[tuple[str, object]]) -> list[tuple[str, object]]:
    """Interleave every kind of refusal: duplicates, bad values, bad stamps, malformed."""
    out = list(items)
    t = 1_700_000_000.0105
    bad = [
        (IMU, imu(t, math.nan)),
        (TWIST, twist(t, 1e4)),
        (WHEEL_INPUTS[0], wrench(t, 0.0, 0.0, -5.0)),
        (STEERING, joint_state(t, [0.1], ["unknown_joint"])),
        (IMU, imu(-1.0, 0.0)),
        (WHEEL_INPUTS[2], object()),
    ]
    for k, item in enumerate(bad):
        position = 300 + 97 * k
        out.insert(position, item)
        out.insert(position + 50, out[position - 20])  # a repeated (not increasing) stamp
    return out


def _summary(pipeline: EstimationPipeline) -> dict:
    stats = pipeline.statistics
    return {
        "steps": stats.steps,
        "held": dict(stats.held),
        "resets": stats.resets,
        "last_stamp": stats.last_stamp,
        "inputs": {
            name: (
                s.received,
                s.accepted,
                dict(s.rejected),
                s.stale_steps,
                s.last_stamp_ns,
                s.first_stamp_ns,
                repr(s.last_stamp),
                repr(s.first_stamp),
            )
            for name, s in stats.inputs.items()
        },
    }


@pytest.mark.skipif(not BAG.exists(), reason="sample bag not present")
def test_ingest_many_equals_ingest_message_by_message():
    config = build_configuration(load_yaml(CONFIG))
    items = _with_bad_messages(_bag_inputs(config, 3000))
    refusals_one: list[tuple[str, str, str]] = []
    refusals_many: list[tuple[str, str, str]] = []
    one = EstimationPipeline(config, on_reject=lambda *r: refusals_one.append(r))
    many = EstimationPipeline(config, on_reject=lambda *r: refusals_many.append(r))

    expected = [estimate for name, message in items for estimate in one.ingest(name, message)]
    got = many.ingest_many(items[:1234]) + many.ingest_many(iter(items[1234:]))

    assert len(got) == len(expected) > 0
    for a, b in zip(got, expected, strict=True):
        assert a.stamp_ns == b.stamp_ns
        assert a.stamp == b.stamp
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.covariance, b.covariance)
        assert a.health == b.health
    assert refusals_many == refusals_one
    assert {reason for _, reason, _ in refusals_one} >= {
        "non_finite",
        "out_of_range",
        "missing_joint",
        "bad_stamp",
        "malformed",
        "stamp_not_increasing",
    }
    assert _summary(many) == _summary(one)
    flushed_one, flushed_many = one.flush(), many.flush()
    assert [e.stamp_ns for e in flushed_many] == [e.stamp_ns for e in flushed_one]


def test_ingest_many_of_nothing_releases_nothing():
    pipeline = EstimationPipeline(build_configuration(load_yaml(CONFIG)))
    assert pipeline.ingest_many([]) == []
    assert pipeline.statistics.inputs[IMU].received == 0


def test_input_statistics_stamps_in_seconds_derive_from_nanoseconds():
    stats = InputStatistics()
    assert math.isnan(stats.last_stamp) and math.isnan(stats.first_stamp)
    assert math.isnan(stats.rate_hz())
    stats.first_stamp_ns = 1_700_000_000_000_000_000
    stats.last_stamp_ns = 1_700_000_001_000_000_000
    stats.accepted = 1001
    assert stats.first_stamp == 1_700_000_000_000_000_000 * 1e-9
    assert stats.last_stamp == 1_700_000_001_000_000_000 * 1e-9
    assert stats.rate_hz() == pytest.approx(1000.0)
    stats.last_stamp = 2.5
    assert stats.last_stamp_ns == 2_500_000_000
    stats.first_stamp = math.nan
    assert stats.first_stamp_ns is None
