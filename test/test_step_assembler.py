import math

import numpy as np
import pytest

from msg_adapters.samples import SpeedSample, SteeringSample, WheelForceSample, YawRateSample
from vehicle_state_estimator.step_assembler import (
    IMU,
    STEERING,
    TWIST,
    WHEEL_INPUTS,
    StampRejected,
    StepAssembler,
    TimingSettings,
)

INPUTS = (IMU, TWIST, STEERING, *WHEEL_INPUTS)
T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def samples_at(t: float, k: int = 0):
    """All seven inputs at stamp t, values that encode t so the test can check matching."""
    out = [
        (IMU, YawRateSample(t, 0.001 * k, 0.0)),
        (TWIST, SpeedSample(t, 20.0 + 0.001 * k)),
        (STEERING, SteeringSample(t, (0.01 * k, 0.01 * k, 0.0, 0.0))),
    ]
    out += [
        (name, WheelForceSample(t, i, 10.0 * i, 100.0 * k + i, 4000.0))
        for i, name in enumerate(WHEEL_INPUTS)
    ]
    return out


def run(order, timing=None):
    assembler = StepAssembler(timing or TimingSettings(), INPUTS)
    steps = []
    for name, sample in order:
        steps += assembler.add(name, sample)
    return steps + assembler.flush()


def test_one_step_per_trigger_with_dt_from_stamps():
    order = [item for k in range(5) for item in samples_at(T0 + MS * k, k)]
    steps = run(order)
    assert len(steps) == 5
    assert steps[0].signals.dt == pytest.approx(0.001)
    assert [s.signals.dt for s in steps[1:]] == [0.001] * 4
    for k, step in enumerate(steps):
        assert step.signals.yaw_rate == pytest.approx(0.001 * k)
        assert step.signals.fy[2] == pytest.approx(100.0 * k + 2)
        assert step.stale_inputs == ()
    assert steps[0].restarted and not any(s.restarted for s in steps[1:])


def test_arrival_order_within_a_stamp_does_not_change_the_steps():
    rng = np.random.default_rng(3)
    ordered = [samples_at(T0 + MS * k, k) for k in range(20)]
    shuffled = []
    for group in ordered:
        group = list(group)
        rng.shuffle(group)
        shuffled += group
    a = run([item for group in ordered for item in group])
    b = run(shuffled)
    assert len(a) == len(b) == 20
    for x, y in zip(a, b, strict=True):
        assert x.signals.stamp == y.signals.stamp
        assert np.array_equal(x.signals.fy, y.signals.fy)
        assert x.signals.speed == y.signals.speed


def test_silent_input_goes_stale_and_does_not_block():
    order = []
    for k in range(100):
        order += [
            item for item in samples_at(T0 + MS * k, k) if k < 10 or item[0] != WHEEL_INPUTS[1]
        ]
    steps = run(order, TimingSettings(sensor_timeout=0.02))
    assert len(steps) == 100
    # Fresh enough up to 20 ms after the last sample (k = 9), stale afterwards.
    assert math.isfinite(steps[29].signals.fy[1])
    assert math.isnan(steps[31].signals.fy[1])
    assert WHEEL_INPUTS[1] in steps[31].stale_inputs
    assert all(math.isfinite(v) for v in steps[31].signals.fy[[0, 2, 3]])


def test_backwards_stamp_is_rejected_and_big_jump_restarts():
    assembler = StepAssembler(TimingSettings(), INPUTS)
    for name, sample in samples_at(T0 + MS, 1):
        assembler.add(name, sample)
    with pytest.raises(StampRejected) as error:
        assembler.add(IMU, YawRateSample(T0 + MS // 2, 0.0, 0.0))
    assert error.value.reason == "stamp_not_increasing"
    steps = []
    for name, sample in samples_at(T0 - 100_000 * MS, 2):  # clock reset: bag looped
        steps += assembler.add(name, sample)
    assert len(steps) == 1 and steps[0].restarted and steps[0].signals.dt == pytest.approx(0.001)


def test_forward_gap_restarts_timing():
    order = samples_at(T0, 0) + samples_at(T0 + MS, 1) + samples_at(T0 + 2000 * MS, 2)
    steps = run(order)
    assert [s.restarted for s in steps] == [True, False, True]
    assert steps[2].signals.dt == pytest.approx(0.001)


def test_slower_input_uses_its_newest_sample_before_the_step():
    order = []
    for k in range(10):
        for name, sample in samples_at(T0 + MS * k, k):
            if name == STEERING and k % 5:
                continue  # steering at 200 Hz
            order.append((name, sample))
    steps = run(order, TimingSettings(sync_window=0.002))
    assert len(steps) == 10
    assert steps[3].signals.steer[0] == pytest.approx(0.0)
    assert steps[7].signals.steer[0] == pytest.approx(0.05)


def test_topics_far_out_of_step_are_waited_for_within_the_sync_window():
    """A player at maximum speed: the trigger runs 1000 samples ahead of the rest."""
    n = 1000
    groups = [samples_at(T0 + MS * k, k) for k in range(n)]
    order = [g[0] for g in groups] + [item for g in groups for item in g[1:]]
    steps = run(order, TimingSettings(sync_window=5.0))
    assert len(steps) == n
    assert all(s.stale_inputs == () for s in steps)
    assert [s.signals.fy[2] for s in steps] == [100.0 * k + 2 for k in range(n)]
