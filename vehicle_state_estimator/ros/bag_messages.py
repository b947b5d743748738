"""Recorded messages of a bag: reading them in log-time order, and their rclpy types.

A bag is a rosbag2 directory, a single ``.mcap`` or a single ``.db3`` file, read with
``rosbags``. A message stays its recorded CDR bytes (``BagMessage.data``), so a player
can publish it without deserialising; ``to_rclpy`` makes an rclpy object of it.

A bag that cannot be read (missing, not a bag, corrupt, truncated, empty) is a
``BagError`` naming the file and the reason, as in ``vse-replay``.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message

from vehicle_state_estimator.replay.bag_source import BagError, open_reader


@dataclass(frozen=True)
class BagMessage:
    """One recorded message.

    Attributes:
        topic: topic name.
        msgtype: ROS type name, e.g. ``sensor_msgs/msg/Imu``.
        log_time_ns: recording (log) time, ns since the epoch.
        data: the serialized CDR bytes, encapsulation header included.
    """

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


def bag_topics(path: str | Path) -> dict[str, str]:
    """Topic -> message type of every connection of the bag at ``path``.

    Raises:
        BagError: the bag is missing, unreadable or holds no messages (named).
    """
    reader = open_reader(Path(path))
    try:
        return {c.topic: c.msgtype for c in reader.connections}
    finally:
        reader.close()


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """The bag's messages in log-time order, optionally only those of ``topics``.

    Raises:
        BagError: the bag is missing, unreadable, holds no messages, or its data is
            corrupt where it is read (the file and the reason named).
        ValueError: a connection is not CDR-encoded.
    """
    wanted = None if topics is None else set(topics)
    path = Path(path)
    reader = open_reader(path)
    try:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for c in connections:
            encoding = getattr(c.ext, "serialization_format", "cdr")
            if encoding != "cdr":
                raise ValueError(f"{c.topic}: message encoding {encoding!r} is not CDR")
        if not connections:
            return
        records = reader.messages(connections=connections)
        while True:
            try:
                connection, timestamp, raw = next(records)
            except StopIteration:
                return
            except Exception as error:  # rosbags raises several types for corrupt data
                raise BagError(f"{path}: corrupt data while reading ({error})") from error
            yield BagMessage(connection.topic, connection.msgtype, int(timestamp), bytes(raw))
    finally:
        reader.close()


def message_class(msgtype: str) -> type:
    """Rclpy message class of a ROS type name (``pkg/msg/Name`` or ``pkg/Name``).

    Raises:
        ValueError: the type's Python package is not installed.
    """
    parts = msgtype.split("/")
    package, name = parts[0], parts[-1]
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"message type {msgtype!r} is not available: {error}") from None


def to_rclpy(message: BagMessage) -> Any:
    """A recorded message as an rclpy message object (for in-process consumers)."""
    return deserialize_message(message.data, message_class(message.msgtype))


def time_from_ns(stamp_ns: int) -> Time:
    """Ns since the epoch -> builtin_interfaces/Time."""
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
