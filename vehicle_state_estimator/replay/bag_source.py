"""Read the messages a replay needs from a rosbag2 bag (directory, .mcap or .db3).

Indexed .mcap files are read by ``mcap_reader`` (bulk, ~10x faster; same messages
in the same order); directories, .db3 and unusual .mcap files by rosbags' Reader.

Only the topics the pipeline and the report need are decoded (decoding is the
costly part of a replay). Every failure is a ``BagError`` whose message names the
file and, where it applies, the topic.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from vehicle_state_estimator.replay.cdr_bulk import message_values
from vehicle_state_estimator.replay.cdr_fields import decode
from vehicle_state_estimator.replay.mcap_reader import read_mcap, read_mcap_split

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class BagError(RuntimeError):
    """A bag cannot be replayed (missing, empty, corrupt, or without a needed topic)."""


class TopicError(BagError):
    """Needed topics are not in the bag, or have another type.

    Attributes:
        missing: (topic looked for, the bag's other topics of its type, sorted) of each.
    """

    def __init__(self, text: str, missing: list[tuple[str, list[str]]]) -> None:
        super().__init__(text)
        self.missing = missing


def not_a_bag_directory(path: Path) -> str:
    """Why the directory ``path`` is not a rosbag2 bag ("" when it has its metadata.yaml).

    rosbags says "Expected metadata file '<the directory>' does not exist", naming the
    directory instead of the file it looked for; this names the missing metadata.yaml
    and, when the directory holds storage files, the way to read one of them.
    """
    if not path.is_dir() or (path / "metadata.yaml").exists():
        return ""
    text = f"{path}: not a rosbag2 directory (no metadata.yaml) and not an .mcap/.db3 file"
    try:
        storage = sorted(p.name for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
    except OSError:
        storage = []
    if storage:
        more = ", ..." if len(storage) > 3 else ""
        which = "that file" if len(storage) == 1 else "one of those files"
        text += f" (it holds {', '.join(storage[:3])}{more}: pass {which} instead)"
    return text


def damage_hint(path: Path, error: Exception) -> str:
    """What recovers a damaged storage file that rosbags refused ("" if not recognised).

    An MCAP cut off while recording has no summary and end magic; an SQLite file cut
    off or damaged is "malformed".
    """
    text = str(error).lower()
    kind = path.suffix if path.is_file() else ""
    if not kind:  # a bag directory: the storage its files have
        kind = next((f.suffix for f in sorted(path.glob("*")) if f.suffix in (".mcap", ".db3")), "")
    if kind == ".mcap" and ("end magic" in text or "unpack" in text or "end of file" in text):
        return (
            "; the file ends early or is damaged (a recording cut off?): the mcap CLI's "
            "`mcap recover IN.mcap -o OUT.mcap` rebuilds its complete chunks"
        )
    if kind == ".db3" and ("malformed" in text or "not a database" in text):
        return (
            "; the SQLite file is damaged (a recording cut off?): `sqlite3 IN.db3 .recover "
            "| sqlite3 OUT.db3` keeps what is readable (then `ros2 bag reindex` writes its "
            "metadata.yaml)"
        )
    return ""


def one_line(error: BaseException) -> str:
    """``error``'s text on one line.

    A YAML parser's caret dump of a broken metadata.yaml ("while parsing ... in
    "<unicode string>", line 3, column 1: ... ^") keeps its first two lines and the
    position.
    """
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if len(lines) <= 1:
        return lines[0] if lines else type(error).__name__
    where = next((line for line in lines if line.startswith("in ") and ", line " in line), "")
    position = where[where.index(", line ") + 2 :].rstrip(":") if where else ""
    return f"{lines[0]}: {lines[1]}" + (f" ({position})" if position else "")


def open_reader(path: Path) -> Reader:
    """Open ``path`` with rosbags, turning every failure into a BagError naming the file."""
    if not path.exists():
        raise BagError(f"{path}: no such bag (file or directory)")
    problem = not_a_bag_directory(path)
    if problem:
        raise BagError(problem)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:  # rosbags raises several types for corrupt files
        raise BagError(
            f"{path}: cannot be read as a rosbag2 bag ({one_line(error)}){damage_hint(path, error)}"
        ) from error
    if reader.message_count == 0:
        reader.close()
        raise BagError(f"{path}: the bag holds no messages")
    return reader


@dataclass
class BagContents:
    """What a replay reads from a bag, with some topics as arrays (``read_contents``).

    Attributes:
        messages: (topic, decoded message) of the message topics, in log-time order.
        log_times: every topic read (in order of its first message) -> its log times
            in order, int64 ns.
        values: each value topic -> (n, fields) float64 array of its
            ``cdr_bulk.VALUE_FIELDS``, row k logged at ``log_times[topic][k]``.
        first_log_ns: log time of the first message read, ns (None: nothing read).
        last_log_ns: log time of the last message read, ns (None: nothing read).
        first_frame_ids: each message topic -> header.frame_id of its first message.
    """

    messages: list[tuple[str, Any]] = field(default_factory=list)
    log_times: dict[str, np.ndarray] = field(default_factory=dict)
    values: dict[str, np.ndarray] = field(default_factory=dict)
    first_log_ns: int | None = None
    last_log_ns: int | None = None
    first_frame_ids: dict[str, str] = field(default_factory=dict)


def read_contents(
    path: Path,
    required: Mapping[str, str],
    optional: Mapping[str, str] | None = None,
) -> BagContents:
    """The messages of ``iter_messages``, the ``optional`` topics as arrays of values.

    Each ``optional`` topic (a ``cdr_bulk.VALUE_FIELDS`` type, not in ``required``)
    is returned in ``values`` instead of ``messages``; the values and log times are
    those ``iter_messages`` yields, bit for bit.

    Raises:
        BagError: as ``iter_messages``.
    """
    as_values = {topic for topic in (optional or {}) if topic not in required}
    fast = _checked_read(path, required, optional, as_values)
    if fast is not None:
        messages, log_times, values, first, last, frames = fast
        frames = {topic: frame for topic, frame in frames.items() if topic in required}
        return BagContents(messages, log_times, values, first, last, frames)
    contents = BagContents(first_frame_ids=first_frame_ids(path, required))
    times: dict[str, list[int]] = {}
    rows: dict[str, list[tuple[float, ...]]] = {}
    types = {**(optional or {}), **required}
    messages = contents.messages
    for topic, log_time, message in iter_messages(path, required, optional):
        if contents.first_log_ns is None:
            contents.first_log_ns = log_time
        contents.last_log_ns = log_time
        times.setdefault(topic, []).append(log_time)
        if topic in as_values:
            rows.setdefault(topic, []).append(message_values(message, types[topic]))
        else:
            messages.append((topic, message))
    contents.log_times = {t: np.asarray(v, dtype=np.int64) for t, v in times.items()}
    contents.values = {t: np.asarray(v, dtype=np.float64) for t, v in rows.items()}
    return contents


def _checked_read(
    path: Path,
    required: Mapping[str, str],
    optional: Mapping[str, str] | None,
    as_values: Collection[str],
) -> Any:
    """``read_mcap_split`` of an .mcap after the checks of ``iter_messages`` (None: fall back)."""
    if path.suffix != ".mcap":
        return None
    reader = open_reader(path)
    try:
        wanted = wanted_topics(path, reader, required, optional)
        try:
            return read_mcap_split(reader, path, wanted, as_values)
        except Exception as error:
            raise BagError(f"{path}: corrupt data while reading ({error})") from error
    finally:
        reader.close()


def wanted_topics(
    path: Path, reader: Reader, required: Mapping[str, str], optional: Mapping[str, str] | None
) -> dict[str, str]:
    """Topic -> type to read: all ``required`` (checked) and the ``optional`` present."""
    available = {c.topic: c.msgtype for c in reader.connections}
    taken = {*required, *(optional or {})}  # the other inputs' and the truth's topics
    problems, missing, offered = [], [], {}
    for topic, msgtype in required.items():
        if available.get(topic) == msgtype:
            continue
        same_type = sorted(t for t, kind in available.items() if kind == msgtype and t not in taken)
        if topic not in available:
            problems.append(f"topic {topic} ({msgtype}) is not in the bag")
        else:
            problems.append(f"topic {topic} has type {available[topic]}, expected {msgtype}")
        missing.append((topic, same_type))
        offered[msgtype] = same_type
    if problems:
        has = "; ".join(
            f"{kind} on {', '.join(topics)}" if topics else f"no other {kind} topic"
            for kind, topics in offered.items()
        )
        if len(missing) == len(required):  # none of the inputs: say what the bag holds
            has += "; its topics: " + _listed(available)
        raise TopicError(f"{path}: {'; '.join(problems)} (the bag has {has})", missing)
    wanted = dict(required)
    for topic, msgtype in (optional or {}).items():
        if available.get(topic) == msgtype:
            wanted[topic] = msgtype
    return wanted


LISTED_TOPICS = 8
"""Topics a message lists at most (``_listed``)."""


def _listed(available: Mapping[str, str]) -> str:
    """'topic (type), ...' of a bag's topics, at most ``LISTED_TOPICS`` of them."""
    if not available:
        return "none"
    shown = [f"{topic} ({kind})" for topic, kind in sorted(available.items())]
    rest = len(shown) - LISTED_TOPICS
    return ", ".join(shown[:LISTED_TOPICS]) + (f" and {rest} more" if rest > 0 else "")


def iter_messages(
    path: Path,
    required: Mapping[str, str],
    optional: Mapping[str, str] | None = None,
) -> Iterator[tuple[str, int, Any]]:
    """Decoded messages of the wanted topics, in log-time order: (topic, log time ns, message).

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
    reader = open_reader(path)
    try:
        wanted = wanted_topics(path, reader, required, optional)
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


def first_frame_ids(path: Path, topics: Collection[str]) -> dict[str, str]:
    """Topic -> the header.frame_id of its first message, for the ``topics`` in the bag.

    Reads from the start until every topic has shown one message (fully deserialised),
    so a bag costs its first chunk or so. A message without a header is left out.
    """
    found: dict[str, str] = {}
    seen: set[str] = set()
    reader = open_reader(path)
    try:
        connections = [c for c in reader.connections if c.topic in topics]
        wanted = {c.topic for c in connections}
        for connection, _, raw in reader.messages(connections=connections):
            if connection.topic in seen:
                continue
            seen.add(connection.topic)
            try:
                message = _TYPESTORE.deserialize_cdr(raw, connection.msgtype)
                found[connection.topic] = str(message.header.frame_id)
            except Exception:  # noqa: BLE001, S112 - a message it cannot read says no frame
                pass
            if seen == wanted:
                break
    finally:
        reader.close()
    return found


def message_count(path: Path, topics: Mapping[str, str]) -> int:
    """Number of messages on ``topics`` (for the progress bar)."""
    reader = open_reader(path)
    try:
        return sum(c.msgcount for c in reader.connections if c.topic in topics)
    finally:
        reader.close()
