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
    StreamSettings,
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


def _feed(assembler, order, now_ns=0):
    steps, refused = [], []
    for name, sample in order:
        try:
            steps += assembler.add(name, sample, now_ns)
        except StampRejected as error:
            refused.append((name, error.reason))
    return steps, refused


def test_backwards_stamp_is_rejected_and_a_confirmed_big_jump_restarts():
    assembler = StepAssembler(TimingSettings(), INPUTS)
    for name, sample in samples_at(T0 + MS, 1):
        assembler.add(name, sample)
    with pytest.raises(StampRejected) as error:
        assembler.add(IMU, YawRateSample(T0 + MS // 2, 0.0, 0.0))
    assert error.value.reason == "stamp_not_increasing"
    # Clock reset (bag looped): the first two out-of-line stamps are refused, the third
    # confirms the jump; the next trigger then starts timing anew.
    steps, refused = _feed(
        assembler, samples_at(T0 - 100_000 * MS, 2) + samples_at(T0 - 99_999 * MS, 3)
    )
    assert refused == [(IMU, "time_jump_pending"), (TWIST, "time_jump_pending")]
    assert assembler.events and assembler.events[0][0] == "time_jump"
    assert len(steps) == 1 and steps[0].restarted and steps[0].signals.dt == pytest.approx(0.001)
    assert steps[0].signals.stamp_ns == T0 - 99_999 * MS


@pytest.mark.parametrize("offset_ms", [400, 3_600_000, -3_600_000])
def test_a_lone_wild_stamp_is_refused_and_blocks_nothing(offset_ms):
    assembler = StepAssembler(TimingSettings(), INPUTS)
    order = []
    for k in range(20):
        order += samples_at(T0 + MS * k, k)
        if k == 5:
            order.append((IMU, YawRateSample(T0 + MS * (k + offset_ms), 9.0, 0.0)))
    steps, refused = _feed(assembler, order)
    assert len(refused) == 1 and refused[0][0] == IMU
    assert refused[0][1] in ("stamp_ahead", "time_jump_pending")
    assert not assembler.events
    assert [s.signals.stamp_ns for s in steps] == [T0 + MS * k for k in range(20)]
    assert all(s.signals.yaw_rate != 9.0 for s in steps)
    assert not any(s.restarted for s in steps[1:])


def test_stamp_ahead_of_the_clock_is_refused():
    assembler = StepAssembler(TimingSettings(), INPUTS)
    _, refused = _feed(assembler, samples_at(T0, 0), now_ns=T0 - 200 * MS)
    assert {reason for _, reason in refused} == {"stamp_ahead"} and len(refused) == 7
    steps, refused = _feed(assembler, samples_at(T0, 0) + samples_at(T0 + MS, 1), now_ns=T0)
    assert not refused and len(steps) == 2


def test_samples_closer_than_a_fraction_of_the_period_are_refused():
    streams = StreamSettings(nominal_periods=((IMU, 0.001),), min_interval_fraction=0.5)
    assembler = StepAssembler(TimingSettings(), INPUTS, streams)
    order = []
    for k in range(10):
        order += samples_at(T0 + MS * k, k)
        if k == 4:  # a burst of 20 IMU samples 40 ns apart
            order += [(IMU, YawRateSample(T0 + MS * k + 40 * (i + 1), 0.5, 0.0)) for i in range(20)]
    steps, refused = _feed(assembler, order)
    assert refused == [(IMU, "too_close")] * 20
    assert [s.signals.dt for s in steps] == pytest.approx([0.001] * 10)


def test_a_refused_message_makes_its_input_stale_at_once():
    assembler = StepAssembler(TimingSettings(sensor_timeout=0.05), INPUTS)
    steps = []
    for k in range(10):
        for name, sample in samples_at(T0 + MS * k, k):
            if name == WHEEL_INPUTS[0] and 3 <= k < 6:
                assembler.mark_refused(name, sample.stamp_ns)
            else:
                steps += assembler.add(name, sample)
    steps += assembler.flush()
    assert len(steps) == 10
    for k in (3, 4, 5):
        assert WHEEL_INPUTS[0] in steps[k].stale_inputs and math.isnan(steps[k].signals.fy[0])
        assert steps[k].signals.fx[0] == pytest.approx(0.0)  # Fx of wheel 0 held (10 * 0)
        assert WHEEL_INPUTS[0] in steps[k].substituted
    assert WHEEL_INPUTS[0] not in steps[6].stale_inputs and steps[6].signals.fy[0] == 600.0


def test_steering_is_held_for_at_most_max_step_dt():
    streams = StreamSettings(hold_inputs=(STEERING,))
    timing = TimingSettings(sensor_timeout=0.002, max_step_dt=0.01)
    assembler = StepAssembler(timing, INPUTS, streams)
    order = []
    for k in range(30):
        order += [item for item in samples_at(T0 + MS * k, k) if k < 5 or item[0] != STEERING]
    steps, _ = _feed(assembler, order)
    steps += assembler.flush()
    held = [k for k, s in enumerate(steps) if STEERING in s.substituted]
    assert held == list(range(7, 15))  # stale after 2 ms, held until 10 ms after k = 4
    assert steps[10].signals.steer[0] == pytest.approx(0.04)
    assert all(math.isnan(s.signals.steer[0]) for s in steps[15:])


def test_forward_gap_restarts_timing():
    order = samples_at(T0, 0) + samples_at(T0 + MS, 1)
    order += samples_at(T0 + 2000 * MS, 2) + samples_at(T0 + 2001 * MS, 3)
    steps, refused = _feed(StepAssembler(TimingSettings(), INPUTS), order)
    # Without a clock, a gap of every input is a time jump to confirm (two stamps refused).
    assert refused == [(IMU, "time_jump_pending"), (TWIST, "time_jump_pending")]
    assert [s.restarted for s in steps] == [True, False, True]
    assert steps[2].signals.dt == pytest.approx(0.001)


def test_forward_gap_within_the_clock_loses_nothing():
    order = samples_at(T0, 0) + samples_at(T0 + MS, 1) + samples_at(T0 + 2000 * MS, 2)
    steps, refused = _feed(StepAssembler(TimingSettings(), INPUTS), order, now_ns=T0 + 2000 * MS)
    assert not refused
    assert [s.restarted for s in steps] == [True, False, True]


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


def test_delayed_wheel_forces_are_paired_with_the_inputs_of_their_own_time():
    """wheel_force_delay 7 ms: the forces stamped t + 7 ms belong to the step at t, which
    waits for them in stamp order (sync window 5 ms < 7 ms) and is released 7 ms later."""
    delay = 7
    assembler = StepAssembler(TimingSettings(wheel_force_delay=delay * 1e-3), INPUTS)
    released_after: dict[int, int] = {}
    steps = []
    for k in range(40):  # every input stamped as it is published, forces describing k - 7
        for name, sample in samples_at(T0 + MS * k, k):
            if name in WHEEL_INPUTS:
                j = k - delay  # the tyres of step j
                if j < 0:
                    continue
                sample = WheelForceSample(T0 + MS * k, sample.wheel, sample.fx, 100.0 * j, 4000.0)
            new = assembler.add(name, sample)
            for step in new:
                released_after[round((step.signals.stamp_ns - T0) / MS)] = k
            steps += new
    assert len(steps) == 40 - delay
    for k in range(5, 40 - delay):
        step = steps[k]
        assert step.stale_inputs == ()
        assert step.signals.yaw_rate == pytest.approx(0.001 * k)
        assert step.signals.fy[2] == pytest.approx(100.0 * k)  # the tyres of its own time
        assert released_after[k] == k + delay


def test_without_a_delay_the_same_stream_pairs_the_newest_forces():
    """The control of the test above: delay 0 pairs step k with the forces of k - 7."""
    assembler = StepAssembler(TimingSettings(), INPUTS)
    steps = []
    for k in range(40):
        for name, sample in samples_at(T0 + MS * k, k):
            if name in WHEEL_INPUTS:
                sample = WheelForceSample(T0 + MS * k, sample.wheel, sample.fx, 100.0 * (k - 7), 1)
            steps += assembler.add(name, sample)
    assert steps[20].signals.fy[2] == pytest.approx(100.0 * 13)


def test_a_refused_delayed_force_is_refused_at_its_own_time():
    assembler = StepAssembler(TimingSettings(wheel_force_delay=0.003), INPUTS)
    steps = []
    for k in range(20):
        for name, sample in samples_at(T0 + MS * k, k):
            if name == WHEEL_INPUTS[0] and k == 10:
                assembler.mark_refused(name, sample.stamp_ns)  # describes step 7
            else:
                steps += assembler.add(name, sample)
    steps += assembler.flush()
    stale = [
        round((s.signals.stamp_ns - T0) / MS) for s in steps if WHEEL_INPUTS[0] in s.stale_inputs
    ]
    assert stale == [7]


@pytest.mark.parametrize("delay", [-0.001, math.nan, math.inf])
def test_a_bad_wheel_force_delay_is_refused(delay):
    with pytest.raises(ValueError, match="wheel_force_delay"):
        TimingSettings(wheel_force_delay=delay)


def _frozen_run(frozen_time: float, frozen_from: int = 10, frozen_to: int = 30):
    """40 steps; the front-left wheel repeats step 10's values over steps [10, 30) and
    the IMU repeats (0.02 rad/s, no ay) over the same steps; steering and speed are
    constant throughout (legitimately: they are not checked)."""
    streams = StreamSettings(frozen_time=frozen_time)
    assembler = StepAssembler(TimingSettings(sensor_timeout=0.05), INPUTS, streams)
    order = []
    for k in range(40):
        t = T0 + MS * k
        for name, sample in samples_at(t, k):
            held = frozen_from <= k < frozen_to
            if name == WHEEL_INPUTS[0] and held:
                sample = WheelForceSample(t, 0, 0.0, 100.0 * frozen_from, 4000.0)
            elif name == IMU and held:
                sample = YawRateSample(t, 0.02, math.nan)
            elif name == STEERING:
                sample = SteeringSample(t, (0.01, 0.01, 0.0, 0.0))
            elif name == TWIST:
                sample = SpeedSample(t, 20.0)
            order.append((name, sample))
    return _feed(assembler, order)


def test_a_frozen_imu_or_wheel_is_refused_once_its_values_held_longer_than_frozen_time():
    steps, refused = _frozen_run(0.0105)  # 10.5 ms: from the 11th ms of the same values
    # held k - 10 ms > 10.5 ms from k = 21 to 29; the change at k = 30 is accepted
    assert sorted(refused) == sorted([(IMU, "frozen")] * 9 + [(WHEEL_INPUTS[0], "frozen")] * 9)
    stamps = {round((s.signals.stamp_ns - T0) / MS): s for s in steps}
    assert not any(21 <= k < 30 for k in stamps)  # the frozen IMU triggers no step
    assert stamps[20].signals.yaw_rate == 0.02 and WHEEL_INPUTS[0] not in stamps[20].stale_inputs
    assert stamps[30].signals.fy[0] == 3000.0 and not stamps[30].stale_inputs
    assert len(steps) == 40 - 9


def test_frozen_time_0_checks_nothing():
    steps, refused = _frozen_run(0.0)
    assert refused == [] and len(steps) == 40


def _slow_wheels_run(silent_from: int | None = None) -> list:
    """Every input at 100 Hz under a nominal 1 kHz, the wheels' stamps 8.7 ms after the
    trigger's (a 100 Hz log replayed with an 18.7 ms wheel_force_delay lands there)."""
    streams = StreamSettings(nominal_periods=tuple((name, 0.001) for name in INPUTS))
    assembler = StepAssembler(TimingSettings(), INPUTS, streams)
    order = []
    for k in range(30):
        t = T0 + 10 * MS * k
        for name, sample in samples_at(t, k):
            if name in WHEEL_INPUTS:
                if silent_from is not None and name == WHEEL_INPUTS[1] and k >= silent_from:
                    continue
                sample = WheelForceSample(t + 1_300_000, sample.wheel, sample.fx, sample.fy, 4e3)
            order.append((name, sample))
    steps, refused = _feed(assembler, order)
    steps += assembler.flush()
    assert refused == [] and len(steps) == 30
    return steps


def test_an_input_slower_than_its_nominal_rate_is_fresh_between_its_samples():
    """Stale after 2.5 steps (the trigger's shortest interval), not 2.5 nominal periods:
    before, every wheel was stale at every step here (8.7 ms > 5 ms)."""
    steps = _slow_wheels_run()
    assert WHEEL_INPUTS[0] in steps[0].stale_inputs  # no wheel sample before the first step
    assert all(s.stale_inputs == () for s in steps[1:])  # an interval seen by step 1's release
    for k, step in enumerate(steps[1:], start=1):  # the newest wheel sample: k - 1's
        assert step.signals.fy[2] == pytest.approx(100.0 * (k - 1) + 2)
    # a silent wheel still goes stale within 2.5 periods: the window is 25 ms, not more
    steps = _slow_wheels_run(silent_from=10)
    assert WHEEL_INPUTS[1] not in steps[11].stale_inputs  # its k = 9 sample, 18.7 ms old
    assert WHEEL_INPUTS[1] in steps[12].stale_inputs  # 28.7 ms old
    assert all(WHEEL_INPUTS[1] in s.stale_inputs for s in steps[12:])


def test_at_the_nominal_rate_the_window_is_unchanged():
    """1 kHz inputs under a nominal 1 kHz: stale 5 ms (sync_window) after the last sample."""
    streams = StreamSettings(nominal_periods=tuple((name, 0.001) for name in INPUTS))
    assembler = StepAssembler(TimingSettings(), INPUTS, streams)
    order = []
    for k in range(40):
        order += [
            item for item in samples_at(T0 + MS * k, k) if k < 10 or item[0] != WHEEL_INPUTS[1]
        ]
    steps, _ = _feed(assembler, order)
    steps += assembler.flush()
    assert math.isfinite(steps[14].signals.fy[1]) and math.isnan(steps[15].signals.fy[1])


def test_a_slow_input_under_a_fast_trigger_keeps_the_nominal_window():
    """1 kHz trigger, 100 Hz wheels 8.7 ms off its stamps: a wheel sample stands in for
    the 5 ms of the nominal window, not for 2.5 of its own periods (which would count
    one sample as up to 25 measurements)."""
    streams = StreamSettings(nominal_periods=tuple((name, 0.001) for name in INPUTS))
    assembler = StepAssembler(TimingSettings(), INPUTS, streams)
    order = []
    for k in range(100):
        for name, sample in samples_at(T0 + MS * k, k):
            if name in WHEEL_INPUTS:
                if k % 10:
                    continue
                sample = WheelForceSample(
                    T0 + MS * k + 1_300_000, sample.wheel, sample.fx, sample.fy, 4e3
                )
            order.append((name, sample))
    steps, _ = _feed(assembler, order)
    steps += assembler.flush()
    fresh = [WHEEL_INPUTS[0] not in s.stale_inputs for s in steps[20:30]]
    # the sample stamped 21.3 ms serves the steps at 22-26 ms, stale from 27 ms
    assert fresh == [False, False, True, True, True, True, True, False, False, False]


def test_a_force_sample_is_measured_once():
    """100 Hz forces under a 1 kHz trigger: each sample's Fy/Fz at the first step that
    picks it, its Fx held at the next ones (not its rows: one sample, one measurement)."""
    order = []
    for k in range(40):
        order += [
            item
            for item in samples_at(T0 + MS * k, k)
            if k % 10 == 0 or item[0] not in WHEEL_INPUTS
        ]
    steps = run(order, TimingSettings(sync_window=0.002))
    measured = [k for k, s in enumerate(steps) if math.isfinite(s.signals.fy[0])]
    # until its second sample the input's rate is unknown: the first one stands in as
    # for forces at the trigger's rate (while fresh)
    assert measured[0] == 0 and [k for k in measured if k >= 10] == [10, 20, 30]
    assert all(s.stale_inputs == () for s in steps[11:20])  # held within the window
    assert all(s.signals.fx[2] == 20.0 for s in steps[11:20])
    assert all(math.isnan(s.signals.fz[3]) for s in steps[11:20])


def test_forces_at_the_trigger_rate_that_jitter_around_its_stamps_are_all_used():
    """1 kHz forces stamped alternately 64 ns before and after the trigger (a float
    round trip of the stamps): the step before a late sample uses the previous one
    again, as before; measuring once would lose every other sample's rows."""
    order = []
    for k in range(30):
        for name, sample in samples_at(T0 + MS * k, k):
            if name in WHEEL_INPUTS:
                offset = 64 if k % 2 else -64
                sample = WheelForceSample(
                    sample.stamp_ns + offset, sample.wheel, sample.fx, sample.fy, 4e3
                )
            order.append((name, sample))
    steps = run(order)
    assert all(math.isfinite(s.signals.fy[0]) for s in steps[1:])
