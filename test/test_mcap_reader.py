"""The fast MCAP reader yields what rosbags' Reader yields, in the same order."""

import math
from pathlib import Path

import pytest
from decoded_fields import FIELDS, get_path, same_value
from mcap.writer import CompressionType, Writer
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from vehicle_state_estimator.replay import bag_source, cdr_fields, mcap_reader

BAGS = sorted((Path(__file__).resolve().parents[1] / "bags").glob("*.mcap"))
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _reference(path):
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        return types, [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def _fast_raw(path, types):
    reader = bag_source.open_reader(path)
    try:
        return mcap_reader.read_mcap_raw(reader, path, types)
    finally:
        reader.close()


def _check(path):
    types, ref = _reference(path)
    raw = _fast_raw(path, types)
    assert raw is not None, "the fast path must handle this file"
    assert raw == ref
    decoded = list(bag_source.iter_messages(path, types))
    assert [(t, n) for t, n, _ in decoded] == [(t, n) for t, n, _ in ref]
    for (topic, _, message), (_, _, data) in zip(decoded, ref, strict=True):
        expected = cdr_fields.decode(data, types[topic])
        for path_ in FIELDS[types[topic]]:
            assert same_value(get_path(message, path_), get_path(expected, path_)), (topic, path_)


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.stem)
def test_sample_bags_match_rosbags(bag):
    _check(bag)


def _wrench(sec, nanosec, frame, fx):
    msg = TYPESTORE.types["geometry_msgs/msg/WrenchStamped"](
        header=TYPESTORE.types["std_msgs/msg/Header"](
            stamp=TYPESTORE.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
            frame_id=frame,
        ),
        wrench=TYPESTORE.types["geometry_msgs/msg/Wrench"](
            force=TYPESTORE.types["geometry_msgs/msg/Vector3"](x=fx, y=2.0 * fx, z=3.0),
            torque=TYPESTORE.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        ),
    )
    return bytes(TYPESTORE.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))


def _float64(value):
    msg = TYPESTORE.types["std_msgs/msg/Float64"](data=value)
    return bytes(TYPESTORE.serialize_cdr(msg, "std_msgs/msg/Float64"))


def _write_bag(path, compression):
    """Several small chunks, log times out of order within and across chunks, ties."""
    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=600, compression=compression)
        writer.start(profile="ros2", library="test")
        schemas = {
            name: writer.register_schema(name=name, encoding="ros2msg", data=b"")
            for name in ("geometry_msgs/msg/WrenchStamped", "std_msgs/msg/Float64")
        }
        channels = {
            "/a": writer.register_channel("/a", "cdr", schemas["geometry_msgs/msg/WrenchStamped"]),
            "/b": writer.register_channel("/b", "cdr", schemas["geometry_msgs/msg/WrenchStamped"]),
            "/c": writer.register_channel("/c", "cdr", schemas["std_msgs/msg/Float64"]),
        }
        base = 1_700_000_000_000_000_000
        for k in range(120):
            t = base + ((k * 37) % 50) * 1_000_000  # out of order, many equal log times
            frame = "wheel" if k % 17 else "other_frame"  # a layout change: per-message path
            writer.add_message(channels["/a"], t, _wrench(1 + k, k, frame, float(k)), t)
            writer.add_message(channels["/b"], t, _wrench(1 + k, 2 * k, "wheel", -float(k)), t)
            value = math.nan if k % 11 == 0 else 0.5 * k
            writer.add_message(channels["/c"], t + (k % 3), _float64(value), t)
        writer.finish()


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.NONE])
def test_many_chunks_out_of_order(tmp_path, compression):
    path = tmp_path / "chunks.mcap"
    _write_bag(path, compression)
    assert len(mcap_reader.read_summary(path).chunk_indexes) > 5
    _check(path)


def test_truncated_file_raises_bag_error_naming_it(tmp_path):
    data = BAGS[0].read_bytes()
    path = tmp_path / "truncated.mcap"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(bag_source.BagError, match="truncated.mcap"):
        list(bag_source.iter_messages(path, {"/imu/data": "sensor_msgs/msg/Imu"}))


def test_corrupt_chunk_raises_bag_error_naming_it(tmp_path):
    source = tmp_path / "chunks.mcap"
    _write_bag(source, CompressionType.NONE)
    data = bytearray(source.read_bytes())
    chunk = mcap_reader.read_summary(source).chunk_indexes[0]
    # Zero the CRC (so the corruption is not caught there) and break the first record length.
    base = chunk.chunk_start_offset + 9
    data[base + 24 : base + 28] = b"\0\0\0\0"
    first = base + 40 + len(chunk.compression)
    data[first + 1 : first + 9] = (10**9).to_bytes(8, "little")
    path = tmp_path / "corrupt.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(bag_source.BagError, match="corrupt.mcap"):
        list(bag_source.iter_messages(path, {"/a": "geometry_msgs/msg/WrenchStamped"}))


def test_read_contents_fast_path_equals_the_generic_path(tmp_path):
    """.mcap (bulk reader, truth as arrays) and the same bag as sqlite3 (rosbags) agree."""
    import numpy as np

    from vehicle_state_estimator.bag_writer import BagWriter
    from vehicle_state_estimator.replay.run import INPUT_TYPES
    from vehicle_state_estimator.replay.truth import TRUTH_TOPICS

    source = next(p for p in BAGS if p.name == "dlc_80kmh.mcap")
    copy = tmp_path / "copy"
    with Reader(source) as reader, BagWriter(copy, "sqlite3") as writer:
        for connection, log_time, raw in reader.messages():
            writer.write_serialized(connection.topic, connection.msgtype, log_time, raw)
    required = {
        "/imu/data": INPUT_TYPES["imu"],
        "/vehicle/twist": INPUT_TYPES["twist"],
        "/steering/joint_states": INPUT_TYPES["steering"],
        **{
            f"/wheel_forces/{wheel}": INPUT_TYPES["wheel_front_left"]
            for wheel in ("front_left", "front_right", "rear_left", "rear_right")
        },
    }
    fast = bag_source.read_contents(source, required, TRUTH_TOPICS)
    slow = bag_source.read_contents(copy, required, TRUTH_TOPICS)
    assert (fast.first_log_ns, fast.last_log_ns) == (slow.first_log_ns, slow.last_log_ns)
    assert fast.first_frame_ids == slow.first_frame_ids  # raw CDR / full deserialisation
    assert fast.first_frame_ids["/imu/data"] == "base_link" and len(fast.first_frame_ids) == 7
    assert list(fast.log_times) == list(slow.log_times)
    for topic, times in slow.log_times.items():
        assert np.array_equal(fast.log_times[topic], times), topic
    assert set(fast.values) == set(slow.values) == set(TRUTH_TOPICS)
    for topic, values in slow.values.items():
        assert np.array_equal(fast.values[topic], values, equal_nan=True), topic
    assert [t for t, _ in fast.messages] == [t for t, _ in slow.messages]
    assert len(fast.messages) == 7 * 7000
    for (topic, a), (_, b) in zip(fast.messages[::997], slow.messages[::997], strict=True):
        for path_ in FIELDS[required[topic]]:
            assert same_value(get_path(a, path_), get_path(b, path_)), (topic, path_)


def test_the_bulk_reader_uses_no_rosbags_internals():
    """Only public interfaces (mcap's summary reader, the MCAP spec), no rosbags storage."""
    import ast

    tree = ast.parse(Path(mcap_reader.__file__).read_text())
    modules = {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    } | {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert not any(m and m.startswith("rosbags") for m in modules), modules
    assert "mcap.reader" in modules
