"""Time-ordered input samples -> filter steps (the only module that knows about timing).

Policy (the same live and in replay, deterministic for a given set of messages):

* The *trigger* input (default: the IMU) defines the steps: one step per trigger
  sample, at its header stamp. dt is the difference of consecutive trigger stamps,
  never wall time.
* A step at stamp t is released as soon as every other expected input has delivered
  a sample stamped at or after t, or, at the latest, once any input has delivered a
  sample stamped later than t + ``sync_window`` (an input that is late or silent then
  does not hold the filter up). Messages of one stamp may therefore arrive in any
  order across topics without changing the result.
* Each input contributes its newest sample stamped at or before t. A sample older
  than t - ``sensor_timeout`` (or than ``STALE_PERIODS`` periods of its input or
  ``sync_window``, whichever is longer, when its period is known) is *stale*: that
  input is NaN for the step (the estimator drops the measurement rows, or holds if an
  input of the model is missing). The window is at least ``STALE_PERIODS`` steps: the
  shortest interval seen between the trigger's samples since the last reset, when
  that is longer than the nominal periods. A 100 Hz log under a 1 kHz
  ``expected_rate``, whose forces do not fall on the trigger's stamps (a
  ``wheel_force_delay``, another clock), is then not stale between its samples. The
  trigger's, not each input's own interval: a 100 Hz input under a 1 kHz trigger
  would then stand in for ten steps instead of five. The shortest interval, not a
  typical one, so a dropout never widens the window.
* Stamps are integer nanoseconds (float seconds at 1.7e9 s resolve only ~0.2 us).
* Per input, the stream checks of ``stream_checks`` (stamps not increasing, too
  close, ahead of the others or the clock, steering glitches) refuse a sample with
  ``StampRejected`` without remembering it, so it blocks nothing after it. A time jump
  (a bag restarted, a clock reset): stamps out of line by more than ``max_step_dt``
  are refused until ``jump_confirmations`` of them agree; then timing restarts:
  buffers are cleared, the jump is reported in ``events`` and the next step is
  flagged ``restarted`` so the caller re-initialises the filter. A forward gap of the
  trigger larger than ``max_step_dt`` also restarts timing.
* Forces slower than the trigger (a wheel input whose shortest interval is more than
  ``SLOWER_THAN`` trigger intervals): each sample is measured once. The first step
  that picks it uses its Fx, Fy, Fz; a later step that finds no newer sample keeps
  its Fx (an input of the model) and leaves its Fy/Fz rows out, so one sample is not
  counted as several measurements (the tuning car's 1 kHz runs with forces at 100 Hz,
  where a sample stood in for five steps: circle 0.280 -> 0.075 deg four-wheel, 0.184
  -> 0.079 bicycle, brake in a turn 0.285 -> 0.064 / 0.224 -> 0.083;
  ``scripts/slow_forces_table.py``). Such a step is not degraded. Forces at the
  trigger's rate keep the newest sample within the window: stamps that jitter around
  the trigger's (a sample a few ns after its step) would otherwise lose every other
  measurement.
* Degraded inputs (``degraded_inputs``): a wheel with no fresh sample keeps its last
  Fx and its Fy/Fz rows are dropped; the ``hold_inputs`` keep their last value for at
  most ``max_step_dt`` (listed in ``substituted`` while they stand in). A refused
  message (``mark_refused``) makes its input stale from that stamp on.
* Delayed forces (``wheel_force_delay`` d > 0, e.g. forces derived from low-passed
  accelerations): a wheel-force sample stamped t describes the tyres at t - d, so it
  enters the buffers, the checks and the steps with the stamp t - d, and a step waits
  up to ``sync_window`` + d for it. The step at t then combines the other inputs at t
  with the forces of t; its estimate is of t and is released d later.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from msg_adapters.samples import (
    Sample,
    SpeedSample,
    SteeringSample,
    VelocitySample,
    WheelForceSample,
    YawRateSample,
)
from vehicle_state_estimator.degraded_inputs import (
    HeldForce,
    Refused,
    last_good_stamps,
    substitute,
)
from vehicle_state_estimator.signals import VehicleSignals, record_from_fields
from vehicle_state_estimator.step_timing import (
    ALL_INPUTS,
    IMU,
    STALE_PERIODS,
    STEERING,
    TRIGGER_CHOICES,
    TWIST,
    VELOCITY_SENSOR,
    WHEEL_INPUTS,
    StampRejected,
    StreamSettings,
    TimingNs,
    TimingSettings,
)
from vehicle_state_estimator.stream_checks import StreamChecks

__all__ = [  # the input names and settings live in step_timing; importable from here too
    "ALL_INPUTS",
    "IMU",
    "STEERING",
    "TRIGGER_CHOICES",
    "TWIST",
    "VELOCITY_SENSOR",
    "WHEEL_INPUTS",
    "AssembledStep",
    "StampRejected",
    "StepAssembler",
    "StreamSettings",
    "TimingSettings",
]


@dataclass(frozen=True)
class AssembledStep:
    """One filter step: its signals, which inputs were stale, and whether timing restarted.

    Attributes:
        signals: the step's signals (NaN where missing).
        stale_inputs: expected inputs without a fresh sample at the step.
        restarted: timing (re)started at this step: the caller re-initialises the filter.
        substituted: stale inputs whose last value stands in (wheel Fx at any age,
            ``hold_inputs`` within ``max_step_dt``).
        stale_since: per stale input, the stamp of its newest good sample at or before
            the step, ns (None: none); how long it has been missing.
    """

    signals: VehicleSignals
    stale_inputs: tuple[str, ...]
    restarted: bool
    substituted: tuple[str, ...] = ()
    stale_since: tuple[int | None, ...] = ()


_STEP_ORDER: tuple[str, ...] = (IMU, TWIST, STEERING, VELOCITY_SENSOR, *WHEEL_INPUTS)
"""Inputs in the order a step reads them (and lists them as stale)."""

SLOWER_THAN = 1.5
"""A wheel input whose shortest interval exceeds this many trigger intervals is slower
than the steps: each of its samples is measured once (module docstring)."""
_WHEELS = frozenset(WHEEL_INPUTS)
_NO_INTERVAL = 1 << 62
"""Stands in for the shortest interval of an input not yet seen twice, ns."""
BUFFER_SAMPLES = 20_000
"""Samples kept per input while they wait for their steps: an input may run ahead of the
trigger by this many samples (20 s at 1 kHz, e.g. a player at maximum speed with a
wide ``sync_window``) before its oldest samples are dropped. Consumed samples are
pruned at every step, so in steady state a buffer holds one or two."""


def frozen_values(sample: Sample) -> tuple[float | None, ...] | None:
    """The fields the ``frozen`` check compares, for the inputs it checks (None: not checked).

    The IMU (yaw rate, ay) and the wheel forces (Fx, Fy, Fz): noisy sensors whose every
    field repeats only when the sensor or its logger is stuck. The steering and the
    speed are legitimately constant (straight running, standstill, a quantised
    signal) and are not checked.
    """
    # NaN (a field absent) as None, which compares equal to itself
    if type(sample) is WheelForceSample:
        fx, fy, fz = sample.fx, sample.fy, sample.fz
        return (fx if fx == fx else None, fy if fy == fy else None, fz if fz == fz else None)
    if type(sample) is YawRateSample:
        r, ay = sample.yaw_rate, sample.lateral_acceleration
        return (r if r == r else None, ay if ay == ay else None)
    return None


class StepAssembler:
    """Buffers samples per input and releases filter steps (see the module docstring)."""

    def __init__(
        self,
        timing: TimingSettings,
        expected_inputs: tuple[str, ...],
        streams: StreamSettings | None = None,
    ) -> None:
        """Create an assembler.

        Args:
            timing: the step policy.
            expected_inputs: inputs a step waits for (the trigger is always one).
            streams: per-input stream checks and degraded-input policy (default: defaults,
                no nominal periods).
        """
        unknown = set(expected_inputs) - set(ALL_INPUTS)
        if unknown:
            raise ValueError(f"unknown inputs {sorted(unknown)}")
        self._timing = timing
        self._streams = streams or StreamSettings()
        self._trigger = timing.trigger
        self._expected = tuple(dict.fromkeys((timing.trigger, *expected_inputs)))
        self._expected_set = frozenset(self._expected)
        self._buffers: dict[str, deque[Sample]] = {
            name: deque(maxlen=BUFFER_SAMPLES) for name in ALL_INPUTS
        }
        self._pending: deque[int] = deque()
        self._last_stamp: dict[str, int] = {}
        self._step_interval: int | None = None
        """The shortest interval between the trigger's samples since reset, ns."""
        self._force_used: dict[str, int] = {}
        """Per wheel input, the stamp of the sample whose rows the last step used, ns."""
        self._force_interval: dict[str, int] = {}
        """Per wheel input, the shortest interval between its samples since reset, ns."""
        self._slow_forces: frozenset[str] = frozenset()
        """Wheel inputs slower than the trigger (``SLOWER_THAN``): their samples count once."""
        self._last_step_stamp: int | None = None
        self._newest = -1
        self._ns = TimingNs(timing, self._streams)
        self._restart_pending = True
        self.events: list[tuple[str, str]] = []
        """(kind, detail) of notable timing events (``time_jump``), for the caller to drain."""
        self._checks = StreamChecks(self._ns, self._streams, self._last_stamp, self.events)
        # Readiness of the oldest pending step in O(1) per sample: how many expected
        # inputs have a sample stamped at or after ``_count_stamp`` (None: recount).
        self._count_stamp: int | None = None
        self._count = 0
        self._derive()

    def _derive(self) -> None:
        """Cache what the per-sample path reads of the timing and the expected inputs."""
        self._n_expected = len(self._expected)
        self._delay = self._ns.delay
        # a step waits for its delayed inputs as long as for the others, after their delay
        self._sync_window_ns = self._ns.sync_window + max(
            self._delay[name] for name in self._expected
        )
        self._ahead_ns = self._ns.ahead
        self._min_interval = self._ns.min_interval
        self._check_steer = self._streams.max_steer_rate > 0.0
        self._check_frozen = self._streams.frozen_time > 0.0
        expected = self._expected_set
        # (name, buffer, expected?) in step order; the buffers are cleared, never replaced.
        self._step_inputs = tuple(
            (name, self._buffers[name], name in expected, self._fresh_ns(name))
            for name in _STEP_ORDER
        )

    def _fresh_ns(self, name: str) -> int:
        """How old a sample of ``name`` may be at a step, ns (module docstring)."""
        fresh = self._ns.fresh[name]
        if self._step_interval is None or fresh >= self._ns.sensor_timeout:
            return fresh
        widened = max(fresh, round(STALE_PERIODS * self._step_interval))
        return min(self._ns.sensor_timeout, widened)

    def _find_slow_forces(self) -> None:
        """The wheel inputs whose shortest interval is ``SLOWER_THAN`` the trigger's."""
        step = self._step_interval
        self._slow_forces = frozenset(
            name
            for name, interval in self._force_interval.items()
            if step is not None and interval > SLOWER_THAN * step
        )

    def _observe_step_interval(self, interval: int) -> None:
        """A new shortest interval of the trigger.

        Widens the windows it now exceeds and finds the forces slower than it.
        """
        self._step_interval = interval
        self._find_slow_forces()
        inputs = self._step_inputs
        fresh = tuple(self._fresh_ns(n) for n, _, _, _ in inputs)
        if any(t != f for (_, _, _, t), f in zip(inputs, fresh, strict=True)):
            self._step_inputs = tuple(
                (n, b, e, f) for (n, b, e, _), f in zip(inputs, fresh, strict=True)
            )

    @property
    def timing(self) -> TimingSettings:
        """The step policy in force."""
        return self._timing

    @property
    def expected_inputs(self) -> tuple[str, ...]:
        """Inputs a step waits for."""
        return self._expected

    def set_timing(self, timing: TimingSettings, streams: StreamSettings | None = None) -> None:
        """Change the policy; takes effect at the next sample (buffers are kept)."""
        if timing.trigger != self._timing.trigger:
            self._pending.clear()
            self._step_interval = None
        self._timing = timing
        if streams is not None:
            self._streams = streams
        self._trigger = timing.trigger
        self._ns = TimingNs(timing, self._streams)
        self._checks.configure(self._ns, self._streams)
        self._expected = tuple(dict.fromkeys((timing.trigger, *self._expected[1:])))
        self._expected_set = frozenset(self._expected)
        self._count_stamp = None
        self._derive()

    def last_stamp(self, name: str) -> float | None:
        """Stamp of the newest accepted sample of ``name``, s (None before the first)."""
        stamp = self._last_stamp.get(name)
        return None if stamp is None else stamp * 1e-9

    def reset(self) -> None:
        """Forget every buffered sample; the next step starts timing anew."""
        for buffer in self._buffers.values():
            buffer.clear()
        self._pending.clear()
        self._last_stamp.clear()
        self._last_step_stamp = None
        self._newest = -1
        self._restart_pending = True
        self._count_stamp = None
        self._checks.reset()
        self._force_used.clear()
        self._force_interval.clear()
        self._slow_forces = frozenset()
        if self._step_interval is not None:
            self._step_interval = None
            self._derive()

    def mark_refused(self, name: str, stamp: int) -> None:
        """A message of ``name`` stamped ``stamp`` was refused for its values.

        The input is stale from ``stamp`` until its next good sample (its last good
        measurement is not reused), and the stamp counts as delivered (steps do not
        wait for a replacement). A stamp out of line is ignored. ``stamp`` is the
        message's header stamp (a delayed input's is moved as in ``add``).
        """
        stamp -= self._delay[name]
        previous = self._last_stamp.get(name)
        if previous is None or not previous < stamp <= self._newest + self._ns.ahead:
            return
        buffer = self._buffers[name]
        last = buffer[-1] if buffer else None
        if type(last) is Refused:
            last = last.last
        buffer.append(Refused(stamp, last))  # type: ignore[arg-type]
        self._last_stamp[name] = stamp
        self._count_stamp = None  # recount the readiness at the next sample

    def add(self, name: str, sample: Sample, now_ns: int = 0) -> list[AssembledStep]:
        """Accept one sample of input ``name`` and return the steps it releases.

        Args:
            name: the input.
            sample: its sample.
            now_ns: the receiver's clock, ns (0: unknown; only the other inputs are
                then the reference of the ``stamp_ahead`` check).

        Raises:
            StampRejected: the stamp does not fit the stream (``stamp_not_increasing``,
                ``too_close``, ``stamp_ahead``, ``time_jump_pending``).
        """
        delay = self._delay[name]
        if delay and type(sample) is WheelForceSample:
            sample = WheelForceSample(
                sample.stamp_ns - delay, sample.wheel, sample.fx, sample.fy, sample.fz
            )
        stamp = sample.stamp_ns
        previous = self._last_stamp.get(name)
        newest = self._newest
        # One test for the common case: after the previous, not too close, not ahead of the
        # other inputs or of the clock (a superset of what check_stamp refuses).
        ahead = self._ahead_ns
        if (
            previous is None
            or stamp - previous <= self._min_interval[name]
            or stamp > newest + ahead
            or (now_ns and stamp > now_ns + ahead)
        ):
            if self._checks.check_stamp(name, stamp, previous, newest, now_ns):
                self.reset()  # a confirmed time jump: timing restarts at this sample
        if name == STEERING and self._check_steer:
            try:
                self._checks.check_steering(sample)  # type: ignore[arg-type]
            except StampRejected:
                self.mark_refused(STEERING, stamp)  # its values, not its stamp, are wrong
                raise
        elif self._check_frozen:
            values = frozen_values(sample)
            if values is not None:
                try:
                    self._checks.check_frozen(name, values, stamp)
                except StampRejected:
                    self.mark_refused(name, stamp)
                    raise
        if previous is not None:
            interval = stamp - previous
            if name == self._trigger:
                if 0 < interval < (self._step_interval or _NO_INTERVAL):
                    self._observe_step_interval(interval)
            elif name in _WHEELS and 0 < interval < self._force_interval.get(name, _NO_INTERVAL):
                self._force_interval[name] = interval
                self._find_slow_forces()
        self._last_stamp[name] = stamp
        self._buffers[name].append(sample)
        pending = self._pending
        if name == self._trigger:
            pending.append(stamp)
        if stamp > self._newest:
            self._newest = stamp
        if not pending:
            return []
        head = pending[0]
        if head != self._count_stamp:
            self._recount(head)
        elif stamp >= head and (previous is None or previous < head) and name in self._expected_set:
            self._count += 1
        if self._count < self._n_expected and self._newest <= head + self._sync_window_ns:
            return []
        return self._release()

    def flush(self) -> list[AssembledStep]:
        """Release every pending step now (end of a bag)."""
        steps = []
        while self._pending:
            steps.append(self._make_step(self._pending.popleft()))
        return steps

    def _recount(self, stamp: int) -> None:
        get = self._last_stamp.get
        count = 0
        for name in self._expected:
            if get(name, -1) >= stamp:
                count += 1
        self._count = count
        self._count_stamp = stamp

    def _ready(self, stamp: int) -> bool:
        if self._newest > stamp + self._sync_window_ns:
            return True
        if stamp != self._count_stamp:
            self._recount(stamp)
        return self._count == self._n_expected

    def _release(self) -> list[AssembledStep]:
        steps = []
        while self._pending and self._ready(self._pending[0]):
            steps.append(self._make_step(self._pending.popleft()))
        return steps

    def _make_step(self, stamp: int) -> AssembledStep:
        timing = self._timing
        restarted = self._restart_pending
        if self._last_step_stamp is None:
            dt = timing.nominal_sample_time
        else:
            gap = stamp - self._last_step_stamp
            dt = gap * 1e-9
            if gap > self._ns.max_step_dt:
                restarted, dt = True, timing.nominal_sample_time
        self._restart_pending = False
        self._last_step_stamp = stamp

        stale: list[str] = []
        picked: list[Sample | HeldForce | None] = []
        append = picked.append
        used, slow = self._force_used, self._slow_forces
        # Per input: prune to the newest sample at or before the step; fresh if not stale.
        for name, buffer, expected, timeout in self._step_inputs:
            while len(buffer) > 1 and buffer[1].stamp_ns <= stamp:
                buffer.popleft()
            if buffer:
                sample = buffer[0]
                if stamp - timeout <= sample.stamp_ns <= stamp and type(sample) is not Refused:
                    if type(sample) is WheelForceSample:
                        if name in slow and used.get(name) == sample.stamp_ns:
                            # measured once: a later step keeps its Fx, not its Fy/Fz rows
                            append(HeldForce(sample.fx))
                            continue
                        used[name] = sample.stamp_ns
                    append(sample)
                    continue
            if expected:
                stale.append(name)
            append(None)
        substituted: tuple[str, ...] = ()
        since: tuple[int | None, ...] = ()
        if stale:
            since = last_good_stamps(stamp, stale, self._step_inputs)
            substituted = substitute(
                stamp,
                picked,
                stale,
                self._step_inputs,
                self._ns.max_step_dt,
                self._streams.hold_inputs,
            )
        imu, twist, steering, velocity, w0, w1, w2, w3 = picked
        nan = math.nan
        if (
            type(w0) is WheelForceSample
            and type(w1) is WheelForceSample
            and type(w2) is WheelForceSample
            and type(w3) is WheelForceSample
        ):  # the common case: every wheel fresh
            forces = np.array(
                [
                    w0.fx, w1.fx, w2.fx, w3.fx,
                    w0.fy, w1.fy, w2.fy, w3.fy,
                    w0.fz, w1.fz, w2.fz, w3.fz,
                ],
                dtype=float,
            )  # fmt: skip
        else:
            values = [nan] * 12  # fx (4), fy (4), fz (4)
            for i, wheel in enumerate(picked[4:]):
                if isinstance(wheel, WheelForceSample):
                    values[i] = wheel.fx
                    values[4 + i] = wheel.fy
                    values[8 + i] = wheel.fz
            for i, wheel in enumerate(picked[4:]):
                if type(wheel) is HeldForce:
                    values[i] = wheel.fx
            forces = np.array(values, dtype=float)
        is_velocity = isinstance(velocity, VelocitySample)
        # All fields given, so the fast constructor is exactly VehicleSignals(**fields).
        # ``forces``: one allocation; fx, fy, fz are (contiguous) slices of it.
        signals = record_from_fields(
            VehicleSignals,
            {
                "stamp": stamp * 1e-9,
                "dt": dt,
                "speed": twist.vx if isinstance(twist, SpeedSample) else nan,
                "yaw_rate": imu.yaw_rate if isinstance(imu, YawRateSample) else nan,
                "steer": (
                    np.array(steering.angles)
                    if isinstance(steering, SteeringSample)
                    else np.full(4, np.nan)
                ),
                "fx": forces[0:4],
                "fy": forces[4:8],
                "fz": forces[8:12],
                "sensor_vx": velocity.vx if is_velocity else nan,  # type: ignore[union-attr]
                "sensor_vy": velocity.vy if is_velocity else nan,  # type: ignore[union-attr]
                "stamp_ns": stamp,
            },
        )
        return record_from_fields(
            AssembledStep,
            {
                "signals": signals,
                "stale_inputs": tuple(stale),
                "restarted": restarted,
                "substituted": substituted,
                "stale_since": since,
            },
        )
