"""The diagnostics window under sim time: ticks before the first /clock are not of its time."""

from __future__ import annotations

import pytest

from vehicle_state_estimator.diagnostics import DiagnosticsWindow
from vehicle_state_estimator.parameters import build_configuration, defaults
from vehicle_state_estimator.pipeline import EstimationPipeline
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
