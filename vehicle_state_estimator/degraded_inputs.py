"""Degraded-input policy of the step assembler: what stands in for a stale input.

At a step, an expected input without a fresh sample is stale; what may stand in:

* A wheel: its last Fx stays an input of the model (0 if never seen: rolling freely);
  its Fy/Fz measurement rows are dropped (``HeldForce``).
* A ``hold_inputs`` input (steering; the bicycle's speed): its last good value for at
  most ``max_step_dt`` after its stamp; beyond that it is NaN and the estimator holds.
* A refused message (``Refused`` in the input's buffer) makes the input stale from its
  stamp on; the last good sample before it is what may stand in.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from msg_adapters.samples import Sample, WheelForceSample
from vehicle_state_estimator.step_timing import WHEEL_INPUTS


@dataclass(slots=True)
class Refused:
    """Buffer marker: a refused message at ``stamp_ns``; the input is stale from there on.

    ``last`` is the newest good sample before it (for the substitution policy).
    """

    stamp_ns: int
    last: Sample | None


@dataclass(slots=True)
class HeldForce:
    """A stale wheel's last Fx, N (an input of the model); its Fy/Fz rows are dropped."""

    fx: float


_WHEEL_SET = frozenset(WHEEL_INPUTS)

StepInput = tuple[str, "deque[Sample]", bool, int]
"""(input name, its buffer, expected?, freshness timeout in ns), in step order."""


def substitute(
    stamp: int,
    picked: list[Sample | None],
    stale: Sequence[str],
    step_inputs: Sequence[StepInput],
    hold_ns: int,
    hold_inputs: tuple[str, ...],
) -> tuple[str, ...]:
    """Put the last good value of ``stale`` inputs into ``picked`` where the policy allows.

    Args:
        stamp: the step's stamp, ns.
        picked: the step's sample per input in ``step_inputs`` order (None: stale);
            changed in place.
        stale: the expected inputs without a fresh sample.
        step_inputs: the assembler's inputs in step order (buffer front: the newest
            sample at or before the step).
        hold_ns: longest time a ``hold_inputs`` value stands in, ns (``max_step_dt``).
        hold_inputs: inputs whose last value may stand in.

    Returns:
        The inputs that now have a stand-in.
    """
    done: list[str] = []
    for k, (name, buffer, _, _) in enumerate(step_inputs):
        if picked[k] is not None or name not in stale:
            continue
        last: Sample | None = buffer[0] if buffer else None
        if type(last) is Refused:
            last = last.last  # type: ignore[union-attr]
        if last is None or last.stamp_ns > stamp:
            if name in _WHEEL_SET:  # never seen (or only refused): assume rolling freely
                picked[k] = HeldForce(0.0)  # type: ignore[assignment]
                done.append(name)
            continue
        if type(last) is WheelForceSample:
            picked[k] = HeldForce(last.fx)  # type: ignore[assignment]
        elif name in hold_inputs and stamp - last.stamp_ns <= hold_ns:
            picked[k] = last
        else:
            continue
        done.append(name)
    return tuple(done)


def last_good_stamps(
    stamp: int, stale: Sequence[str], step_inputs: Sequence[StepInput]
) -> tuple[int | None, ...]:
    """Per ``stale`` input, the stamp of its newest good sample at or before ``stamp``, ns.

    None when it has none (never seen, or only later samples buffered). The input's
    newest received stamp is not its age at this step: a step released late, when the
    input is already back, would look fresh.
    """
    buffers = {name: buffer for name, buffer, _, _ in step_inputs}
    stamps: list[int | None] = []
    for name in stale:
        buffer = buffers[name]
        last: Sample | None = buffer[0] if buffer else None
        if type(last) is Refused:
            last = last.last  # type: ignore[union-attr]
        stamps.append(last.stamp_ns if last is not None and last.stamp_ns <= stamp else None)
    return tuple(stamps)
