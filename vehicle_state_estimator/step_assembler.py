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
  than t - ``sensor_timeout`` is *stale*: that input is NaN for the step (the
  estimator drops the measurement rows, or holds if an input of the model is missing).
* Stamps are integer nanoseconds (float seconds at 1.7e9 s resolve only ~0.2 us).
* Per input, stamps must increase. A sample stamped at or before the previous one
  of the same input is rejected (``stamp_not_increasing``). A jump back by more than
  ``max_step_dt`` (a bag restarted, a clock reset) restarts timing: buffers are
  cleared and the next step is flagged ``restarted`` so the caller re-initialises the
  filter. So does a forward gap of the trigger larger than ``max_step_dt``.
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
class AssembledStep:
    """One filter step: its signals, which inputs were stale, and whether timing restarted."""

    signals: VehicleSignals
    stale_inputs: tuple[str, ...]
    restarted: bool


_STEP_ORDER: tuple[str, ...] = (IMU, TWIST, STEERING, VELOCITY_SENSOR, *WHEEL_INPUTS)
"""Inputs in the order a step reads them (and lists them as stale)."""

BUFFER_SAMPLES = 20_000
"""Samples kept per input while they wait for their steps: an input may run ahead of the
trigger by this many samples (20 s at 1 kHz, e.g. a player at maximum speed with a
wide ``sync_window``) before its oldest samples are dropped. Consumed samples are
pruned at every step, so in steady state a buffer holds one or two."""


class _TimingNs:
    """The durations of TimingSettings in integer nanoseconds (exact stamp arithmetic)."""

    __slots__ = ("max_step_dt", "sensor_timeout", "sync_window")

    def __init__(self, timing: TimingSettings) -> None:
        self.sensor_timeout = round(timing.sensor_timeout * 1e9)
        self.sync_window = round(timing.sync_window * 1e9)
        self.max_step_dt = round(timing.max_step_dt * 1e9)


class StampRejected(ValueError):
    """A sample's stamp does not fit its input's stream (``reason`` is a short code)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


class StepAssembler:
    """Buffers samples per input and releases filter steps (see the module docstring)."""

    def __init__(self, timing: TimingSettings, expected_inputs: tuple[str, ...]) -> None:
        """Create an assembler.

        Args:
            timing: the step policy.
            expected_inputs: inputs a step waits for (the trigger is always one).
        """
        unknown = set(expected_inputs) - set(ALL_INPUTS)
        if unknown:
            raise ValueError(f"unknown inputs {sorted(unknown)}")
        self._timing = timing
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
        self._ns = _TimingNs(timing)
        self._restart_pending = True
        # Readiness of the oldest pending step in O(1) per sample: how many expected
        # inputs have a sample stamped at or after ``_count_stamp`` (None: recount).
        self._count_stamp: int | None = None
        self._count = 0
        self._derive()

    def _derive(self) -> None:
        """Cache what the per-sample path reads of the timing and the expected inputs."""
        self._n_expected = len(self._expected)
        self._sync_window_ns = self._ns.sync_window
        expected = self._expected_set
        # (name, buffer, expected?) in step order; the buffers are cleared, never replaced.
        self._step_inputs = tuple(
            (name, self._buffers[name], name in expected) for name in _STEP_ORDER
        )

    @property
    def timing(self) -> TimingSettings:
        """The step policy in force."""
        return self._timing

    @property
    def expected_inputs(self) -> tuple[str, ...]:
        """Inputs a step waits for."""
        return self._expected

    def set_timing(self, timing: TimingSettings) -> None:
        """Change the policy; takes effect at the next sample (buffers are kept)."""
        if timing.trigger != self._timing.trigger:
            self._pending.clear()
        self._timing = timing
        self._trigger = timing.trigger
        self._ns = _TimingNs(timing)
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

    def add(self, name: str, sample: Sample) -> list[AssembledStep]:
        """Accept one sample of input ``name`` and return the steps it releases.

        Raises:
            StampRejected: the stamp does not increase for this input.
        """
        stamp = sample.stamp_ns
        previous = self._last_stamp.get(name)
        if previous is not None and stamp <= previous:
            if stamp < previous - self._ns.max_step_dt:
                self.reset()
            else:
                raise StampRejected(
                    "stamp_not_increasing",
                    f"{name} stamp {stamp} ns is not after the previous {previous} ns",
                )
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

    def _latest_at(self, name: str, stamp: int) -> Sample | None:
        """Newest sample of ``name`` stamped at or before ``stamp`` and not stale; prunes."""
        buffer = self._buffers[name]
        while len(buffer) > 1 and buffer[1].stamp_ns <= stamp:
            buffer.popleft()
        if not buffer:
            return None
        sample = buffer[0]
        sample_stamp = sample.stamp_ns
        if sample_stamp > stamp or sample_stamp < stamp - self._ns.sensor_timeout:
            return None
        return sample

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
        oldest = stamp - self._ns.sensor_timeout
        picked: list[Sample | None] = []
        append = picked.append
        # ``_latest_at`` of each input, inlined (eight calls per step).
        for name, buffer, expected in self._step_inputs:
            while len(buffer) > 1 and buffer[1].stamp_ns <= stamp:
                buffer.popleft()
            if buffer:
                sample = buffer[0]
                if oldest <= sample.stamp_ns <= stamp:
                    append(sample)
                    continue
            if expected:
                stale.append(name)
            append(None)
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
            {"signals": signals, "stale_inputs": tuple(stale), "restarted": restarted},
        )
