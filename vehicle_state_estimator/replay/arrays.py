"""A bag decoded once into the arrays of everything the estimator is fed (``StepArrays``).

The per-message path (bag reader -> ``msg_adapters`` readers -> ``StepAssembler``
-> ``VehicleSignals``) is run once over the bag with the estimator replaced by a
recorder; every ``VehicleSignals`` it would have handed to ``Estimator.step`` is
kept as one row of the arrays, together with the restart flag of its step. A
batch driver (``replay.batch``) then replays the estimator over the rows with any
filter settings, and gets the estimates the per-message path gets, because the
estimator sees the same numbers in the same order.

What the decoding depends on (and so what keys the cache, ``arrays_cache``):
the bag's bytes and the topics, limits, steering, timing and ``measure_velocity``
of the configuration; not Q, R, the vehicle or the UKF scaling (except the
Ackermann geometry, which the steering reader uses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.pipeline import EstimationPipeline
from vehicle_state_estimator.replay.bag_source import read_contents
from vehicle_state_estimator.replay.truth import TRUTH_TOPICS, TruthCollector
from vehicle_state_estimator.signals import FilterHealth, FloatArray, VehicleSignals
from vehicle_state_estimator.step_assembler import STEERING, VELOCITY_SENSOR

INPUT_TYPES: dict[str, str] = {
    "imu": "sensor_msgs/msg/Imu",
    "twist": "geometry_msgs/msg/TwistStamped",
    STEERING: "sensor_msgs/msg/JointState",
    VELOCITY_SENSOR: "geometry_msgs/msg/TwistStamped",
    **{
        f"wheel_{w}": "geometry_msgs/msg/WrenchStamped"
        for w in ("front_left", "front_right", "rear_left", "rear_right")
    },
}
"""Input name -> message type (as ``replay.run.INPUT_TYPES``)."""

SCALAR_COLUMNS: tuple[str, ...] = ("dt", "speed", "yaw_rate", "sensor_vx", "sensor_vy")
WHEEL_COLUMNS: tuple[str, ...] = ("steer", "fx", "fy", "fz")


@dataclass
class InputCounts:
    """Message counters of one input over the bag (as ``pipeline.InputStatistics``)."""

    received: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    stale_steps: int = 0


@dataclass
class StepArrays:
    """One row per filter step of a bag: what ``Estimator.step`` receives there.

    Attributes:
        stamp_ns: header stamp of the step (trigger), int64 ns.
        dt: time since the previous step, s (nominal sample time after a restart).
        speed: odometry Vx, m/s (NaN: stale or missing).
        yaw_rate: r, rad/s (NaN: missing).
        sensor_vx: velocity-sensor Vx, m/s (NaN without the variant or when missing).
        sensor_vy: velocity-sensor Vy, m/s.
        steer: (n, 4) road-wheel angles FL FR RL RR, rad.
        fx: (n, 4) wheel-frame Fx, N.
        fy: (n, 4) wheel-frame Fy, N.
        fz: (n, 4) Fz, N.
        reset_before: the pipeline resets the estimator before this step (the step
            assembler restarted timing here, and it is not the first step).
        inputs: per-input message counters of the decode.
        truth: truth series key (``TruthCollector`` keys) -> (time s, value).
        steer_time: log time of every steering message, s (for the plot).
        steer_positions: (k, 4) ``position[:4]`` of those messages, rad.
        first_log_ns: log time of the first message read (None: none).
        last_log_ns: log time of the last message read (None: none).
    """

    stamp_ns: np.ndarray
    dt: FloatArray
    speed: FloatArray
    yaw_rate: FloatArray
    sensor_vx: FloatArray
    sensor_vy: FloatArray
    steer: FloatArray
    fx: FloatArray
    fy: FloatArray
    fz: FloatArray
    reset_before: np.ndarray
    inputs: dict[str, InputCounts] = field(default_factory=dict)
    truth: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    steer_time: FloatArray = field(default_factory=lambda: np.zeros(0))
    steer_positions: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))
    first_log_ns: int | None = None
    last_log_ns: int | None = None

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def duration_s(self) -> float:
        """Log-time span of the messages read, s (0 when empty)."""
        return ((self.last_log_ns or 0) - (self.first_log_ns or 0)) * 1e-9

    def truth_collector(self) -> TruthCollector:
        """The truth series as the per-message replay collects them."""
        collector = TruthCollector()
        for key, (time, value) in self.truth.items():
            collector.series[key] = _series(time, value)
        return collector

    def signals(self, k: int) -> VehicleSignals:
        """Row ``k`` as the ``VehicleSignals`` the step assembler built."""
        stamp = int(self.stamp_ns[k])
        return VehicleSignals(
            stamp=stamp * 1e-9,
            dt=float(self.dt[k]),
            speed=float(self.speed[k]),
            yaw_rate=float(self.yaw_rate[k]),
            steer=self.steer[k].copy(),
            fx=self.fx[k].copy(),
            fy=self.fy[k].copy(),
            fz=self.fz[k].copy(),
            sensor_vx=float(self.sensor_vx[k]),
            sensor_vy=float(self.sensor_vy[k]),
            stamp_ns=stamp,
        )

    def head(self, fraction: float) -> StepArrays:
        """The first ``fraction`` of the steps (time split), truth cut at the same stamp."""
        return self._part(0, _split_index(len(self), fraction))

    def tail(self, fraction: float) -> StepArrays:
        """The steps after ``head(fraction)`` (a batch run starts them with a fresh filter)."""
        return self._part(_split_index(len(self), fraction), len(self))

    def _part(self, begin: int, end: int) -> StepArrays:
        rows = slice(begin, end)
        if end > begin:
            t0, t1 = self.stamp_ns[begin] * 1e-9, self.stamp_ns[end - 1] * 1e-9
        else:
            t0 = t1 = math.nan
        truth = {
            key: (time[(time >= t0) & (time <= t1)], value[(time >= t0) & (time <= t1)])
            for key, (time, value) in self.truth.items()
        }
        return StepArrays(
            stamp_ns=self.stamp_ns[rows].copy(),
            dt=self.dt[rows].copy(),
            speed=self.speed[rows].copy(),
            yaw_rate=self.yaw_rate[rows].copy(),
            sensor_vx=self.sensor_vx[rows].copy(),
            sensor_vy=self.sensor_vy[rows].copy(),
            steer=self.steer[rows].copy(),
            fx=self.fx[rows].copy(),
            fy=self.fy[rows].copy(),
            fz=self.fz[rows].copy(),
            reset_before=self.reset_before[rows].copy(),
            inputs=self.inputs,
            truth=truth,
            first_log_ns=int(self.stamp_ns[begin]) if end > begin else None,
            last_log_ns=int(self.stamp_ns[end - 1]) if end > begin else None,
        )


def _split_index(n: int, fraction: float) -> int:
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"split fraction must be in (0, 1), got {fraction}")
    return int(round(n * fraction))


def _series(time: FloatArray, value: FloatArray) -> Any:
    from vehicle_state_estimator.replay.truth import TruthSeries

    return TruthSeries(np.asarray(time, dtype=float), np.asarray(value, dtype=float))


_RECORDED_HEALTH = FilterHealth()


class _Recorded:
    """What the recorder returns for a step: the pipeline reads only these fields."""

    __slots__ = ("health", "stamp", "stamp_ns")

    def __init__(self, signals: VehicleSignals) -> None:
        self.stamp_ns = signals.stamp_ns
        self.stamp = signals.stamp
        self.health = _RECORDED_HEALTH


class _SignalRecorder:
    """Stands in for the estimator inside the pipeline: keeps each step's signals."""

    def __init__(self) -> None:
        self.signals: list[VehicleSignals] = []
        self.reset_before: list[bool] = []
        self._reset_pending = False

    def step(self, signals: VehicleSignals) -> _Recorded:
        self.signals.append(signals)
        self.reset_before.append(self._reset_pending)
        self._reset_pending = False
        return _Recorded(signals)

    def reset(self) -> None:
        self._reset_pending = True


class _RecordingPipeline(EstimationPipeline):
    """The node's pipeline (adapters, assembler, counters) with a signal recorder as estimator."""

    def __init__(self, config: Configuration) -> None:
        super().__init__(config)
        self.recorder = _SignalRecorder()
        self._estimator = self.recorder  # type: ignore[assignment]


def decode_bag(bag: Path, config: Configuration) -> StepArrays:
    """Run the per-message path over ``bag`` once and keep what the estimator would get.

    Raises:
        BagError: missing, empty or corrupt bag, or a needed topic is absent.
    """
    pipeline = _RecordingPipeline(config)
    topic_to_input = {config.topics[name]: name for name in pipeline.inputs()}
    required = {topic: INPUT_TYPES[name] for topic, name in topic_to_input.items()}
    contents = read_contents(bag, required, TRUTH_TOPICS)
    truth = TruthCollector()
    for topic, log_times in contents.log_times.items():
        if topic in contents.values:
            truth.add_arrays(topic, log_times, contents.values[topic])
    pipeline.ingest_many((topic_to_input[topic], message) for topic, message in contents.messages)
    pipeline.flush()
    recorder = pipeline.recorder
    steer_topic = config.topics[STEERING]
    steer = [message.position[:4] for topic, message in contents.messages if topic == steer_topic]
    steer_ns = contents.log_times.get(steer_topic, np.zeros(0, dtype=np.int64))
    arrays = _stack(recorder.signals, recorder.reset_before)
    arrays.inputs = {
        name: InputCounts(s.received, s.accepted, dict(s.rejected), s.stale_steps)
        for name, s in pipeline.statistics.inputs.items()
    }
    arrays.truth = {key: series.arrays() for key, series in truth.series.items()}
    arrays.steer_time = steer_ns * 1e-9
    arrays.steer_positions = (
        np.asarray(steer, dtype=float).reshape(-1, 4) if steer else np.zeros((0, 4))
    )
    arrays.first_log_ns, arrays.last_log_ns = contents.first_log_ns, contents.last_log_ns
    return arrays


def _stack(signals: list[VehicleSignals], reset_before: list[bool]) -> StepArrays:
    """Rows of the recorded signals and the pipeline's resets before them."""
    n = len(signals)
    scalars = np.array(
        [(s.dt, s.speed, s.yaw_rate, s.sensor_vx, s.sensor_vy) for s in signals], dtype=float
    ).reshape(n, 5)
    wheels = np.array(
        [np.concatenate((s.steer, s.fx, s.fy, s.fz)) for s in signals], dtype=float
    ).reshape(n, 16)
    return StepArrays(
        stamp_ns=np.array([s.stamp_ns for s in signals], dtype=np.int64),
        dt=np.ascontiguousarray(scalars[:, 0]),
        speed=np.ascontiguousarray(scalars[:, 1]),
        yaw_rate=np.ascontiguousarray(scalars[:, 2]),
        sensor_vx=np.ascontiguousarray(scalars[:, 3]),
        sensor_vy=np.ascontiguousarray(scalars[:, 4]),
        steer=np.ascontiguousarray(wheels[:, 0:4]),
        fx=np.ascontiguousarray(wheels[:, 4:8]),
        fy=np.ascontiguousarray(wheels[:, 8:12]),
        fz=np.ascontiguousarray(wheels[:, 12:16]),
        reset_before=np.array(reset_before, dtype=np.bool_),
    )
