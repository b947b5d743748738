"""The diagnostics window under sim time: ticks before the first /clock are not of its time."""

from __future__ import annotations

import pytest

from vehicle_state_estimator.diagnostics import DiagnosticsWindow
from vehicle_state_estimator.parameters import build_configuration, defaults
from vehicle_state_estimator.pipeline import EstimationPipeline
from vehicle_state_estimator.pipeline_statistics import VALID_STATUS
from vehicle_state_estimator.robustness import robustness_settings


def _spans(statuses: list) -> list[float]:
    return [float(dict(s[4])["window_s"]) for s in statuses if "window_s" in dict(s[4])]


def test_a_tick_at_time_zero_does_not_open_a_window_of_decades() -> None:
    """A node with use_sim_time ticks at 0 until /clock arrives, then at the bag's epoch."""
    config = build_configuration(defaults())
    pipeline = EstimationPipeline(config)
    inputs = pipeline.inputs()
    args = (inputs, {name: name for name in inputs}, 0.05, robustness_settings(config))
    window = DiagnosticsWindow()
    window.statuses(pipeline.statistics, 0.0, *args, "vse", "vse")
    epoch = 1.7e9
    first = _spans(window.statuses(pipeline.statistics, epoch, *args, "vse", "vse"))
    assert first and max(first) == 0.0  # was 1.7e9 s ("... in 1700000001.8 s")
    later = _spans(window.statuses(pipeline.statistics, epoch + 1.0, *args, "vse", "vse"))
    assert later == pytest.approx([1.0] * len(later))


def test_a_player_restart_gives_one_clock_warning_then_the_true_rates() -> None:
    """The sample lane change fed twice (vse-play run again: the clock and the stamps go
    back 7 s), ticks every second of message time and at the first message after the
    restart. That tick says the clock went back; later ones are OK at 1 kHz / 100 Hz, or
    name the messages refused while the jump waited for its confirmation (before: "rate
    7999.0 Hz outside [900.0, 1100.0] Hz" for 5 s, the count since the first run's first
    stamp over the stamps since the restart)."""
    from fault_cases import bag_items, configuration, stamp_ns

    config = configuration("four_wheel")
    items = bag_items(config)
    pipeline = EstimationPipeline(config, recent_log_checks=True)
    window = DiagnosticsWindow(pipeline.robustness.rate_window)
    robust = pipeline.robustness
    ticks: list[tuple[int, list]] = []
    last = None
    for run in (0, 1):
        for name, message in items:
            pipeline.ingest(name, message)
            now = stamp_ns(message) * 1e-9
            last = now if last is None else last
            if now >= last + 1.0 or now < last - 0.5:
                last = now
                statuses = window.statuses(
                    pipeline.statistics, now, pipeline.inputs(), config.topics,
                    config.timing.sensor_timeout, robust, "vse", "hw",
                )  # fmt: skip
                ticks.append((run, [s for s in statuses if ": input " in s[1]]))
    after = [inputs for run, inputs in ticks if run == 1]
    assert len(after) == 7 and pipeline.statistics.time_jumps == 1
    assert all("clock went back: last message stamped" in s[2] for s in after[0]), after[0]
    for inputs in after[1:]:
        for s in inputs:
            assert s[2] == "ok" or s[2].endswith(" s (time_jump_pending)"), s
        for s in inputs:
            name = s[1].split("input ")[1]
            expected = robust.expected_rates[name]
            assert abs(float(s[4]["rate_hz"]) - expected) <= 0.02 * expected, s


def test_messages_before_the_first_clock_say_so() -> None:
    """use_sim_time: messages arrive before /clock, whose time then reads 0 (not "clock
    went back: last message stamped 1700000000.185 s ahead")."""
    from fault_cases import bag_items, configuration

    config = configuration("four_wheel")
    pipeline = EstimationPipeline(config)
    for name, message in bag_items(config)[:200]:
        pipeline.ingest(name, message)
    statuses = DiagnosticsWindow().statuses(
        pipeline.statistics, 0.0, pipeline.inputs(), config.topics,
        config.timing.sensor_timeout, pipeline.robustness, "vse", "hw",
    )  # fmt: skip
    received = [s for s in statuses if ": input " in s[1] and s[4]["received"] != "0"]
    assert received and all(s[2] == "no clock yet (use_sim_time: waiting for /clock)"
                            for s in received)  # fmt: skip


def test_two_reports_at_one_clock_reading_do_not_say_in_0_s() -> None:
    """Under sim time the player's /clock can stand still while the node works through
    queued messages: the filter line read '265 invalid, 74 degraded step(s) in 0.0 s'."""
    config = build_configuration(defaults())
    pipeline = EstimationPipeline(config)
    inputs = pipeline.inputs()
    args = (inputs, {name: name for name in inputs}, 0.05, robustness_settings(config))
    window = DiagnosticsWindow()
    stats = pipeline.statistics
    window.statuses(stats, 100.0, *args, "vse", "vse")
    stats.steps, stats.valid_steps, stats.invalid_steps = 10, 7, 3
    stats.status = VALID_STATUS
    statuses = window.statuses(stats, 100.0, *args, "vse", "vse")
    (message,) = [s[2] for s in statuses if s[1] == "vse: filter"]
    assert message == "3 invalid, 0 degraded step(s) since the previous report"


def test_an_input_slower_than_expected_rate_is_said_as_a_rate_not_as_losses() -> None:
    """The sample lane change thinned to 100 Hz under the shipped 1 kHz expected_rate: every
    message arrives, so the status names the rate and its parameter (before: "891
    message(s) missing or lost in 1.0 s", a transport problem to look for)."""
    from fault_cases import bag_items, configuration, stamp_ns

    config = configuration("four_wheel")
    items = [(n, m) for n, m in bag_items(config) if (stamp_ns(m) // 1_000_000) % 10 == 0]
    pipeline = EstimationPipeline(config)
    window = DiagnosticsWindow(pipeline.robustness.rate_window)
    last, statuses = None, []
    for name, message in items:
        pipeline.ingest(name, message)
        now = stamp_ns(message) * 1e-9
        last = now if last is None else last
        if now >= last + 1.0:
            last = now
            statuses = window.statuses(
                pipeline.statistics, now, pipeline.inputs(), config.topics,
                config.timing.sensor_timeout, pipeline.robustness, "vse", "hw",
            )  # fmt: skip
    inputs = {s[1].split("input ")[1]: s[2] for s in statuses if ": input " in s[1]}
    assert inputs["imu"].startswith("rate 100.0 Hz outside [900.0, 1100.0] Hz")
    assert "(expected_rate.imu 1000 Hz: set it if the input runs at this rate)" in inputs["imu"]
    assert "(expected_rate.wheels 1000 Hz" in inputs["wheel_front_left"]
    assert not any(m.startswith(tuple("0123456789")) for m in inputs.values())
