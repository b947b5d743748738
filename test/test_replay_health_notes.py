"""vse-replay says what it refused and why: stamps, clocks, units and topics of a real log.

Each bag is the first 2 s of a sample bag with one thing wrong, as logs arrive from a
car; the notes name the input, the reason, the first refused message and what to
check, and a bag that gives no estimate at all fails.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bag_edits import rewrite, shift_stamp

from vehicle_state_estimator.replay.cli import EXIT_ERROR, main
from vehicle_state_estimator.replay.health_notes import (
    clock_notes,
    health_note,
    no_estimate_error,
    refused_notes,
    step_notes,
)

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags/dlc_80kmh.mcap"
PARAMS = ROOT / "config/bmw_320i.yaml"
INPUTS = (
    "/imu/data",
    "/vehicle/twist",
    "/steering/joint_states",
    *(f"/wheel_forces/{w}" for w in ("front_left", "front_right", "rear_left", "rear_right")),
)
SECONDS = 2.0


def _replay(bag: Path, tmp_path: Path, capsys: Any, *extra: str) -> tuple[int, str, dict]:
    report = tmp_path / "report.json"
    code = main([str(bag), "--params", str(PARAMS), "--report", str(report), *extra])
    document = json.loads(report.read_text())
    return code, capsys.readouterr().err, document


def _keep(topic: str, t: float, message: Any) -> tuple[int, Any]:
    return 0, message


def test_a_clean_bag_gets_no_note(tmp_path, capsys):
    bag = tmp_path / "clean.mcap"
    rewrite(BAG, bag, SECONDS, _keep)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert code == 0
    assert "refused" not in err and "steps invalid" not in err and "clock" not in err
    assert "another rate" not in err
    entry = document["bags"][0]
    assert entry["received"]["imu"] == entry["steps"] > 1500
    offsets = entry["stamp_minus_log_time_s"]
    assert set(offsets) == {"imu", "twist", "steering"} | {
        f"wheel_{w}" for w in ("front_left", "front_right", "rear_left", "rear_right")
    }
    assert max(abs(v) for v in offsets.values()) < 0.01  # the simulator logs at the stamp


def test_zero_header_stamps_give_no_estimate_and_fail(tmp_path, capsys):
    def zero(topic: str, t: float, message: Any) -> tuple[int, Any]:
        if topic in INPUTS:
            message.header.stamp.sec, message.header.stamp.nanosec = 0, 0
        return 0, message

    bag = tmp_path / "zero_stamps.mcap"
    rewrite(BAG, bag, SECONDS, zero)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert code == EXIT_ERROR
    assert "no estimate" in err and "bad_stamp" in err
    assert "header stamp 0 ns is not a positive time" in err
    assert "the recorder must fill it" in err
    assert document["bags"][0]["valid_steps"] == 0  # still reported


def test_an_input_on_another_clock_is_named(tmp_path, capsys):
    def imu_ahead(topic: str, t: float, message: Any) -> tuple[int, Any]:
        if topic == "/imu/data":
            shift_stamp(message, 2_000_000_000)
        return 0, message

    bag = tmp_path / "imu_ahead.mcap"
    rewrite(BAG, bag, SECONDS, imu_ahead)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert document["bags"][0]["stamp_minus_log_time_s"]["imu"] == pytest.approx(2.0, abs=0.01)
    assert "another clock" in err and "imu +2.000 s" in err
    assert code == EXIT_ERROR and "no estimate" in err  # no step pairs the inputs


def test_steering_in_degrees_is_said_with_what_to_check(tmp_path, capsys):
    def degrees(topic: str, t: float, message: Any) -> tuple[int, Any]:
        if topic == "/steering/joint_states":
            message.position = np.degrees(np.asarray(message.position, dtype=float))
        return 0, message

    bag = tmp_path / "steer_degrees.mcap"
    rewrite(BAG, bag, SECONDS, degrees)
    code, err, _ = _replay(bag, tmp_path, capsys)
    note = next(line for line in err.splitlines() if "messages refused" in line)
    assert "steering" in note and "out_of_range" in note
    assert "road-wheel angles in rad (degrees?" in note
    assert "steps invalid (not published): steering missing" in note


def test_topics_under_a_namespace_get_the_set_options_that_read_them(tmp_path, capsys):
    bag = tmp_path / "car1.mcap"
    rewrite(BAG, bag, SECONDS, _keep, rename=lambda t: "/car1" + t if t in INPUTS else t)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert code == EXIT_ERROR and document["failed"]
    sets = [
        "--set",
        "topics.imu=/car1/imu/data",
        "--set",
        "topics.twist=/car1/vehicle/twist",
        "--set",
        "topics.steering=/car1/steering/joint_states",
    ]
    for wheel in ("front_left", "front_right", "rear_left", "rear_right"):
        sets += ["--set", f"topics.wheel_forces.{wheel}=/car1/wheel_forces/{wheel}"]
    assert " ".join(sets) + " would read them" in err
    code, err, document = _replay(bag, tmp_path, capsys, *sets)
    assert code == 0 and document["bags"][0]["valid_steps"] > 1500


def test_a_wheel_not_recorded_is_replayed_without_it_and_said(tmp_path, capsys):
    def no_front_left(topic: str, t: float, message: Any) -> tuple[int, Any] | None:
        return None if topic == "/wheel_forces/front_left" else (0, message)

    bag = tmp_path / "no_front_left.mcap"
    rewrite(BAG, bag, SECONDS, no_front_left)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert code == 0
    assert "wheel_front_left: no message at all" in err
    entry = document["bags"][0]
    assert entry["degraded_steps"] == entry["steps"] > 1500
    assert entry["sideslip_rms_deg"] < 0.2  # three wheels still tell the sideslip


def test_every_wheel_missing_stays_an_error_naming_the_parameters(tmp_path, capsys):
    def no_wheels(topic: str, t: float, message: Any) -> tuple[int, Any] | None:
        return None if topic.startswith("/wheel_forces/") else (0, message)

    bag = tmp_path / "no_wheels.mcap"
    rewrite(BAG, bag, SECONDS, no_wheels)
    code, err, _ = _replay(bag, tmp_path, capsys)
    assert code == EXIT_ERROR
    assert "topic /wheel_forces/front_left (geometry_msgs/msg/WrenchStamped) is not in" in err
    assert "no other geometry_msgs/msg/WrenchStamped topic" in err
    assert "topics.wheel_forces.front_left, topics.wheel_forces.front_right" in err


def test_inputs_in_bursts_get_the_timing_parameters(tmp_path, capsys):
    """The speed and steering of a CAN gateway that sends every 20 ms in one burst."""

    def bursts(topic: str, t: float, message: Any) -> tuple[int, Any]:
        if topic in ("/vehicle/twist", "/steering/joint_states"):
            late = 0.02 - (t % 0.02)  # logged (and so read) at the end of its 20 ms
            return round(late * 1e9), message
        return 0, message

    bag = tmp_path / "bursts.mcap"
    rewrite(BAG, bag, SECONDS, bursts)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert code == 0 and document["bags"][0]["degraded_steps"] > 0.2 * document["bags"][0]["steps"]
    (note,) = [line for line in err.splitlines() if "steps degraded" in line]
    assert "twist, steering: messages arrive, but not by the steps' stamps" in note
    assert "sync_window waits longer" in note
    code, err, document = _replay(bag, tmp_path, capsys, "--set", "sync_window=0.05")
    assert code == 0 and "steps degraded" not in err
    assert document["bags"][0]["degraded_steps"] == 0


def test_notes_group_inputs_refused_alike_and_keep_below_one_percent_quiet():
    report: dict[str, Any] = {
        "bag": "b.mcap",
        "steps": 1000,
        "valid_steps": 900,
        "degraded_steps": 5,
        "invalid_steps": 95,
        "invalid": {"steering missing": 95},
        "degraded": {"innovation gate refused fy_rear_left": 5},
        "received": {"imu": 1000, "twist": 1000, "steering": 1000, "wheel_front_left": 0},
        "rejected": {
            "imu": {"too_close": 300, "stamp_not_increasing": 20},
            "twist": {"too_close": 200},
            "steering": {"too_close": 5},
        },
        "first_rejection": {"imu": {"too_close": "imu stamp 0.1 ms after the previous"}},
    }
    refused = refused_notes(report)
    assert refused[0] == "wheel_front_left: no message at all"
    assert refused[1].startswith(
        "messages refused, mostly as too_close: imu 320/1000 (32 %), twist 200/1000 (20 %) "
        "(first: imu stamp 0.1 ms after the previous)"
    )
    assert "steering" not in refused[1]  # 0.5 % refused: not said
    (steps,) = step_notes(report)
    assert steps.startswith("95/1000 (10 %) steps invalid (not published): steering missing (95)")
    assert "(steering: messages arrive, but not by the steps' stamps" in steps
    assert health_note(report).startswith("b.mcap: wheel_front_left: no message at all; ")
    assert no_estimate_error(report) == ""
    assert clock_notes({"stamp_minus_log_time_s": {"imu": 0.001, "twist": 0.3}}) == []
    assert no_estimate_error({**report, "valid_steps": 0, "degraded_steps": 0}).startswith(
        "b.mcap: no estimate: 1000 filter steps, none published (wheel_front_left"
    )


def test_a_recording_cut_off_names_what_recovers_it(tmp_path, capsys):
    cut = tmp_path / "cut_off.mcap"
    data = BAG.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert main([str(cut), "--params", str(PARAMS), "--quiet"]) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "cannot be read as a rosbag2 bag" in err
    assert "the file ends early or is damaged" in err and "mcap recover" in err


def test_truth_on_another_clock_is_said_and_the_report_is_strict_json(tmp_path, capsys):
    """Inputs stamped 30 s later than their truth: nothing scores; unknown is null, not NaN.

    NaN is not JSON (JavaScript's JSON.parse and most parsers refuse it).
    """

    def later(topic: str, t: float, message: Any) -> tuple[int, Any]:
        if topic in INPUTS:
            shift_stamp(message, 30_000_000_000)
        return 0, message

    bag = tmp_path / "inputs_later.mcap"
    rewrite(BAG, bag, SECONDS, later)
    code, err, _ = _replay(bag, tmp_path, capsys)
    assert code == 0
    assert "its ground truth and the estimates do not overlap in time" in err
    text = (tmp_path / "report.json").read_text()
    json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in REPORT.json"))
    entry = json.loads(text)["bags"][0]
    assert entry["sideslip_samples"] == 0 and entry["sideslip_rms_deg"] is None
    # what the filter said is reported all the same
    assert entry["sideslip_estimate_max_abs_deg"] >= entry["sideslip_estimate_rms_deg"] > 0.0


def test_inputs_in_another_frame_are_said(tmp_path, capsys):
    def frames(topic: str, t: float, message: Any) -> tuple[int, Any]:
        if topic == "/imu/data":
            message.header.frame_id = "imu_link"
        elif topic.startswith("/wheel_forces/"):
            message.header.frame_id = "chassis"
        return 0, message

    bag = tmp_path / "frames.mcap"
    rewrite(BAG, bag, SECONDS, frames)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert code == 0
    assert document["bags"][0]["first_frame_id"]["imu"] == "imu_link"
    (note,) = [line for line in err.splitlines() if "header.frame_id" in line]
    assert "imu 'imu_link' (expected 'base_link', frames.imu)" in note
    assert "wheel_rear_right 'chassis' (expected 'rear_right_wheel'" in note
    assert "twist" not in note
    code, err, _ = _replay(bag, tmp_path, capsys, "--set", "frames.imu=imu_link")
    assert "frames.imu" not in err


def test_an_input_slower_than_its_expected_rate_is_said_with_its_parameter(tmp_path, capsys):
    """Steering logged at 100 Hz under the 1 kHz default of expected_rate.steering."""

    def thinned(topic: str, t: float, message: Any) -> tuple[int, Any] | None:
        if topic == "/steering/joint_states" and round(t * 1000) % 10:
            return None
        return 0, message

    bag = tmp_path / "slow_steering.mcap"
    rewrite(BAG, bag, SECONDS, thinned)
    code, err, document = _replay(bag, tmp_path, capsys)
    assert code == 0
    (note,) = [line for line in err.splitlines() if "another rate" in line]
    assert "steering at 100 Hz (expected_rate.steering 1000 Hz)" in note
    assert "imu" not in note and "wheel" not in note
    code, err, _ = _replay(bag, tmp_path, capsys, "--set", "expected_rate.steering=100")
    assert code == 0 and "another rate" not in err
