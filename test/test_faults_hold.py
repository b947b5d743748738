"""A missing steering or speed input: degraded estimates with a growing variance for at
most ``input_hold_time``, then nothing published until the input is back.

The sample bag with one input dropped for 0.5 s from 3.0 s, through the pipeline the
node uses. While the input is missing the filter runs on (steering, and the bicycle's
speed: the last value stands in; the four-wheel model's speed: its row is dropped),
each step's process noise scaled by its dt, so the published variances must grow; once
the input is older than ``input_hold_time`` no estimate is published.
"""

from __future__ import annotations

import numpy as np
import pytest
from fault_cases import BAG, STEERING, TWIST, bag_items, configuration, drop, run, stamp_ns

pytestmark = pytest.mark.skipif(not BAG.exists(), reason="sample bag not present")

START, END = 3.0, 3.5
"""The fault window, s of bag time."""

SIDESLIP_VARIANCE, VX_VARIANCE = 3, 4
"""Columns of ``Run.values``: after (Vx, Vy, r) the sideslip variance, then cov[0, 0]."""


@pytest.mark.parametrize(
    ("model", "name", "column"),
    [
        ("four_wheel", STEERING, SIDESLIP_VARIANCE),
        ("bicycle", STEERING, SIDESLIP_VARIANCE),
        ("four_wheel", TWIST, VX_VARIANCE),
        ("bicycle", TWIST, SIDESLIP_VARIANCE),
    ],
)
def test_missing_input_variance_grows_then_nothing_is_published(
    model: str, name: str, column: int
) -> None:
    config = configuration(model)
    hold = float(config.values["input_hold_time"])
    items = bag_items(config)
    t0 = min(stamp_ns(m) for _, m in items)
    last_good = max(
        stamp_ns(m) for n, m in items if n == name and stamp_ns(m) < t0 + round(START * 1e9)
    )
    faulty = run(config, drop(name)(items, t0, START, END))

    t = (faulty.stamps - t0) * 1e-9
    during = (faulty.stamps > last_good) & (t < END)
    held_until = (last_good - t0) * 1e-9 + hold
    # published while the last value stands in (or the row is dropped): the whole hold time
    assert t[during].max() == pytest.approx(held_until, abs=2e-3)
    assert during.sum() >= round(0.95 * hold / config.timing.nominal_sample_time)
    # ... and nothing after it until the input is back
    assert not np.any(during & (t > held_until + 1e-6))
    variance = faulty.values[during, column]
    assert np.all(np.isfinite(variance)) and np.all(variance > 0.0)
    assert variance[-1] > 1.05 * variance[0]  # grows over the hold, not frozen
