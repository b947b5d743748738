"""The standstill tests' run: a sample bag's lane change after 5 s of standstill, gyro biased.

A lane change of ``bags/dlc_80kmh.mcap`` (1 kHz, BMW) after ``STANDSTILL_STEPS`` steps
of standstill, the yaw rate ``BIAS`` off throughout (test_standstill_bias.py,
test_retune.py).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from vehicle_state_estimator.parameters import (
    Configuration,
    build_configuration,
    defaults,
    load_yaml,
)
from vehicle_state_estimator.replay.arrays import StepArrays, _stack, decode_bag
from vehicle_state_estimator.signals import VehicleSignals

ROOT = Path(__file__).resolve().parents[1]
BIAS = 0.005
"""Published yaw-rate bias, rad/s."""
STANDSTILL_STEPS = 5000
"""Steps (1 ms) of standstill before the lane change."""


def shipped_configuration() -> Configuration:
    """The shipped BMW configuration (``config/bmw_320i.yaml`` over the defaults)."""
    return build_configuration({**defaults(), **load_yaml(ROOT / "config/bmw_320i.yaml")})


def lane_change() -> StepArrays:
    """The sample lane change's step arrays under the shipped configuration."""
    return decode_bag(ROOT / "bags/dlc_80kmh.mcap", shipped_configuration())


def with_standstill(
    arrays: StepArrays, speed: float = 0.0, lateral: float = 0.0, turning: float = 0.0
) -> tuple[StepArrays, int]:
    """``arrays`` after a standstill, the yaw rate ``BIAS`` off; the index of the first drive.

    ``lateral``: each axle's sum Fy at "standstill" as a fraction of its load;
    ``turning``: the true yaw rate there, rad/s.
    """
    rng = np.random.default_rng(5)
    first = arrays.signals(0)
    loads = np.asarray(first.fz, dtype=float)
    front, rear = loads[0] + loads[1], loads[2] + loads[3]
    fy = 0.5 * lateral * np.array([front, front, rear, rear])  # each wheel half its axle's
    start = int(first.stamp_ns) - STANDSTILL_STEPS * 1_000_000
    signals = [
        VehicleSignals(
            stamp=(start + k * 1_000_000) * 1e-9,
            dt=1e-3,
            speed=speed,
            yaw_rate=turning + BIAS + float(rng.normal(0.0, math.sqrt(1e-3))),
            steer=np.zeros(4),
            fx=np.zeros(4),
            fy=fy + rng.normal(0.0, 30.0, 4),
            fz=loads,
            stamp_ns=start + k * 1_000_000,
        )  # fmt: skip
        for k in range(STANDSTILL_STEPS)
    ]
    for k in range(len(arrays)):
        s = arrays.signals(k)
        signals.append(replace(s, yaw_rate=s.yaw_rate + BIAS))
    reset_before = [False] * len(signals)
    out = _stack(signals, reset_before)
    out.max_speed, out.max_sideslip = arrays.max_speed, arrays.max_sideslip
    return out, STANDSTILL_STEPS
