"""Wheel forces slower than the 1 kHz trigger: each sample is measured once.

The BMW's 1 kHz steady circle at 95 km/h with every wheel-force message but each
tenth dropped (forces at 100 Hz, as many load-sensing bearings log), both shipped
configs. When a 100 Hz sample stood in for every step within its freshness window,
one sample counted as several measurements and the filter trusted the forces far
more than their R: 0.264 deg four-wheel, 0.189 deg bicycle RMS against the bag's
ground-truth sideslip. Measured once per sample: 0.037 / 0.051 deg (the full-rate
run: 0.081 / 0.074 deg).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fault_cases import bag_items, configuration, run, stamp_ns

from vehicle_state_estimator.replay.bag_source import read_contents
from vehicle_state_estimator.replay.metrics import aligned
from vehicle_state_estimator.replay.truth import FLOAT64, SIDESLIP_TOPIC
from vehicle_state_estimator.step_assembler import WHEEL_INPUTS

CIRCLE = Path(__file__).resolve().parents[1] / "bags" / "circle_r100_95kmh.mcap"
LIMIT_DEG = 0.08
"""Twice the four-wheel figure measured once per sample, a third of the old one."""


def _sideslip_rms_deg(stamps_ns: np.ndarray, sideslip: np.ndarray) -> float:
    truth = read_contents(CIRCLE, {}, {SIDESLIP_TOPIC: FLOAT64})
    t_truth = truth.log_times[SIDESLIP_TOPIC] * 1e-9
    beta_truth = truth.values[SIDESLIP_TOPIC][:, 0]
    beta_hat = aligned(stamps_ns * 1e-9, sideslip, t_truth)
    ok = np.isfinite(beta_hat)
    assert ok.sum() > 0.9 * t_truth.size  # estimates over the whole run
    return math.degrees(float(np.sqrt(np.mean((beta_hat[ok] - beta_truth[ok]) ** 2))))


@pytest.mark.parametrize("model", ["four_wheel", "bicycle"])
def test_forces_at_100_hz_under_a_1_khz_trigger_count_once(model: str) -> None:
    config = configuration(model)
    items = bag_items(config, CIRCLE)
    wheels = set(WHEEL_INPUTS)
    thinned = [
        (name, message)
        for name, message in items
        if name not in wheels or (stamp_ns(message) // 1_000_000) % 10 == 0
    ]
    kept = sum(name in wheels for name, _ in thinned)
    assert 0.09 < kept / sum(name in wheels for name, _ in items) < 0.11
    full = run(config, items)
    slow = run(config, thinned)
    full_rms = _sideslip_rms_deg(full.stamps, full.sideslip)
    slow_rms = _sideslip_rms_deg(slow.stamps, slow.sideslip)
    # the 1 kHz trigger still steps; only the steps after the last force sample wait
    # for the next one, which the bag no longer has (fault_cases.run does not flush)
    assert full.stamps.size - 10 < slow.stamps.size <= full.stamps.size
    print(f"{model}: thinned {slow_rms:.3f} deg, full rate {full_rms:.3f} deg")
    assert slow_rms <= LIMIT_DEG, (slow_rms, full_rms)
    assert slow_rms <= 1.5 * full_rms, (slow_rms, full_rms)
