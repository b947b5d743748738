"""What ``vse-replay`` says of a bag's refused messages and unpublished steps.

The pipeline counts every refused message by input and reason, and every step it
did not publish as valid by reason (REPORT.json ``rejected``, ``invalid``,
``degraded``). A bag whose stamps, units or topics are wrong shows there first,
while its table row can look plausible: these notes put the counts, the first
refusal's detail and what to check on stderr, and say when a bag gave no estimate
at all (``vse-replay`` then fails). Also said: truth on another clock than the inputs,
inputs in another frame than their ``frames.*`` parameter, and inputs logged at
another rate than their ``expected_rate.*``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from vehicle_state_estimator.parameters import FRAME_PARAMETERS
from vehicle_state_estimator.robustness import RATE_PARAMETER, rate_band

NOTE_ABOVE = 0.01
"""An input's refused share, or the steps' invalid or degraded share, above this is said."""

REASON_HINTS: dict[str, str] = {
    "bad_stamp": "every message is timed by its header stamp: the recorder must fill it",
    "stamp_not_increasing": (
        "its header stamps repeat or go back (jitter, or two publishers on the topic)"
    ),
    "too_close": (
        "its stamps come closer than min_interval_fraction of the period of "
        "expected_rate (jitter, or a faster rate than expected)"
    ),
    "stamp_ahead": "its stamps run ahead of the other inputs' (another clock?)",
    "time_jump_pending": "its stamps jump away from the other inputs' (another clock?)",
    "out_of_range": "values beyond the limits.* bounds: check the units (m/s, rad, N)",
    "steer_implausible": (
        "steer changes faster than max_steer_rate allows: check the units (rad) and the topic"
    ),
    "non_finite": "NaN or infinite values",
    "frozen": "the same values again and again (a frozen sensor; frozen_input_time)",
    "malformed": "messages that are not of the expected layout",
}
"""Reason code of a refused message -> what to check."""


def _share(count: int, total: int) -> str:
    return f"{count}/{total} ({100.0 * count / total:.0f} %)" if total else str(count)


def _hint(name: str, reason: str) -> str:
    if name == "steering" and reason in ("out_of_range", "steer_implausible"):
        return (
            "the steering's JointState positions are road-wheel angles in rad (degrees? a "
            "steering-wheel angle? steering.mode)"
        )
    return REASON_HINTS.get(reason, "")


def refused_notes(report: Mapping[str, Any]) -> list[str]:
    """What the inputs with more than ``NOTE_ABOVE`` of their messages refused were refused for.

    Inputs refused mostly for the same reason share one line, which quotes the first
    of them's first refusal; an input that gave no message at all is said too.
    """
    received: Mapping[str, int] = report.get("received", {})
    rejected: Mapping[str, Mapping[str, int]] = report.get("rejected", {})
    details: Mapping[str, Mapping[str, str]] = report.get("first_rejection", {})
    silent = [name for name, count in received.items() if count == 0]
    by_reason: dict[str, list[tuple[str, int, int]]] = {}
    for name, count in received.items():
        reasons = rejected.get(name, {})
        refused = sum(reasons.values())
        if count and refused > NOTE_ABOVE * count:
            top = max(reasons.items(), key=lambda item: item[1])[0]
            by_reason.setdefault(top, []).append((name, refused, count))
    notes = [f"{', '.join(silent)}: no message at all"] if silent else []
    for reason, inputs in by_reason.items():
        first = inputs[0][0]
        shares = ", ".join(f"{name} {_share(refused, count)}" for name, refused, count in inputs)
        detail = details.get(first, {}).get(reason, "")
        hint = _hint(first, reason)
        notes.append(
            f"messages refused, mostly as {reason}: {shares}"
            + (f" (first: {detail})" if detail else "")
            + (f": {hint}" if hint else "")
        )
    return notes


def step_notes(report: Mapping[str, Any]) -> list[str]:
    """The invalid and degraded steps when more than ``NOTE_ABOVE`` of the steps, or none."""
    steps = int(report.get("steps", 0))
    notes = []
    for kind, published in (("invalid", "not published"), ("degraded", "published degraded")):
        count = int(report.get(f"{kind}_steps", 0))
        if not (steps and count > NOTE_ABOVE * steps):
            continue
        reasons = sorted(report.get(kind, {}).items(), key=lambda item: -item[1])[:3]
        said = "; ".join(f"{reason} ({n})" for reason, n in reasons)
        late = [r.removesuffix(" missing") for r, _ in reasons if _arrives_late(r, report)]
        hint = (
            f" ({', '.join(late)}: messages arrive, but not by the steps' stamps: late, in "
            "bursts, or slower than expected_rate? sync_window waits longer for them, "
            "input_hold_time holds the last value longer, expected_rate.* is how often they "
            "come)"
            if late
            else ""
        )
        notes.append(f"{_share(count, steps)} steps {kind} ({published}): {said}{hint}")
    return notes


def _arrives_late(reason: str, report: Mapping[str, Any]) -> bool:
    """``reason`` is "<input> missing" of an input that sent messages, mostly accepted."""
    name = reason.removesuffix(" missing")
    if name == reason:
        return False
    received = report.get("received", {}).get(name, 0)
    refused = sum(report.get("rejected", {}).get(name, {}).values())
    return received > 0 and refused <= NOTE_ABOVE * received


CLOCK_SPREAD_S = 0.5
"""Inputs whose header stamps lie this much further from the log times than the others'."""


def clock_notes(report: Mapping[str, Any]) -> list[str]:
    """The inputs stamped on another clock than the rest, or none.

    ``stamp_minus_log_time_s`` (``run.stamp_offsets``): the recorder logs every message
    within milliseconds of its stamp, so an input whose offset lies ``CLOCK_SPREAD_S``
    or more from the median of all is on its own clock; the steps pair the inputs by
    header stamp, so such an input is stale or missing at every step.
    """
    offsets: Mapping[str, float] = report.get("stamp_minus_log_time_s", {})
    if len(offsets) < 2:
        return []
    middle = float(sorted(offsets.values())[len(offsets) // 2])
    off = {name: value for name, value in offsets.items() if abs(value - middle) >= CLOCK_SPREAD_S}
    if not off:
        return []
    said = ", ".join(f"{name} {value - middle:+.3f} s" for name, value in off.items())
    return [
        f"header stamps on another clock than the other inputs' (against the bag's log "
        f"times): {said}; every input must be stamped by one clock"
    ]


def health_note(report: Mapping[str, Any]) -> str:
    """The bag's refused messages and unpublished steps in one note ("" if nothing to say)."""
    parts = clock_notes(report) + refused_notes(report) + step_notes(report)
    return f"{report['bag']}: " + "; ".join(parts) if parts else ""


def no_estimate_error(report: Mapping[str, Any]) -> str:
    """Why the bag gave no estimate, or "" when it gave at least one."""
    if int(report.get("valid_steps", 0)) + int(report.get("degraded_steps", 0)) > 0:
        return ""
    steps = int(report.get("steps", 0))
    why = "; ".join(clock_notes(report) + refused_notes(report) + step_notes(report))
    return f"{report['bag']}: no estimate: {steps} filter steps, none published" + (
        f" ({why})" if why else ""
    )


def truth_note(report: Mapping[str, Any]) -> str:
    """A bag with ground truth whose stamps meet no estimate ("" otherwise)."""
    published = int(report.get("valid_steps", 0)) + int(report.get("degraded_steps", 0))
    if report.get("sideslip_samples", 1) or not published:
        return ""
    return (
        f"{report['bag']}: its ground truth and the estimates do not overlap in time, so "
        "nothing is scored: the inputs' header stamps and the truth's are on different "
        "clocks"
    )


def frame_note(report: Mapping[str, Any], expected: Mapping[str, str]) -> str:
    """The inputs whose first message is in another frame than ``expected`` ("" if none).

    ``expected``: input name -> the header.frame_id of its frames.* parameter (the
    checked ones). As in the node, such messages are used as if they were in the
    expected frame (nothing is transformed); the node counts every one, the replay
    reads each input's first (REPORT.json ``first_frame_id``).
    """
    frames: Mapping[str, str] = report.get("first_frame_id", {})
    off = [
        f"{name} {frame!r} (expected {expected[name]!r}, {FRAME_PARAMETERS[name]})"
        for name, frame in frames.items()
        if name in expected and frame != expected[name]
    ]
    if not off:
        return ""
    return (
        f"{report['bag']}: header.frame_id of the first message: {', '.join(off)}; used as "
        "if in the expected frame (not transformed): set the frames.* parameter to the "
        "log's frame once it is the one meant ('' checks nothing)"
    )


def rate_note(
    report: Mapping[str, Any], expected_rates: Mapping[str, float], tolerance: float
) -> str:
    """The inputs logged at a rate outside ``expected_rate * (1 +- tolerance)`` ("" if none).

    An input's rate is its messages over the bag's message-time span (REPORT.json
    ``received`` / ``duration_s``), Hz; ``expected_rates``: input -> its
    ``expected_rate.*``, Hz (``RobustnessSettings.expected_rates``). Inputs that share a
    parameter (the four wheels) are said once. The live node's diagnostics show such an
    input at WARN for its rate, and an input slower than expected goes stale between
    its samples (2.5 of its expected periods) unless the trigger is as slow.
    """
    duration = float(report.get("duration_s", 0.0))
    received: Mapping[str, int] = report.get("received", {})
    if duration <= 0.0:
        return ""
    off: dict[str, str] = {}
    for name, count in received.items():
        expected = expected_rates.get(name)
        parameter = RATE_PARAMETER.get(name)
        if expected is None or parameter is None or count < 2 or parameter in off:
            continue
        rate = count / duration
        low, high = rate_band(expected, tolerance)
        if not low <= rate <= high:
            off[parameter] = f"{name} at {rate:.0f} Hz ({parameter} {expected:g} Hz)"
    if not off:
        return ""
    return (
        f"{report['bag']}: inputs at another rate than expected: {', '.join(off.values())}; "
        "set expected_rate.* to the logged rates (the node's diagnostics judge the rates "
        "by them, and a slow input counts as stale between its samples)"
    )
