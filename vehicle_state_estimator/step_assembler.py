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
  than t - ``sensor_timeout`` (or than ``STALE_PERIODS`` nominal periods of its input
  or ``sync_window``, whichever is longer, when its period is known) is *stale*: that
  input is NaN for the step (the estimator drops the measurement rows, or holds if an
  input of the model is missing).
* Stamps are integer nanoseconds (float seconds at 1.7e9 s resolve only ~0.2 us).
* Per input, stamps must increase. A sample stamped at or before the previous one
  of the same input is rejected (``stamp_not_increasing``); so is one closer to the
  previous than ``min_interval_fraction`` of the input's nominal period
  (``too_close``: a burst, or a duplicate publisher).
* A sample stamped ahead of the newest stamp of the other inputs (or of the node's
  clock, when the caller gives it) by more than ``future_tolerance`` (at least the
  ``sync_window``) is rejected (``stamp_ahead``) and *not* remembered, so it blocks
  nothing after it.
* A time jump (a bag restarted, a clock reset): stamps out of line by more than
  ``max_step_dt`` (back, or ahead as above) are rejected until ``jump_confirmations``
  of them, from any inputs, agree with each other (within ``max_step_dt``); then
  timing restarts: buffers are cleared, the jump is reported in ``events`` and the
  next step is flagged ``restarted`` so the caller re-initialises the filter. A lone
  wild stamp is therefore refused, never a reset. A forward gap of the trigger larger
  than ``max_step_dt`` also restarts timing.
* Degraded inputs: a wheel with no fresh sample keeps its last Fx (0 if none; an input
  of the four-wheel model) and its Fy/Fz rows are dropped; the ``hold_inputs``
  (steering; the bicycle's speed) keep their last value for at most ``max_step_dt``,
  then they are NaN and the estimator holds (listed in ``substituted`` while they
  stand in; the caller decides how long such estimates are published). A refused
  message (``mark_refused``) makes its input stale from that stamp on, so its last
  good measurement is not reused.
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
from vehicle_state_estimator.signals import WHEELS, VehicleSignals, record_from_fields

IMU = "imu"
TWIST = "twist"
STEERING = "steering"
VELOCITY_SENSOR = "velocity_sensor"
WHEEL_INPUTS: tuple[str, str, str, str] = tuple(f"wheel_{w}" for w in WHEELS)  # type: ignore[assignment]
ALL_INPUTS: tuple[str, ...] = (IMU, TWIST, STEERING, *WHEEL_INPUTS, VELOCITY_SENSOR)
TRIGGER_CHOICES: tuple[str, ...] = (IMU, TWIST, STEERING, *WHEEL_INPUTS)


@dataclass(frozen=True)
class TimingSettings:
    """How samples become steps.

    Attributes:
        trigger: input whose stamps define the steps (one of ``TRIGGER_CHOICES``).
        sensor_timeout: age beyond which a sample is stale at a step, s.
        sync_window: longest wait, in message time, for the other inputs of a step, s.
        max_step_dt: a gap (or backward jump) longer than this restarts timing, s.
        nominal_sample_time: dt of the first step after a (re)start, s.
    """

    trigger: str = IMU
    sensor_timeout: float = 0.05
    sync_window: float = 0.005
    max_step_dt: float = 0.5
    nominal_sample_time: float = 0.001

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGER_CHOICES:
            raise ValueError(f"trigger must be one of {TRIGGER_CHOICES}, got {self.trigger!r}")
        for name in ("sensor_timeout", "sync_window", "max_step_dt", "nominal_sample_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class StreamSettings:
    """Per-input stream checks and the degraded-input policy (see the module docstring).

    Attributes:
        future_tolerance: a stamp ahead of the other inputs (or the clock) by more is
            refused, s (the assembler uses at least its ``sync_window``).
        jump_confirmations: agreeing out-of-line stamps that make a time jump (>= 2).
        min_interval_fraction: samples of one input closer than this fraction of its
            nominal period are refused (0 disables).
        nominal_periods: input name -> nominal sample period, s (absent: unknown).
        hold_inputs: inputs whose last value stands in while stale, for at most
            ``max_step_dt`` (those the model needs as inputs, not as measurements:
            steering; the speed of the bicycle).
    """

    future_tolerance: float = 0.1
    jump_confirmations: int = 3
    min_interval_fraction: float = 0.5
    nominal_periods: tuple[tuple[str, float], ...] = ()
    hold_inputs: tuple[str, ...] = (STEERING,)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.future_tolerance) and self.future_tolerance > 0.0):
            raise ValueError(
                f"future_tolerance must be finite and > 0, got {self.future_tolerance!r}"
            )
        if self.jump_confirmations < 2:
            raise ValueError("jump_confirmations must be >= 2 (one wild stamp is never a jump)")
        if not 0.0 <= self.min_interval_fraction < 1.0:
            raise ValueError("min_interval_fraction must be in [0, 1)")
        for name, period in self.nominal_periods:
            if name not in ALL_INPUTS or not (math.isfinite(period) and period > 0.0):
                raise ValueError(f"nominal period of {name!r} must be finite and > 0")


@dataclass(frozen=True)
class AssembledStep:
    """One filter step: its signals, which inputs were stale, and whether timing restarted.

    Attributes:
        signals: the step's signals (NaN where missing).
        stale_inputs: expected inputs without a fresh sample at the step.
        restarted: timing (re)started at this step: the caller re-initialises the filter.
        substituted: stale inputs whose last value stands in (wheel Fx at any age,
            ``hold_inputs`` within ``max_step_dt``).
    """

    signals: VehicleSignals
    stale_inputs: tuple[str, ...]
    restarted: bool
    substituted: tuple[str, ...] = ()


class _Refused:
    """Buffer marker: a refused message at ``stamp_ns``; the input is stale from there on.

    ``last`` is the newest good sample before it (for the substitution policy).
    """

    __slots__ = ("stamp_ns", "last")

    def __init__(self, stamp_ns: int, last: Sample | None) -> None:
        self.stamp_ns = stamp_ns
        self.last = last


_WHEEL_SET = frozenset(WHEEL_INPUTS)

_STEP_ORDER: tuple[str, ...] = (IMU, TWIST, STEERING, VELOCITY_SENSOR, *WHEEL_INPUTS)
"""Inputs in the order a step reads them (and lists them as stale)."""

STALE_PERIODS = 2.5
"""A sample older than this many nominal periods of its input (or than sync_window if
longer; at most sensor_timeout) is stale: a silent input shows within a few steps of
its first missing message, a jitter of 1.5 periods or a lag within the sync window
is tolerated."""

BUFFER_SAMPLES = 20_000
"""Samples kept per input while they wait for their steps: an input may run ahead of the
trigger by this many samples (20 s at 1 kHz, e.g. a player at maximum speed with a
wide ``sync_window``) before its oldest samples are dropped. Consumed samples are
pruned at every step, so in steady state a buffer holds one or two."""


class _TimingNs:
    """The durations of the settings in integer nanoseconds (exact stamp arithmetic)."""

    __slots__ = (
        "ahead",
        "fresh",
        "max_step_dt",
        "min_interval",
        "sensor_timeout",
        "sync_window",
    )

    def __init__(self, timing: TimingSettings, streams: StreamSettings) -> None:
        self.sensor_timeout = round(timing.sensor_timeout * 1e9)
        self.sync_window = round(timing.sync_window * 1e9)
        self.max_step_dt = round(timing.max_step_dt * 1e9)
        self.ahead = round(max(streams.future_tolerance, timing.sync_window) * 1e9)
        intervals = {
            name: round(streams.min_interval_fraction * period * 1e9)
            for name, period in streams.nominal_periods
        }
        self.min_interval = {name: intervals.get(name, 0) for name in ALL_INPUTS}
        periods = dict(streams.nominal_periods)
        self.fresh = {
            name: min(
                self.sensor_timeout,
                max(round(STALE_PERIODS * periods[name] * 1e9), self.sync_window),
            )
            if name in periods
            else self.sensor_timeout
            for name in ALL_INPUTS
        }


class StampRejected(ValueError):
    """A sample's stamp does not fit its input's stream (``reason`` is a short code)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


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
        self._last_step_stamp: int | None = None
        self._newest = -1
        self._ns = _TimingNs(timing, self._streams)
        self._restart_pending = True
        self._jump: list[int] = []  # agreeing out-of-line stamps (a time jump candidate)
        self._jump_expiry = 0
        self.events: list[tuple[str, str]] = []
        """(kind, detail) of notable timing events (``time_jump``), for the caller to drain."""
        # Readiness of the oldest pending step in O(1) per sample: how many expected
        # inputs have a sample stamped at or after ``_count_stamp`` (None: recount).
        self._count_stamp: int | None = None
        self._count = 0
        self._derive()

    def _derive(self) -> None:
        """Cache what the per-sample path reads of the timing and the expected inputs."""
        self._n_expected = len(self._expected)
        self._sync_window_ns = self._ns.sync_window
        self._ahead_ns = self._ns.ahead
        self._min_interval = self._ns.min_interval
        expected = self._expected_set
        # (name, buffer, expected?) in step order; the buffers are cleared, never replaced.
        timeouts = self._ns.fresh
        self._step_inputs = tuple(
            (name, self._buffers[name], name in expected, timeouts[name]) for name in _STEP_ORDER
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
        self._timing = timing
        if streams is not None:
            self._streams = streams
        self._trigger = timing.trigger
        self._ns = _TimingNs(timing, self._streams)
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
        self._jump.clear()

    def mark_refused(self, name: str, stamp: int) -> None:
        """A message of ``name`` stamped ``stamp`` was refused for its values.

        The input is stale from ``stamp`` until its next good sample (its last good
        measurement is not reused), and the stamp counts as delivered (steps do not
        wait for a replacement). A stamp out of line is ignored.
        """
        previous = self._last_stamp.get(name)
        if previous is None or not previous < stamp <= self._newest + self._ns.ahead:
            return
        buffer = self._buffers[name]
        last = buffer[-1] if buffer else None
        if type(last) is _Refused:
            last = last.last
        buffer.append(_Refused(stamp, last))  # type: ignore[arg-type]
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
        stamp = sample.stamp_ns
        previous = self._last_stamp.get(name)
        newest = self._newest
        # One test for the common case: after the previous, not ahead, not too close.
        if (
            previous is None
            or stamp - previous < self._min_interval[name]
            or stamp > newest + self._ahead_ns
            or now_ns
        ):
            self._check_stamp(name, stamp, previous, newest, now_ns)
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

    def _check_stamp(
        self, name: str, stamp: int, previous: int | None, newest: int, now_ns: int
    ) -> None:
        """The stream checks of ``add`` (module docstring); raises StampRejected."""
        ns = self._ns
        if previous is not None and stamp <= previous:
            if stamp >= previous - ns.max_step_dt:
                raise StampRejected(
                    "stamp_not_increasing",
                    f"{name} stamp {stamp} ns is not after the previous {previous} ns",
                )
            self._jump_candidate(name, stamp, previous, "back", True)
        elif stamp > newest + ns.ahead and newest >= 0:
            self._check_ahead(name, stamp, now_ns)
        elif now_ns > 0 and stamp > now_ns + ns.ahead:
            raise StampRejected(
                "stamp_ahead",
                f"{name} stamp is {(stamp - now_ns) * 1e-9:.3f} s ahead of the clock",
            )
        elif previous is not None and stamp - previous < ns.min_interval[name]:
            raise StampRejected(
                "too_close",
                f"{name} stamp {(stamp - previous) * 1e-6:.4f} ms after the previous, below "
                f"{ns.min_interval[name] * 1e-6:.4f} ms",
            )

    def _check_ahead(self, name: str, stamp: int, now_ns: int) -> None:
        """``stamp`` is ahead of every accepted stamp by more than the tolerance."""
        ns = self._ns
        if now_ns > 0 and abs(stamp - now_ns) <= ns.ahead:
            return  # on time by the clock (which stamps follow): the others are late or silent
        get = self._last_stamp.get
        reference = max(get(other, -1) for other in ALL_INPUTS if other != name)
        if reference < 0:
            if now_ns <= 0:
                return  # no other input yet: nothing to be ahead of
            reference = now_ns
        self._jump_candidate(name, stamp, reference, "ahead", stamp - reference > ns.max_step_dt)

    def _jump_candidate(
        self, name: str, stamp: int, reference: int, direction: str, restart: bool
    ) -> None:
        """A stamp out of line: refuse it, or accept it when agreeing stamps confirm it.

        A confirmed jump beyond ``max_step_dt`` restarts timing; a smaller one (every
        input silent for a moment, then resuming) is simply accepted.
        """
        ns = self._ns
        jump = self._jump
        if jump and (abs(stamp - jump[-1]) > ns.max_step_dt or self._newest > self._jump_expiry):
            jump.clear()
        jump.append(stamp)
        if len(jump) == 1:
            self._jump_expiry = self._newest + ns.max_step_dt
        offset = (stamp - reference) * 1e-9
        needed = self._streams.jump_confirmations
        if len(jump) < needed:
            if restart:
                raise StampRejected(
                    "time_jump_pending",
                    f"{name} stamp {offset:+.3f} s out of line; refused unless {needed} "
                    "agreeing stamps confirm a time jump",
                )
            raise StampRejected(
                "stamp_ahead", f"{name} stamp is {offset:.3f} s ahead of the other inputs"
            )
        jump.clear()
        if restart:
            self.reset()
            self.events.append(
                (
                    "time_jump",
                    f"time jumped {offset:+.3f} s ({direction}; {needed} agreeing stamps, "
                    f"the last of {name}): timing restarted, filter re-initialised",
                )
            )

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
        picked: list[Sample | None] = []
        append = picked.append
        # Per input: prune to the newest sample at or before the step; fresh if not stale.
        for name, buffer, expected, timeout in self._step_inputs:
            while len(buffer) > 1 and buffer[1].stamp_ns <= stamp:
                buffer.popleft()
            if buffer:
                sample = buffer[0]
                if stamp - timeout <= sample.stamp_ns <= stamp and type(sample) is not _Refused:
                    append(sample)
                    continue
            if expected:
                stale.append(name)
            append(None)
        substituted: tuple[str, ...] = ()
        if stale:
            substituted = self._substitute(stamp, picked, stale)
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
                if type(wheel) is _HeldForce:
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
            },
        )

    def _substitute(
        self, stamp: int, picked: list[Sample | None], stale: list[str]
    ) -> tuple[str, ...]:
        """Put the last good value of stale inputs into ``picked`` where the policy allows."""
        hold = self._ns.max_step_dt
        hold_inputs = self._streams.hold_inputs
        done: list[str] = []
        for k, (name, buffer, _, _) in enumerate(self._step_inputs):
            if picked[k] is not None or name not in stale:
                continue
            last: Sample | None = buffer[0] if buffer else None
            if type(last) is _Refused:
                last = last.last  # type: ignore[union-attr]
            if last is None or last.stamp_ns > stamp:
                if name in _WHEEL_SET:  # never seen (or only refused): assume rolling freely
                    picked[k] = _HeldForce(0.0)  # type: ignore[assignment]
                    done.append(name)
                continue
            if type(last) is WheelForceSample:
                picked[k] = _HeldForce(last.fx)  # type: ignore[assignment]
            elif name in hold_inputs and stamp - last.stamp_ns <= hold:
                picked[k] = last
            else:
                continue
            done.append(name)
        return tuple(done)


class _HeldForce:
    """A stale wheel's last Fx (an input of the model); its Fy/Fz rows are dropped."""

    __slots__ = ("fx",)

    def __init__(self, fx: float) -> None:
        self.fx = fx
