"""Write a simulated run as a rosbag2 bag that looks like a car's log.

Layout:

- ``storage="mcap"`` (default): ONE ``.mcap`` file, written with the ``mcap``
  library: profile ``ros2``, schemas ``ros2msg`` (rosbags' generated ROS 2 message
  definitions), channels ``cdr`` (rosbags' CDR serializer), zstd chunk
  compression. It opens with ``rosbags.rosbag2.Reader(path)`` or
  ``rosbags.highlevel.AnyReader([path])``, with ``mcap.reader.make_reader`` and with
  ``ros2 bag play/info path``. The file holds a metadata record ``vse_simulation``
  with the run configuration. The writer embeds no wall-clock time and no random
  ids, so the same run and seed give the same bytes.
- ``storage="sqlite3"``: a rosbag2 *directory* at the output path (``metadata.yaml``
  + ``<name>.db3``, rosbag2 version 9, written by rosbags' Writer); a ``.mcap`` /
  ``.db3`` suffix on the path is dropped for the directory name.

Times: sample k has stamp = log time = ``epoch_ns + round(k*1e9/rate_hz)``.
Sensor topics at ``rate_hz``; ground truth at ``truth_rate_hz`` (every
``rate_hz/truth_rate_hz``-th sample). Float64 truth topics have no header: their
log time is their sample time. The bag is written to a temporary name and
renamed at the end, so a failed run leaves no bag behind.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from vehicle_state_estimator.bag_writer import BagWriter
from vehicle_state_estimator.simulation.runner import SimulationConfig, SimulationResult
from vehicle_state_estimator.simulation.sensors import NoiseModel, SensorData
from vehicle_state_estimator.simulation.truth import (
    TYRES,
    instantaneous_stiffness,
    secant_stiffness,
)

WHEELS: tuple[str, str, str, str] = ("front_left", "front_right", "rear_left", "rear_right")
STEER_JOINTS: tuple[str, ...] = tuple(f"{w}_steer" for w in WHEELS)
BASE_FRAME = "base_link"
MCAP_CHUNK_SIZE = 4 * 1024 * 1024
METADATA_NAME = "vse_simulation"

TOPIC_IMU = "/imu/data"
TOPIC_TWIST = "/vehicle/twist"
TOPIC_VELOCITY_SENSOR = "/vehicle/velocity_sensor"
TOPIC_STEERING = "/steering/joint_states"
TOPIC_WHEEL_FORCES = {w: f"/wheel_forces/{w}" for w in WHEELS}
TOPIC_GT_SIDESLIP = "/ground_truth/sideslip_angle"
TOPIC_GT_TWIST = "/ground_truth/twist"
TOPIC_GT_LATERAL_ACCELERATION = "/ground_truth/lateral_acceleration"
TOPIC_GT_STIFFNESS = {t: f"/ground_truth/cornering_stiffness/{t}" for t in TYRES}
TOPIC_GT_INSTANT_STIFFNESS = {
    t: f"/ground_truth/instantaneous_cornering_stiffness/{t}" for t in TYRES
}

IMU = "sensor_msgs/msg/Imu"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64 = "std_msgs/msg/Float64"


def topic_types() -> dict[str, str]:
    """Return every topic of a simulated bag -> its message type, in write order."""
    topics = {TOPIC_IMU: IMU, TOPIC_TWIST: TWIST_STAMPED}
    topics.update({t: WRENCH_STAMPED for t in TOPIC_WHEEL_FORCES.values()})
    topics.update({TOPIC_STEERING: JOINT_STATE, TOPIC_VELOCITY_SENSOR: TWIST_STAMPED})
    topics.update({TOPIC_GT_SIDESLIP: FLOAT64, TOPIC_GT_TWIST: TWIST_STAMPED})
    topics[TOPIC_GT_LATERAL_ACCELERATION] = FLOAT64
    topics.update({t: FLOAT64 for t in TOPIC_GT_STIFFNESS.values()})
    topics.update({t: FLOAT64 for t in TOPIC_GT_INSTANT_STIFFNESS.values()})
    return topics


class _Messages:
    """Builds the ROS messages of one sample (rosbags typestore types)."""

    def __init__(self, noise_gyro: float, noise_accel: float) -> None:
        self.store = get_typestore(Stores.ROS2_JAZZY)
        t = self.store.types
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Header = t["std_msgs/msg/Header"]
        self.Vector3 = t["geometry_msgs/msg/Vector3"]
        self.Quaternion = t["geometry_msgs/msg/Quaternion"]
        self.Twist = t["geometry_msgs/msg/Twist"]
        self.TwistStamped = t[TWIST_STAMPED]
        self.Wrench = t["geometry_msgs/msg/Wrench"]
        self.WrenchStamped = t[WRENCH_STAMPED]
        self.Imu = t[IMU]
        self.JointState = t[JOINT_STATE]
        self.Float64 = t[FLOAT64]
        self.orientation_cov = np.zeros(9)
        self.orientation_cov[0] = -1.0
        self.gyro_cov = np.diag(np.full(3, noise_gyro**2)).ravel()
        self.accel_cov = np.diag(np.full(3, noise_accel**2)).ravel()
        self.zero3 = self.Vector3(0.0, 0.0, 0.0)

    def header(self, stamp_ns: int, frame: str) -> Any:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        return self.Header(self.Time(sec, nanosec), frame)

    def vec(self, x: float, y: float, z: float) -> Any:
        return self.Vector3(float(x), float(y), float(z))

    def twist(self, stamp_ns: int, vx: float, vy: float, wz: float) -> Any:
        twist = self.Twist(self.vec(vx, vy, 0.0), self.vec(0.0, 0.0, wz))
        return self.TwistStamped(self.header(stamp_ns, BASE_FRAME), twist)

    def serialize(self, msg: Any, typename: str) -> bytes:
        return bytes(self.store.serialize_cdr(msg, typename))


def _sample_messages(
    m: _Messages,
    result: SimulationResult,
    sensors: SensorData,
    k: int,
    stamp_ns: int,
    with_truth: bool,
    stiffness: np.ndarray,
    instant: np.ndarray,
    with_forces: bool = True,
) -> list[tuple[str, bytes]]:
    """Return the (topic, CDR bytes) of sample ``k`` in write order.

    The wheel forces only ``with_forces``, the truth only ``with_truth``.
    """
    out: list[tuple[str, bytes]] = []
    w = sensors.angular_velocity[k]
    a = sensors.linear_acceleration[k]
    imu = m.Imu(
        m.header(stamp_ns, BASE_FRAME),
        m.Quaternion(0.0, 0.0, 0.0, 1.0),
        m.orientation_cov,
        m.vec(*w),
        m.gyro_cov,
        m.vec(*a),
        m.accel_cov,
    )
    out.append((TOPIC_IMU, m.serialize(imu, IMU)))
    out.append(
        (
            TOPIC_TWIST,
            m.serialize(m.twist(stamp_ns, sensors.odometer_vx[k], 0.0, 0.0), TWIST_STAMPED),
        )
    )
    for i, wheel in enumerate(WHEELS if with_forces else ()):
        wrench = m.WrenchStamped(
            m.header(stamp_ns, f"{wheel}_wheel"),
            m.Wrench(m.vec(sensors.fx[k, i], sensors.fy[k, i], sensors.fz[k, i]), m.zero3),
        )
        out.append((TOPIC_WHEEL_FORCES[wheel], m.serialize(wrench, WRENCH_STAMPED)))
    joints = m.JointState(
        m.header(stamp_ns, BASE_FRAME),
        list(STEER_JOINTS),
        np.asarray(sensors.steer[k], dtype=np.float64),
        np.zeros(0),
        np.zeros(0),
    )
    out.append((TOPIC_STEERING, m.serialize(joints, JOINT_STATE)))
    vel = sensors.velocity[k]
    out.append(
        (TOPIC_VELOCITY_SENSOR, m.serialize(m.twist(stamp_ns, vel[0], vel[1], 0.0), TWIST_STAMPED))
    )
    if not with_truth:
        return out

    def f64(value: float) -> bytes:
        return m.serialize(m.Float64(float(value)), FLOAT64)

    out.append((TOPIC_GT_SIDESLIP, f64(result.sideslip[k])))
    gt = m.twist(stamp_ns, result.vx[k], result.vy[k], result.yaw_rate[k])
    out.append((TOPIC_GT_TWIST, m.serialize(gt, TWIST_STAMPED)))
    out.append((TOPIC_GT_LATERAL_ACCELERATION, f64(result.ay[k])))
    for j, tyre in enumerate(TYRES):
        out.append((TOPIC_GT_STIFFNESS[tyre], f64(stiffness[k, j])))
    for j, tyre in enumerate(TYRES):
        out.append((TOPIC_GT_INSTANT_STIFFNESS[tyre], f64(instant[k, j])))
    return out


_LATER_FIELDS = (
    "ramp_start",
    "ramp_rate",
    "ramp_final_kmh",
    "load_degression",
    "camber_thrust",
    "cog_height",
    "lap_grip",
    "force_rate_hz",
    "laps",
)
"""Configuration fields stored only when they differ from the default (so that the
bags written before they existed regenerate bit for bit)."""
_LATER_NOISE_FIELDS = (
    "forces",
    "accelerometer_offset",
    "derived_cutoff_hz",
    "steer_offset",
    "yaw_rate_offset",
)
"""Noise-model fields stored (as ``noise_<field>``) only when they differ from the
default, for the same reason (the ``force10x_bias`` bags)."""


def run_metadata(result: SimulationResult, noise: NoiseModel | None = None) -> dict[str, str]:
    """Return the run configuration (and a non-default noise model) as strings."""
    default = SimulationConfig()
    meta = {
        k: str(v)
        for k, v in asdict(result.config).items()
        if k not in _LATER_FIELDS or v != getattr(default, k)
    }
    if noise is not None and noise != NoiseModel():
        quiet = NoiseModel()
        meta.update(
            {
                f"noise_{k}": str(v)
                for k, v in asdict(noise).items()
                if k not in _LATER_NOISE_FIELDS or v != getattr(quiet, k)
            }
        )
    meta["generator"] = "vehicle_state_estimator.simulation"
    return meta


def bag_path(output: str | Path, storage: str) -> Path:
    """Return where ``write_bag`` puts the bag for ``output`` (file for mcap, dir for sqlite3)."""
    path = Path(output)
    if storage == "sqlite3" and path.suffix in {".mcap", ".db3"}:
        path = path.with_suffix("")
    return path


def write_bag(
    result: SimulationResult,
    sensors: SensorData,
    output: str | Path,
    storage: str = "mcap",
    progress: Callable[[float], None] | None = None,
) -> Path:
    """Write ``result`` (truth) and ``sensors`` (measurements) as a bag.

    Args:
        result: the run.
        sensors: its noisy measurements.
        output: output path (see module docstring).
        storage: ``"mcap"`` or ``"sqlite3"``.
        progress: optional callback with the written fraction (0..1).

    Returns:
        The path of the bag (the .mcap file or the bag directory).

    Raises:
        ValueError: unknown storage, or the output exists already (sqlite3 only
            refuses; an mcap file is replaced).
    """
    if storage not in {"mcap", "sqlite3"}:
        raise ValueError(f"unknown storage {storage!r}; use 'mcap' or 'sqlite3'")
    final = bag_path(output, storage)
    if storage == "sqlite3" and final.exists():
        raise ValueError(f"{final} exists; remove it first")
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".{final.name}.partial")
    if tmp.is_dir():
        shutil.rmtree(tmp)
    elif tmp.exists():
        tmp.unlink()
    cfg = result.config
    m = _Messages(sensors.noise.gyro, sensors.noise.accelerometer)
    meta = run_metadata(result, sensors.noise)
    stiffness = secant_stiffness(result)
    instant = instantaneous_stiffness(result)
    ratio = round(cfg.rate_hz / cfg.truth_rate_hz)
    force_ratio = round(cfg.rate_hz / cfg.force_rate_hz) if cfg.force_rate_hz else 1
    n = result.t.size
    types = topic_types()
    try:
        with BagWriter(
            tmp,
            storage,  # type: ignore[arg-type]
            metadata={METADATA_NAME: meta},
            library="vehicle_state_estimator.simulation",
            chunk_size=MCAP_CHUNK_SIZE,
        ) as writer:
            for topic, msgtype in types.items():
                writer.add_topic(topic, msgtype)
            for k in range(n):
                stamp_ns = cfg.epoch_ns + round(k * 1e9 / cfg.rate_hz)
                messages = _sample_messages(
                    m, result, sensors, k, stamp_ns, k % ratio == 0, stiffness, instant,
                    k % force_ratio == 0,
                )  # fmt: skip
                for topic, data in messages:
                    writer.write_serialized(topic, types[topic], stamp_ns, data)
                if progress is not None and k % 1000 == 0:
                    progress(k / n)
        if storage == "sqlite3":
            # rosbags names the database after the directory: rename it to the final name.
            (tmp / f"{tmp.name}.db3").rename(tmp / f"{final.name}.db3")
            meta_file = tmp / "metadata.yaml"
            meta_file.write_text(
                meta_file.read_text().replace(f"{tmp.name}.db3", f"{final.name}.db3")
            )
            if final.exists():
                raise ValueError(f"{final} exists; remove it first")
        os.replace(tmp, final)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()
        raise
    return final
