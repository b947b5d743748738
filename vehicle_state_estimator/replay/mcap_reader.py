"""Fast message reading of indexed .mcap files (the replay's hot path).

rosbags' reader costs ~2 us a message in Python (a BytesIO and a tuple per record,
then a heap merge), about as much as the estimator itself at 1 kHz. This reader
uses only public interfaces: the summary section (channels, schemas, chunk
indexes) through the ``mcap`` library's reader, the chunk records as the MCAP
specification lays them out, zstandard / lz4 for decompression; and replaces the
per-message loop:

1. the chunks rosbags would read (those whose message index lists a wanted
   channel) are decompressed, CRC-checked and concatenated into one uint8 buffer;
2. a numba scan of the records of each chunk yields (channel id, log time, data
   offset, length) of the wanted Message records;
3. the messages are ordered exactly as rosbags' ``heapq.merge`` of per-chunk
   sorted streams orders them: by log time, then chunk start offset, then record
   order within the chunk (a stable sort of the chunks concatenated in file order);
4. each topic is decoded in bulk (``cdr_bulk.decode_many``).

Files this does not handle the same way rosbags does (no chunk index, chunks
without message indexes) are read by rosbags' reader instead; ``read_mcap``
returns None for them. ``test_mcap_reader`` checks that the order and bytes are
rosbags' own, on the sample bags and on files with many out-of-order chunks.
"""

from __future__ import annotations

import zlib
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lz4.frame
import numba
import numpy as np
import zstandard
from mcap.reader import make_reader

from vehicle_state_estimator.replay.cdr_bulk import decode_many, decode_values
from vehicle_state_estimator.replay.cdr_fields import frame_id

_OP_MESSAGE = 0x05
_MESSAGE_HEADER = 22  # channel_id u16, sequence u32, log_time u64, publish_time u64


@numba.njit(
    numba.int64(
        numba.types.Array(numba.uint8, 1, "C", readonly=True),
        numba.int64,
        numba.int64,
        numba.uint64,
        numba.uint64,
        numba.boolean[::1],
        numba.int64[::1],
        numba.uint64[::1],
        numba.int64[::1],
        numba.int64[::1],
        numba.int64,
    ),
    cache=True,
    nogil=True,
)
def _scan_chunk(
    buf: np.ndarray,
    begin: int,
    end: int,
    t_min: int,
    t_max: int,
    wanted: np.ndarray,
    channel: np.ndarray,
    log_time: np.ndarray,
    start: np.ndarray,
    length: np.ndarray,
    count: int,
) -> int:
    """Append the wanted Message records of ``buf[begin:end]`` to the output arrays.

    Keeps messages of a ``wanted`` channel with t_min <= log_time <= t_max (the
    chunk's index range, as rosbags filters). Returns the new count, or -1 - offset
    of the first record that is truncated or too short for a Message header.
    """
    pos = begin
    while pos < end:
        if end - pos < 9:
            return -1 - pos
        op = buf[pos]
        size = np.uint64(0)
        for k in range(8):
            size |= np.uint64(buf[pos + 1 + k]) << np.uint64(8 * k)
        record = pos + 9
        if size > np.uint64(end - record):
            return -1 - pos
        n = np.int64(size)
        if op == _OP_MESSAGE:
            if n < _MESSAGE_HEADER:
                return -1 - pos
            ch = np.int64(buf[record]) | (np.int64(buf[record + 1]) << 8)
            t = np.uint64(0)
            for k in range(8):
                t |= np.uint64(buf[record + 6 + k]) << np.uint64(8 * k)
            if wanted[ch] and t_min <= t and t <= t_max:
                channel[count] = ch
                log_time[count] = t
                start[count] = record + _MESSAGE_HEADER
                length[count] = n - _MESSAGE_HEADER
                count += 1
        pos = record + n
    return count


class McapFormatError(ValueError):
    """The chunk data of an .mcap file is truncated or corrupt (``offset`` in the chunk)."""


@dataclass(frozen=True)
class Channel:
    """One MCAP channel of a wanted topic: id, topic and ROS message type (schema name)."""

    id: int
    topic: str
    msgtype: str


def read_summary(path: Path) -> Any:
    """The file's summary section (mcap's public reader), or None without one."""
    with path.open("rb") as stream:
        return make_reader(stream).get_summary()


def _decompress(data: bytes, compression: str, size: int, crc: int) -> bytes:
    """A chunk's records: decompressed (zstd, lz4 or none) and CRC-32 checked (crc 0: none).

    Raises:
        McapFormatError: unknown compression, wrong size or CRC.
    """
    if compression == "zstd":
        out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    elif compression == "lz4":
        out = lz4.frame.decompress(data)
    elif compression == "":
        out = data
    else:
        raise McapFormatError(f"unknown chunk compression {compression!r}")
    if len(out) != size:
        raise McapFormatError(f"chunk decompresses to {len(out)} bytes, expected {size}")
    if crc and zlib.crc32(out) != crc:
        raise McapFormatError("chunk CRC mismatch")
    return out


def _scan(
    reader: Any, path: Path, wanted: Mapping[str, str]
) -> tuple[np.ndarray, list[Channel], np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(buffer, channels, channel, log time, start, length) of the wanted messages, ordered.

    ``reader`` (the opened rosbags reader) is not used: the file's own summary is
    read with mcap's public API. None when the file has no chunk index or a chunk
    without message indexes (then rosbags' reader orders the messages itself).
    """
    del reader
    summary = read_summary(path)
    if summary is None or not summary.chunk_indexes:
        return None
    chunk_indexes = summary.chunk_indexes
    if any(not chunk.message_index_offsets for chunk in chunk_indexes):
        return None
    connections = [
        Channel(c.id, c.topic, summary.schemas[c.schema_id].name)
        for c in summary.channels.values()
        if c.topic in wanted and c.schema_id in summary.schemas
    ]
    ids = {c.id for c in connections}
    if not ids or max(ids) > 0xFFFF:
        return None
    # Only the chunks whose message index lists a wanted channel (as rosbags reads them).
    chunks = sorted(
        (c for c in chunk_indexes if any(i in c.message_index_offsets for i in ids)),
        key=lambda c: c.chunk_start_offset,
    )
    data = path.read_bytes()
    parts = []
    for chunk in chunks:
        # Chunk record (MCAP spec): opcode u8, length u64, then message_start_time u64,
        # message_end_time u64, uncompressed_size u64, uncompressed_crc u32,
        # compression (u32 length + chars), records length u64, records.
        base = chunk.chunk_start_offset + 9
        crc = int.from_bytes(data[base + 24 : base + 28], "little")
        begin = base + 40 + len(chunk.compression)
        compressed = data[begin : begin + chunk.compressed_size]
        if len(compressed) != chunk.compressed_size:
            raise McapFormatError(f"chunk at offset {chunk.chunk_start_offset} is truncated")
        parts.append(_decompress(compressed, chunk.compression, chunk.uncompressed_size, crc))
    buf = np.frombuffer(b"".join(parts), dtype=np.uint8)
    wanted_mask = np.zeros(0x10000, dtype=np.bool_)
    wanted_mask[list(ids)] = True
    capacity = sum(len(p) // (9 + _MESSAGE_HEADER) + 1 for p in parts)
    channel = np.empty(capacity, dtype=np.int64)
    log_time = np.empty(capacity, dtype=np.uint64)
    start = np.empty(capacity, dtype=np.int64)
    length = np.empty(capacity, dtype=np.int64)
    count = 0
    offset = 0
    for chunk, part in zip(chunks, parts, strict=True):
        result = _scan_chunk(
            buf, offset, offset + len(part),
            np.uint64(chunk.message_start_time), np.uint64(chunk.message_end_time),
            wanted_mask, channel, log_time, start, length, count,
        )  # fmt: skip
        if result < 0:
            raise McapFormatError(
                f"corrupt record at byte {-1 - result - offset} of the chunk at file offset "
                f"{chunk.chunk_start_offset}"
            )
        count = result
        offset += len(part)
    # heapq.merge of per-chunk streams sorted by log time, ties by chunk offset (file
    # order here) then record order: a stable sort of the file-ordered concatenation.
    order = np.argsort(log_time[:count], kind="stable")
    return buf, connections, channel[order], log_time[order], start[order], length[order]


def read_mcap(
    reader: Any, path: Path, wanted: Mapping[str, str]
) -> list[tuple[str, int, Any]] | None:
    """All messages of the ``wanted`` topics of an opened rosbags reader, decoded, in order.

    Args:
        reader: an opened ``rosbags.rosbag2.Reader``.
        path: its file (read once more as a whole; bags are a few MB to a few 100 MB).
        wanted: topic -> message type to read.

    Returns:
        (topic, log time ns, decoded message) in rosbags' order, or None when the
        reader is not a single indexed .mcap file this reader handles identically.

    Raises:
        McapFormatError: a truncated or corrupt chunk (rosbags' ReaderError passes through).
    """
    scanned = _scan(reader, path, wanted)
    if scanned is None:
        return None
    buf, connections, channel, log_time, start, length = scanned
    count = len(channel)
    messages = np.empty(count, dtype=object)
    topics = np.empty(count, dtype=object)
    for connection in connections:
        where = np.flatnonzero(channel == connection.id)
        messages[where] = decode_many(buf, start[where], length[where], connection.msgtype)
        topics[where] = connection.topic
    return list(zip(topics.tolist(), log_time.tolist(), messages.tolist(), strict=True))


def read_mcap_split(
    reader: Any, path: Path, wanted: Mapping[str, str], as_values: Collection[str]
) -> (
    tuple[
        list[tuple[str, Any]],
        dict[str, np.ndarray],
        dict[str, np.ndarray],
        int | None,
        int | None,
        dict[str, str],
    ]
    | None
):
    """``read_mcap`` with the ``as_values`` topics as arrays instead of message objects.

    Args:
        reader: an opened ``rosbags.rosbag2.Reader``.
        path: its file.
        wanted: topic -> message type to read.
        as_values: topics (of a ``cdr_bulk.VALUE_FIELDS`` type) returned as values.

    Returns:
        (messages, log_times, values, first log time ns, last log time ns, frames), or
        None as for ``read_mcap``: ``messages`` are (topic, decoded message) of the other
        topics in rosbags' order; ``log_times`` maps every topic read, in order of its
        first message, to its log times (int64 ns, in order); ``values`` maps each
        ``as_values`` topic to its (n, fields) float64 ``decode_values`` array;
        ``frames`` each topic to the header.frame_id of its first message (topics of a
        type without a Header left out).
    """
    split = scan_split(reader, path, wanted, as_values)
    if split is None:
        return None
    buf, connections, channel, start, length = (
        split.buf,
        split.connections,
        split.channel,
        split.start,
        split.length,
    )
    count = len(channel)
    topic_ids, value_topics = split.topic_ids, set(split.values)
    keep = np.flatnonzero(~np.isin(channel, [i for t in value_topics for i in topic_ids[t]]))
    messages = np.empty(count, dtype=object)
    topics = np.empty(count, dtype=object)
    for connection in connections:
        if connection.topic in value_topics:
            continue
        where = np.flatnonzero(channel == connection.id)
        messages[where] = decode_many(buf, start[where], length[where], connection.msgtype)
        topics[where] = connection.topic
    ordered = list(zip(topics[keep].tolist(), messages[keep].tolist(), strict=True))
    frames = {}
    for connection in connections:
        first = np.flatnonzero(channel == connection.id)[:1]
        if first.size and connection.topic not in frames:
            at, size = int(start[first[0]]), int(length[first[0]])
            frame = frame_id(bytes(buf[at : at + size]))
            if frame is not None:
                frames[connection.topic] = frame
    return ordered, split.log_times, split.values, split.first_log_ns, split.last_log_ns, frames


@dataclass
class SplitScan:
    """The wanted messages of a file, scanned (``_scan``), with the value topics decoded.

    Attributes:
        buf, connections, channel, log_ns, start, length: ``_scan``'s outputs (log
            times as int64 ns).
        topic_ids: topic -> its channel ids.
        log_times: every topic read (in order of its first message) -> its log times.
        values: each value topic -> (n, fields) float64 ``decode_values`` array.
        first_log_ns, last_log_ns: log time of the first / last message (None: none).
    """

    buf: np.ndarray
    connections: list[Channel]
    channel: np.ndarray
    log_ns: np.ndarray
    start: np.ndarray
    length: np.ndarray
    topic_ids: dict[str, list[int]]
    log_times: dict[str, np.ndarray]
    values: dict[str, np.ndarray]
    first_log_ns: int | None
    last_log_ns: int | None


def scan_split(
    reader: Any, path: Path, wanted: Mapping[str, str], as_values: Collection[str]
) -> SplitScan | None:
    """``_scan`` of the wanted topics, the ``as_values`` ones decoded (None: as ``read_mcap``)."""
    scanned = _scan(reader, path, wanted)
    if scanned is None:
        return None
    buf, connections, channel, log_time, start, length = scanned
    count = len(channel)
    log_ns = log_time.astype(np.int64)  # < 2**63: same values, signed arithmetic
    topic_ids: dict[str, list[int]] = {}
    for connection in connections:
        topic_ids.setdefault(connection.topic, []).append(connection.id)
    where_of = {t: np.flatnonzero(np.isin(channel, ids)) for t, ids in topic_ids.items()}
    log_times = {
        t: log_ns[where]
        for t, where in sorted(
            where_of.items(), key=lambda item: item[1][0] if item[1].size else count
        )
    }
    values: dict[str, np.ndarray] = {}
    for topic in (t for t in where_of if t in as_values):
        where = where_of[topic]
        rows = np.empty((len(where), 0), dtype=np.float64)
        for connection in connections:
            if connection.topic == topic:
                mask = channel[where] == connection.id
                part = decode_values(
                    buf, start[where[mask]], length[where[mask]], connection.msgtype
                )
                if rows.shape[1] != part.shape[1]:
                    rows = np.empty((len(where), part.shape[1]), dtype=np.float64)
                rows[mask] = part
        values[topic] = rows
    first = int(log_ns[0]) if count else None
    last = int(log_ns[-1]) if count else None
    return SplitScan(
        buf, connections, channel, log_ns, start, length, topic_ids, log_times, values, first, last
    )


def read_mcap_raw(
    reader: Any, path: Path, wanted: Mapping[str, str]
) -> list[tuple[str, int, bytes]] | None:
    """``read_mcap`` with the undecoded CDR bytes (for tests and tools)."""
    scanned = _scan(reader, path, wanted)
    if scanned is None:
        return None
    buf, connections, channel, log_time, start, length = scanned
    topic_of = {c.id: c.topic for c in connections}
    return [
        (topic_of[c], t, buf[s : s + n].tobytes())
        for c, t, s, n in zip(
            channel.tolist(), log_time.tolist(), start.tolist(), length.tolist(), strict=True
        )
    ]
