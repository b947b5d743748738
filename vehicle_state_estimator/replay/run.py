"""Replay one bag through the estimation pipeline (the node's code path, without ROS).

Messages are fed to ``EstimationPipeline.ingest_many`` (``ingest`` message by
message) in bag log-time order, exactly as the node receives them from a player;
ground truth, when present, is collected alongside for the report.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.diagnostics import NIS_HIGH_FRACTION, NIS_MEAN_BAND, nis_judgement
from vehicle_state_estimator.log_checks.force_lag import ForceLag
from vehicle_state_estimator.log_checks.lateral_balance import LateralBalance
from vehicle_state_estimator.log_checks.load_split import LoadSplit
from vehicle_state_estimator.log_checks.yaw_inertia import YawInertia
from vehicle_state_estimator.parameters import TOPIC_PARAMETERS, Configuration
from vehicle_state_estimator.pipeline import EstimationPipeline, PipelineStatistics
from vehicle_state_estimator.replay.bag_source import (
    BagError,
    TopicError,
    message_count,
    read_contents,
)
from vehicle_state_estimator.replay.estimate_log import EstimateLog
from vehicle_state_estimator.replay.metrics import accuracy, adaptation_summary, estimate_summary
from vehicle_state_estimator.replay.truth import TRUTH_TOPICS, TruthCollector
from vehicle_state_estimator.signals import FloatArray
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

_BATCH = 5000
"""Input messages per ``EstimationPipeline.ingest_many`` call (and per progress report)."""


@dataclass
class ReplayResult:
    """What one replay produced."""

    bag: Path
    estimates: dict[str, FloatArray]
    truth: TruthCollector
    statistics: PipelineStatistics
    state_names: tuple[str, ...]
    wall_s: float
    setup_s: float
    duration_s: float
    steer_time: FloatArray = field(default_factory=lambda: np.zeros(0))
    steer: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))
    lateral_acceleration_time: FloatArray = field(default_factory=lambda: np.zeros(0))
    lateral_acceleration: FloatArray = field(default_factory=lambda: np.zeros(0))
    imu_time: FloatArray = field(default_factory=lambda: np.zeros(0))
    imu_lateral_acceleration: FloatArray = field(default_factory=lambda: np.zeros(0))
    """linear_acceleration.y of every IMU message (any bag), m/s^2, at its log time, s."""
    force_lag: ForceLag | None = None
    """The wheel forces' lag behind the yaw rate (the batch path measures it), or None."""
    lateral_balance: LateralBalance | None = None
    """Whether speed, yaw rate and forces close the lateral balance (the batch path), or None."""
    load_split: LoadSplit | None = None
    """The front axle's share of the wheel loads (the batch path), or None."""
    yaw_inertia: YawInertia | None = None
    """The yaw inertia the forces and the yaw rate imply (the batch path), or None."""

    def report(self) -> dict[str, Any]:
        """The REPORT.json entry of this bag (``diverged``: see ``divergence``)."""
        stats = self.statistics
        divergence = divergence_reasons(stats)
        consistent, nis_mean, nis_high = nis_judgement(
            stats.nis_sum, stats.nis_dof_sum, stats.nis_steps, stats.nis_high
        )
        return {
            "bag": str(self.bag),
            "diverged": bool(divergence),
            "divergence": divergence,
            "nis_note": nis_note(stats),
            "steps": stats.steps,
            "valid_steps": stats.valid_steps,
            "degraded_steps": stats.degraded_steps,
            "invalid_steps": stats.invalid_steps,
            "invalid": dict(stats.invalid),
            "degraded": dict(stats.degraded),
            "held_steps": int(sum(stats.held.values())),
            "resets": stats.resets,
            "divergences": stats.divergences,
            "time_jumps": stats.time_jumps,
            "nis_mean_per_dof": nis_mean,
            "nis_high_fraction": nis_high,
            "rejected_messages": stats.total_rejected(),
            "rejected": {name: dict(s.rejected) for name, s in stats.inputs.items() if s.rejected},
            "first_rejection": {
                name: dict(s.first_rejection) for name, s in stats.inputs.items() if s.rejected
            },
            "received": {
                name: s.received for name, s in stats.inputs.items() if s.received or s.stale_steps
            },
            "first_frame_id": {
                name: s.first_frame_id
                for name, s in stats.inputs.items()
                if s.first_frame_id is not None
            },
            "stamp_minus_log_time_s": {
                name: s.stamp_minus_log_time_s
                for name, s in stats.inputs.items()
                if not math.isnan(s.stamp_minus_log_time_s)
            },
            "duration_s": self.duration_s,
            "wall_s": self.wall_s,
            "setup_s": self.setup_s,
            "realtime_factor": self.duration_s / self.wall_s if self.wall_s > 0 else float("nan"),
            "processing_realtime_factor": (
                self.duration_s / (self.wall_s - self.setup_s)
                if self.wall_s > self.setup_s
                else float("nan")
            ),
            **adaptation_summary(self.estimates),
            **estimate_summary(self.estimates),
            **accuracy(self.estimates, self.truth),
            **({} if self.force_lag is None else {"wheel_force_lag": self.force_lag.report()}),
            **(
                {}
                if self.lateral_balance is None
                else {"lateral_balance": self.lateral_balance.report()}
            ),
            **({} if self.load_split is None else {"load_split": self.load_split.report()}),
            **({} if self.yaw_inertia is None else {"yaw_inertia": self.yaw_inertia.report()}),
        }


def divergence_reasons(stats: PipelineStatistics) -> list[str]:
    """Why a run counts as diverged ([] when it did not).

    Diverged: the filter re-initialised itself (a numerical failure, or an absurd
    estimate withheld), or its NIS over the whole run fails the diagnostics' test
    (``diagnostics.nis_judgement``) on the high side: innovations larger than the
    filter expects. A NIS only below the band is ``nis_note``'s, not a divergence.
    """
    reasons = []
    if stats.divergences:
        reasons.append(f"the filter re-initialised itself {stats.divergences}x (diverged)")
    consistent, mean, high = nis_judgement(
        stats.nis_sum, stats.nis_dof_sum, stats.nis_steps, stats.nis_high
    )
    if not consistent and not _nis_only_low(mean, high):
        reasons.append(
            f"NIS inconsistent: mean per dof {mean:.2f}, {100 * high:.1f} % of updates above "
            "their 99 % quantile"
        )
    return reasons


def _nis_only_low(mean: float, high: float) -> bool:
    return mean < NIS_MEAN_BAND[0] and high <= NIS_HIGH_FRACTION


def nis_note(stats: PipelineStatistics) -> str:
    """What a NIS below the diagnostics' band says ("" when it is not below it).

    Innovations much smaller than the filter expects: R (or Q) larger than the data
    need. The estimate can still be good (a tuning may choose it); its published
    variances are then pessimistic. The node's diagnostics warn about it.
    """
    consistent, mean, high = nis_judgement(
        stats.nis_sum, stats.nis_dof_sum, stats.nis_steps, stats.nis_high
    )
    if consistent or not _nis_only_low(mean, high):
        return ""
    return (
        f"NIS low: mean per dof {mean:.2f}, below {NIS_MEAN_BAND[0]:g}: the configured noise "
        "(R or Q) is larger than the innovations need, so the published variances are "
        "pessimistic; the node's diagnostics warn about it (not a divergence)"
    )


def replay_bag(
    bag: Path | str,
    config: Configuration,
    progress: Callable[[int], None] | None = None,
    pipeline_factory: Callable[[Configuration], EstimationPipeline] = EstimationPipeline,
) -> ReplayResult:
    """Run ``config``'s estimator over ``bag``.

    Args:
        bag: rosbag2 directory, .mcap or .db3.
        config: the validated configuration.
        progress: called with the number of messages handled since the last call.
        pipeline_factory: builds the pipeline (a subclass may observe the estimator).

    Raises:
        BagError: missing, empty or corrupt bag, or a needed topic is absent.
    """
    # The replay allocates millions of short-lived objects and no reference cycles;
    # the cyclic collector's scans cost ~30 % of a replay (re-enabled on exit).
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _replay(Path(bag), config, progress, pipeline_factory)
    finally:
        if gc_was_enabled:
            gc.enable()


def _replay(
    bag: Path,
    config: Configuration,
    progress: Callable[[int], None] | None,
    pipeline_factory: Callable[[Configuration], EstimationPipeline],
) -> ReplayResult:
    """``replay_bag`` with the garbage collector off."""
    started = time.perf_counter()
    pipeline = pipeline_factory(config)
    setup = time.perf_counter() - started
    topic_to_input = {config.topics[name]: name for name in pipeline.inputs()}
    required = {topic: INPUT_TYPES[name] for topic, name in topic_to_input.items()}
    try:
        contents = read_contents(bag, required, TRUTH_TOPICS)
    except TopicError as error:
        absent = {topic for topic, _ in error.missing}
        wheels = {topic for topic, name in topic_to_input.items() if name.startswith("wheel_")}
        if not absent <= wheels or absent == wheels:
            raise BagError(topic_hint(error, topic_to_input)) from None
        # a wheel whose bearing was not recorded: replayed without it, as the node runs
        # on the wheels that publish (every step degraded, said by the report's notes)
        required = {topic: kind for topic, kind in required.items() if topic not in absent}
        contents = read_contents(bag, required, TRUTH_TOPICS)
    truth = TruthCollector()
    for topic, log_times in contents.log_times.items():  # order of first message, as add()
        if topic in contents.values:
            truth.add_arrays(topic, log_times, contents.values[topic])
    if progress is not None:
        progress(sum(len(values) for values in contents.values.values()))
    log = EstimateLog()
    append = log.append
    inputs = [(topic_to_input[topic], message) for topic, message in contents.messages]
    for name, offset in stamp_offsets(inputs, contents.log_times, topic_to_input).items():
        pipeline.statistics.inputs[name].stamp_minus_log_time_s = offset
    for topic, frame_id in contents.first_frame_ids.items():
        pipeline.statistics.inputs[topic_to_input[topic]].first_frame_id = frame_id
    ingest_many = pipeline.ingest_many
    # Batches bound the estimates held at once; the progress is reported per batch.
    for start in range(0, len(inputs), _BATCH):
        batch = inputs[start : start + _BATCH]
        for estimate in ingest_many(batch):
            append(estimate)
        if progress is not None:
            progress(len(batch))
    for estimate in pipeline.flush():
        append(estimate)
    steer_topic = config.topics[STEERING]
    # position[:4] of each steering message (accepted or not), in log order
    steer = [message.position[:4] for topic, message in contents.messages if topic == steer_topic]
    steer_ns = contents.log_times.get(steer_topic, np.zeros(0, dtype=np.int64))
    imu_topic = config.topics["imu"]
    imu_ay = [
        float(getattr(getattr(message, "linear_acceleration", None), "y", np.nan))
        for topic, message in contents.messages
        if topic == imu_topic
    ]
    imu_ns = contents.log_times.get(imu_topic, np.zeros(0, dtype=np.int64))
    first_ns, last_ns = contents.first_log_ns, contents.last_log_ns
    wall = time.perf_counter() - started
    t_ay, ay = truth.get("/ground_truth/lateral_acceleration")
    return ReplayResult(
        bag=bag,
        estimates=log.arrays(),
        truth=truth,
        statistics=pipeline.statistics,
        state_names=pipeline.estimator.state_names,
        wall_s=wall,
        setup_s=setup,
        duration_s=((last_ns or 0) - (first_ns or 0)) * 1e-9,
        steer_time=steer_ns * 1e-9,
        steer=np.asarray(steer, dtype=float).reshape(-1, 4) if steer else np.zeros((0, 4)),
        lateral_acceleration_time=t_ay,
        lateral_acceleration=ay,
        imu_time=imu_ns * 1e-9 if len(imu_ns) == len(imu_ay) else np.zeros(0),
        imu_lateral_acceleration=np.asarray(imu_ay) if len(imu_ns) == len(imu_ay) else np.zeros(0),
    )


def topic_hint(error: TopicError, topic_to_input: dict[str, str]) -> str:
    """``error``'s text with the ``--set`` of each topic parameter that would find its topic.

    A candidate is the bag's only topic of the type, or the one whose name ends with
    the configured name (the same topics under a namespace: /car1/imu/data for
    imu/data); without one the parameter is named.
    """
    fixes, unknown = [], []
    for topic, same_type in error.missing:
        parameter = TOPIC_PARAMETERS[topic_to_input[topic]]
        suffix = "/" + topic.strip("/")
        ending = [t for t in same_type if t.endswith(suffix)]
        found = ending if len(ending) == 1 else same_type if len(same_type) == 1 else []
        if found:
            fixes.append(f"--set {parameter}={found[0]}")
        else:
            unknown.append(parameter)
    hints = []
    if fixes:
        hints.append(f"{' '.join(fixes)} would read {'them' if len(fixes) > 1 else 'it'}")
    if unknown:
        hints.append(
            f"{', '.join(unknown)} name{'s the topic' if len(unknown) == 1 else ' the topics'}"
        )
    return f"{error}; {'; '.join(hints)}"


OFFSET_SAMPLES = 256
"""Messages per input whose stamps ``stamp_offsets`` compares with their log times."""


def stamp_offsets(
    inputs: list[tuple[str, Any]],
    log_times: dict[str, np.ndarray],
    topic_to_input: dict[str, str],
) -> dict[str, float]:
    """Per input, the median of header stamp minus log time, s, over evenly spaced messages.

    One clock stamps every input when these agree (the recorder's latency apart);
    an input off by seconds is on another clock (``health_notes.clock_notes``).
    Messages without a readable positive stamp are left out.
    """
    by_name: dict[str, list[Any]] = {}
    for name, message in inputs:
        by_name.setdefault(name, []).append(message)
    offsets = {}
    for topic, name in topic_to_input.items():
        messages = by_name.get(name, [])
        times = log_times.get(topic)
        if not messages or times is None or len(times) != len(messages):
            continue
        differences = []
        for k in np.unique(np.linspace(0, len(messages) - 1, OFFSET_SAMPLES).astype(int)):
            try:
                stamp = messages[k].header.stamp
                ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
            except (AttributeError, TypeError, ValueError):
                continue
            if ns > 0:
                differences.append(ns - int(times[k]))
        if differences:
            offsets[name] = float(np.median(differences)) * 1e-9
    return offsets


def count_messages(bag: Path, config: Configuration) -> int:
    """Messages a replay of ``bag`` will read (for the progress bar)."""
    topics = {config.topics[name] for name in INPUT_TYPES if name in config.topics}
    return message_count(bag, {t: "" for t in topics | set(TRUTH_TOPICS)})
