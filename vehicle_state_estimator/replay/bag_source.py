"""Read the messages a replay needs from a rosbag2 bag (directory, .mcap or .db3).

Indexed .mcap files are read by ``mcap_reader`` (bulk, ~10x faster; same messages
in the same order); directories, .db3 and unusual .mcap files by rosbags' Reader.

Only the topics the pipeline and the report need are decoded (decoding is the
costly part of a replay). Every failure is a ``BagError`` whose message names the
file and, where it applies, the topic.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader

from vehicle_state_estimator.replay.cdr_fields import decode
from vehicle_state_estimator.replay.mcap_reader import read_mcap


class BagError(RuntimeError):
    """A bag cannot be replayed (missing, empty, corrupt, or without a needed topic)."""


@dataclass(frozen=True)
class BagMessage:
    """One decoded message with its bag log time (ns) and topic."""

    topic: str
    log_time_ns: int
    message: Any


def open_reader(path: Path) -> Reader:
    """Open ``path`` with rosbags, turning every failure into a BagError naming the file."""
    if not path.exists():
        raise BagError(f"{path}: no such bag (file or directory)")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:  # rosbags raises several types for corrupt files
        raise BagError(f"{path}: cannot be read as a rosbag2 bag ({error})") from error
    if reader.message_count == 0:
        reader.close()
        raise BagError(f"{path}: the bag holds no messages")
    return reader


def bag_topics(path: Path) -> dict[str, str]:
    """Topic -> message type of the bag at ``path``."""
    reader = open_reader(path)
    try:
        return {c.topic: c.msgtype for c in reader.connections}
    finally:
        reader.close()


def read_messages(
    path: Path,
    required: Mapping[str, str],
    optional: Mapping[str, str] | None = None,
) -> Iterator[BagMessage]:
    """Decoded messages of the wanted topics, in log-time order.

    Known input and truth types are decoded to just the fields the estimator and
    the report read (``cdr_fields``); others are fully deserialised.

    Args:
        path: the bag.
        required: topic -> expected message type; a missing topic or another type is
            a BagError naming both.
        optional: topic -> type of topics read when present (ground truth).

    Raises:
        BagError: see above, or a message that cannot be decoded.
    """
    for topic, log_time, message in iter_messages(path, required, optional):
        yield BagMessage(topic, log_time, message)


def iter_messages(
    path: Path,
    required: Mapping[str, str],
    optional: Mapping[str, str] | None = None,
) -> Iterator[tuple[str, int, Any]]:
    """``read_messages`` as plain (topic, log time ns, decoded message) tuples (the replay loop)."""
    reader = open_reader(path)
    try:
        available = {c.topic: c.msgtype for c in reader.connections}
        for topic, msgtype in required.items():
            if topic not in available:
                raise BagError(f"{path}: topic {topic} ({msgtype}) is not in the bag")
            if available[topic] != msgtype:
                raise BagError(
                    f"{path}: topic {topic} has type {available[topic]}, expected {msgtype}"
                )
        wanted = dict(required)
        for topic, msgtype in (optional or {}).items():
            if available.get(topic) == msgtype:
                wanted[topic] = msgtype
        connections = [c for c in reader.connections if c.topic in wanted]
        try:
            fast = read_mcap(reader, path, wanted) if path.suffix == ".mcap" else None
        except Exception as error:
            raise BagError(f"{path}: corrupt data while reading ({error})") from error
        if fast is not None:
            yield from fast
            return
        try:
            for connection, log_time, raw in reader.messages(connections=connections):
                yield connection.topic, log_time, decode(raw, connection.msgtype)
        except BagError:
            raise
        except Exception as error:
            raise BagError(f"{path}: corrupt data while reading ({error})") from error
    finally:
        reader.close()


def message_count(path: Path, topics: Mapping[str, str]) -> int:
    """Number of messages on ``topics`` (for the progress bar)."""
    reader = open_reader(path)
    try:
        return sum(c.msgcount for c in reader.connections if c.topic in topics)
    finally:
        reader.close()
