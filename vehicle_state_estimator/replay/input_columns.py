"""The input topics of an .mcap bag as arrays, with the adapters' checks done on the arrays.

The first stage of the compiled first replay (``replay.stream_steps``): the chunks are
scanned as ``mcap_reader`` scans them (same messages, same order), each input topic's
header stamps and numbers are read straight from the CDR bytes into arrays
(``cdr_bulk.topic_columns``), and each message becomes the numbers its adapter
(``msg_adapters.inputs``) would give, in one (messages, 4) array in log order:

- IMU: yaw rate r = angular_velocity.z, rad/s;
- twist: Vx = twist.linear.x, m/s; velocity sensor: (Vx, Vy) = twist.linear.(x, y), m/s;
- wheel: (Fx, Fy, Fz) of the wrench's force, N;
- steering (joint mode): the four road-wheel angles of the configured joints, rad
  (an absent or unnamed rear joint: 0).

Anything an adapter would refuse (a stamp <= 0, a value not finite or beyond its
limit, Fz < 0, a missing front joint, names twice or not one position per name)
and anything these arrays do not reproduce (a message whose layout differs from its
topic's first one, two channels on one topic, Ackermann steering, a file the MCAP
reader does not handle) gives a reason instead: the bag is then replayed message by
message.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vehicle_state_estimator import step_assembler as sa
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.replay.bag_source import BagError, open_reader, wanted_topics
from vehicle_state_estimator.replay.cdr_bulk import topic_columns
from vehicle_state_estimator.replay.mcap_reader import SplitScan, scan_split


@dataclass
class InputColumns:
    """Every input message of a bag in log order, as its adapter's numbers.

    Attributes:
        input_id: index in ``step_assembler.ALL_INPUTS`` of each message's input.
        stamp_ns: its header stamp, int64 ns.
        value: (messages, 4) the adapter's numbers (see the module docstring; unused NaN).
        scan: the scanned file (log times, truth values, first and last log time).
        raw: topic -> its decoded doubles (layout order), for the plot's raw series.
    """

    input_id: np.ndarray
    stamp_ns: np.ndarray
    value: np.ndarray
    scan: SplitScan
    raw: dict[str, np.ndarray]


def read_input_columns(
    bag: Path,
    config: Configuration,
    inputs: tuple[str, ...],
    types: Mapping[str, str],
    optional: Mapping[str, str],
) -> InputColumns | str:
    """The inputs of ``bag`` as ``InputColumns``, or why they cannot be (module docstring).

    Args:
        bag: the bag.
        config: the configuration (topics, limits, steering).
        inputs: the inputs the pipeline reads.
        types: input name -> message type.
        optional: truth topics -> type, read as values when present.

    Raises:
        BagError: as ``bag_source.read_contents`` (missing topic, corrupt data).
    """
    if bag.suffix != ".mcap" or not bag.is_file():
        return "not a single .mcap file"
    if config.steering.mode != "per_wheel":
        return f"steering mode {config.steering.mode}"
    topic_of = {name: config.topics[name] for name in inputs}
    required = {topic_of[name]: types[name] for name in inputs}
    reader = open_reader(bag)
    try:
        wanted = wanted_topics(bag, reader, required, optional)
        as_values = {t for t in optional if t not in required}
        try:
            scan = scan_split(reader, bag, wanted, as_values)
        except Exception as error:
            raise BagError(f"{bag}: corrupt data while reading ({error})") from error
    finally:
        reader.close()
    if scan is None:
        return "the MCAP file has no chunk index"
    input_id = np.full(len(scan.channel), -1, dtype=np.int64)
    stamp_ns = np.zeros(len(scan.channel), dtype=np.int64)
    value = np.full((len(scan.channel), 4), np.nan)
    raw: dict[str, np.ndarray] = {}
    for name in inputs:
        topic = topic_of[name]
        ids = scan.topic_ids.get(topic, [])
        if len(ids) != 1:
            return f"topic {topic} has {len(ids)} channels"
        where = np.flatnonzero(scan.channel == ids[0])
        columns = topic_columns(scan.buf, scan.start[where], scan.length[where], types[name])
        if columns is None:
            return f"the messages of {topic} do not share one layout"
        stamps, doubles, extra = columns
        numbers = _adapted(name, doubles, extra, config)
        if isinstance(numbers, str):
            return f"{topic}: {numbers}"
        if not (stamps > 0).all():
            return f"{topic}: a header stamp is not a positive time"
        input_id[where] = sa.ALL_INPUTS.index(name)
        stamp_ns[where] = stamps
        value[where, : numbers.shape[1]] = numbers
        raw[topic] = doubles
    keep = input_id >= 0  # truth topics are in the scan too
    return InputColumns(input_id[keep], stamp_ns[keep], value[keep], scan, raw)


def _adapted(
    name: str, doubles: np.ndarray, extra: object, config: Configuration
) -> np.ndarray | str:
    """The adapter's numbers of one input's messages, or why one would be refused."""
    limits = config.limits
    if name == sa.IMU:  # angular_velocity (3), linear_acceleration (3)
        return _within(doubles[:, 2:3], limits.max_yaw_rate, "angular_velocity.z")
    if name == sa.TWIST:
        return _within(doubles[:, 0:1], limits.max_speed, "twist.linear.x")
    if name == sa.VELOCITY_SENSOR:
        return _within(doubles[:, 0:2], limits.max_speed, "twist.linear")
    if name in sa.WHEEL_INPUTS:
        forces = _within(doubles[:, 0:2], limits.max_force, "wrench.force.x/y")
        if isinstance(forces, str):
            return forces
        fz = _within(doubles[:, 2:3], limits.max_vertical_force, "wrench.force.z")
        if isinstance(fz, str):
            return fz
        if (fz < 0.0).any():
            return "wrench.force.z is negative"
        return doubles[:, 0:3]
    if name == sa.STEERING:
        return _steering(doubles, extra, config)
    return f"input {name} unknown"


def _within(values: np.ndarray, limit: float, what: str) -> np.ndarray | str:
    a = np.abs(values)
    if not ((a <= limit) & (a != np.inf)).all():
        return f"{what} not finite or beyond {limit:g}"
    return values


def _steering(positions: np.ndarray, names: object, config: Configuration) -> np.ndarray | str:
    """Road-wheel angles of the configured joints (``joint_steering_reader`` on arrays)."""
    assert isinstance(names, list)
    if len(names) != positions.shape[1]:
        return "JointState names and positions differ in number"
    if len(set(names)) != len(names):
        return "a joint is named twice"
    if positions.shape[1] < 4:
        return "fewer than 4 joint positions"
    index = {joint: i for i, joint in enumerate(names)}
    angles = np.zeros((positions.shape[0], 4))
    for wheel, joint in enumerate(config.steering.joint_names):
        i = index.get(joint) if joint else None
        if i is None:
            if wheel < 2:
                return f"joint '{joint}' is not in the messages"
            continue
        angles[:, wheel] = positions[:, i]
    checked = _within(angles, config.limits.max_steer_angle, "joint position")
    return checked
