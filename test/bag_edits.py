"""Edited copies of a sample bag for the batch tests (faults, late and early streams)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader

from vehicle_state_estimator.bag_writer import TYPESTORE, BagWriter

Change = Callable[[str, float, Any], "tuple[int, Any] | None"]
"""(topic, time since the first message s, message) -> (log-time shift ns, message) or None
(dropped); the message may be changed in place."""


def rewrite(
    source: Path,
    target: Path,
    seconds: float,
    change: Change,
    rename: Callable[[str], str] = str,
) -> None:
    """The first ``seconds`` of ``source`` through ``change``, written in log-time order.

    ``rename``: the topic each message is written to, from the topic it was read from.
    """
    records = []
    with Reader(source) as reader:
        start = None
        for connection, log_time, raw in reader.messages():
            start = log_time if start is None else start
            t = (log_time - start) * 1e-9
            if t > seconds:
                break
            message = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
            changed = change(connection.topic, t, message)
            if changed is not None:
                topic = rename(connection.topic)
                records.append((log_time + changed[0], len(records), topic, changed[1]))
    with BagWriter(target) as writer:
        for log_time, _, topic, message in sorted(records):
            writer.write(topic, log_time, message)


def shift_stamp(message: Any, ns: int) -> None:
    """Move the message's header stamp by ``ns``."""
    total = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec + ns
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(total, 1_000_000_000)
