"""The step assembler on arrays, compiled: input messages in log order -> estimator steps.

``assemble`` is ``StepAssembler.add`` message after message and its ``flush`` at the
end (the policy of ``step_assembler``: one step per trigger stamp, released once
every expected input has a sample stamped at or after it or a sample more than
``sync_window`` later arrived; each input's newest sample at or before the step;
dt the trigger stamp difference, the nominal sample time at the first step), for
streams without faults. It refuses (returns a negative code; the bag is then
replayed message by message, which handles them) whatever would make the
assembler or the pipeline leave that plain path: a stamp not after its input's
previous one or closer than ``min_interval_fraction`` of its period, a stamp
ahead of the others by more than the tolerance, an implausible steering move, a
trigger gap beyond ``max_step_dt`` (a restart) or beyond ``GAP_FACTOR`` nominal
steps (predicted through), a stale input at a step, an input ahead of its
steps by ``BUFFER_SAMPLES``. The integer stamp arithmetic and the float
expressions are those of the assembler, so the steps carry the same numbers.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.step_assembler import (
    ALL_INPUTS,
    BUFFER_SAMPLES,
    STEERING,
    TWIST,
    VELOCITY_SENSOR,
    WHEEL_INPUTS,
)

REFUSALS: dict[int, str] = {
    -1: "a stamp not after its input's previous one",
    -2: "two stamps of an input closer than min_interval_fraction of its period",
    -3: "a stamp ahead of the other inputs",
    -4: "a steering move beyond max_steer_rate",
    -5: "a trigger gap beyond max_step_dt (timing restarts)",
    -6: "a trigger gap predicted through (dt > 1.5 nominal steps)",
    -7: "an input stale at a step",
    -8: "an input ahead of its steps by more than the assembler buffers",
}
"""``assemble``'s negative codes: why the bag leaves the compiled path."""

STEER_ID = ALL_INPUTS.index(STEERING)
TWIST_ID = ALL_INPUTS.index(TWIST)
VELOCITY_ID = ALL_INPUTS.index(VELOCITY_SENSOR)
WHEEL_IDS = tuple(ALL_INPUTS.index(name) for name in WHEEL_INPUTS)


@numba.njit(cache=True, nogil=True)
def _pick(
    i: int, stamp: int, order: np.ndarray, first: np.ndarray, arrived: np.ndarray,
    head: np.ndarray, stamp_ns: np.ndarray, fresh: np.ndarray,
) -> int:  # fmt: skip
    """Message index of input ``i``'s newest sample at or before ``stamp``; -1 if stale."""
    base = first[i]
    h = head[i]
    while h + 1 < arrived[i] and stamp_ns[order[base + h + 1]] <= stamp:
        h += 1
    head[i] = h
    if arrived[i] == 0:
        return -1
    m = order[base + h]
    if stamp - fresh[i] <= stamp_ns[m] <= stamp:
        return m
    return -1


@numba.njit(cache=True, nogil=True)
def assemble(
    input_id: np.ndarray,
    stamp_ns: np.ndarray,
    value: np.ndarray,
    expected: np.ndarray,
    trigger: int,
    ahead_ns: int,
    sync_ns: int,
    max_step_ns: int,
    min_interval_ns: np.ndarray,
    fresh_ns: np.ndarray,
    max_steer_rate: float,
    steer_tolerance: float,
    nominal_dt: float,
    gap_dt: float,
    step_stamp: np.ndarray,
    step_value: np.ndarray,
) -> int:
    """Steps of the messages (module docstring); returns their number or a REFUSALS code.

    Args:
        input_id: index in ``ALL_INPUTS`` of each message (log order).
        stamp_ns: header stamp of each message, ns.
        value: (messages, 4) its adapter's numbers (``input_columns``).
        expected: per input, a step waits for it.
        trigger: the trigger input's index.
        ahead_ns: the ``stamp_ahead`` tolerance, ns.
        sync_ns: ``sync_window``, ns.
        max_step_ns: ``max_step_dt``, ns.
        min_interval_ns: per input, the ``too_close`` interval, ns.
        fresh_ns: per input, the age beyond which a sample is stale, ns.
        max_steer_rate: rad/s (0: no steering plausibility check).
        steer_tolerance: rad.
        nominal_dt: dt of the first step, s.
        gap_dt: dt beyond which the pipeline predicts through, s.
        step_stamp: out, per step its stamp, ns.
        step_value: out, (steps, 8) per step and input the message index used (-1: none).
    """
    n_inputs = expected.shape[0]
    count = np.zeros(n_inputs, dtype=np.int64)
    for m in range(input_id.shape[0]):
        count[input_id[m]] += 1
    first = np.zeros(n_inputs, dtype=np.int64)
    for i in range(1, n_inputs):
        first[i] = first[i - 1] + count[i - 1]
    order = np.empty(input_id.shape[0], dtype=np.int64)  # message indices grouped by input
    arrived = np.zeros(n_inputs, dtype=np.int64)
    for m in range(input_id.shape[0]):
        i = input_id[m]
        order[first[i] + arrived[i]] = m
        arrived[i] += 1
    arrived[:] = 0
    head = np.zeros(n_inputs, dtype=np.int64)
    last = np.full(n_inputs, -1, dtype=np.int64)
    n_expected = 0
    for i in range(n_inputs):
        if expected[i]:
            n_expected += 1
    pending = np.empty(count[trigger], dtype=np.int64)
    p_head = 0
    p_tail = 0
    newest = -1
    steer_ok = -1
    last_step = -1
    steps = 0
    total = input_id.shape[0]
    for m in range(total + 1):
        if m < total:
            i = input_id[m]
            t = stamp_ns[m]
            previous = last[i]
            if previous >= 0 and t <= previous:
                return -1
            if previous >= 0 and t - previous < min_interval_ns[i]:
                return -2
            if newest >= 0 and t > newest + ahead_ns:
                return -3
            if i == STEER_ID and max_steer_rate > 0.0:
                if steer_ok >= 0 and t > stamp_ns[steer_ok]:
                    allowed = (
                        max_steer_rate * float(t - stamp_ns[steer_ok]) * 1e-9 + steer_tolerance
                    )
                    moved = 0.0
                    for j in range(4):
                        moved = max(moved, abs(value[m, j] - value[steer_ok, j]))
                    if moved > allowed:
                        return -4
                steer_ok = m
            last[i] = t
            arrived[i] += 1
            if arrived[i] - head[i] > BUFFER_SAMPLES - 1:
                return -8
            if i == trigger:
                pending[p_tail] = m
                p_tail += 1
            if t > newest:
                newest = t
        while p_head < p_tail:
            stamp = stamp_ns[pending[p_head]]
            if m < total and not newest > stamp + sync_ns:
                ready = 0
                for e in range(n_inputs):
                    if expected[e] and last[e] >= stamp:
                        ready += 1
                if ready < n_expected:
                    break
            if last_step < 0:
                dt = nominal_dt
            else:
                gap = stamp - last_step
                if gap > max_step_ns:
                    return -5
                dt = float(gap) * 1e-9
                if dt > gap_dt:
                    return -6
            last_step = stamp
            for e in range(n_inputs):
                picked = _pick(e, stamp, order, first, arrived, head, stamp_ns, fresh_ns)
                if picked < 0 and expected[e]:
                    return -7
                step_value[steps, e] = picked
            step_stamp[steps] = stamp
            steps += 1
            p_head += 1
    return steps


def step_columns(value: np.ndarray, picked: np.ndarray) -> dict[str, np.ndarray]:
    """``StepArrays`` signal columns (all but dt) of the steps ``assemble`` picked."""
    n = picked.shape[0]

    def column(input_index: int, j: int) -> np.ndarray:
        index = picked[:, input_index]
        out = np.full(n, math.nan)
        have = index >= 0
        out[have] = value[index[have], j]
        return out

    imu = ALL_INPUTS.index("imu")
    return {
        "speed": column(TWIST_ID, 0),
        "yaw_rate": column(imu, 0),
        "sensor_vx": column(VELOCITY_ID, 0),
        "sensor_vy": column(VELOCITY_ID, 1),
        "steer": np.stack([column(STEER_ID, j) for j in range(4)], axis=1),
        "fx": np.stack([column(w, 0) for w in WHEEL_IDS], axis=1),
        "fy": np.stack([column(w, 1) for w in WHEEL_IDS], axis=1),
        "fz": np.stack([column(w, 2) for w in WHEEL_IDS], axis=1),
    }
