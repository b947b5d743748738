"""A bag decoded once into the arrays of everything the estimator is fed (``StepArrays``).

The per-message replay (``replay.run.replay_bag``: bag reader -> ``msg_adapters``
readers -> ``StepAssembler`` -> pipeline -> ``Estimator.step``) runs once over the
bag with its estimator observed: the ``VehicleSignals`` of every estimator step
become one row of the arrays, with the resets the pipeline made before it and
whether the pipeline published its estimate; the pipeline's statistics and the
ground truth are kept beside them. A batch driver (``replay.batch``) then replays
the estimator over the rows, and gets the estimates of the per-message path
because the estimator sees the same numbers in the same order.

The pipeline's decisions that depend only on the messages are recorded: its
resets for timing and inputs (restarts, outages), which steps its message checks
let it publish (``publishable``), which steps it judges for stale inputs, implausible
loads or disagreeing wheel forces (``judged``), the wheel forces it dropped (the
recorded signals are those the estimator got), and its prediction-only sub-steps
through gaps (never published).
Those it takes on the estimates -- a held or failed filter step, an absurd
estimate and the reset after it -- are taken again by the compiled loop of each
run (``batch_kernel``), so a tuning trial with other noise settings gets its own.
The pipeline's statistics are those of the decoding configuration
(``recorded_with``).

What the signals depend on (and so what keys the cache, ``arrays_cache``): the
bag's bytes and the topics, limits, steering, timing and ``measure_velocity`` of
the configuration; not Q, R, the vehicle or the UKF scaling (except the Ackermann
geometry, which the steering reader uses).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from functools import partial
from operator import attrgetter
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.log_checks.force_lag import ForceLag, measure_force_lag
from vehicle_state_estimator.log_checks.lateral_balance import (
    LateralBalance,
    measure_lateral_balance,
)
from vehicle_state_estimator.log_checks.load_split import LoadSplit, measure_load_split
from vehicle_state_estimator.log_checks.yaw_inertia import YawInertia, measure_yaw_inertia
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.pipeline import EstimationPipeline, PipelineStatistics
from vehicle_state_estimator.replay.run import ReplayResult, replay_bag
from vehicle_state_estimator.replay.truth import TruthCollector, TruthSeries
from vehicle_state_estimator.signals import Estimate, FloatArray, VehicleSignals
from vehicle_state_estimator.validity import StepValidity

SCALAR_COLUMNS: tuple[str, ...] = ("dt", "speed", "yaw_rate", "sensor_vx", "sensor_vy")
WHEEL_COLUMNS: tuple[str, ...] = ("steer", "fx", "fy", "fz")


@dataclass
class StepArrays:
    """One row per estimator step of a bag: what ``Estimator.step`` receives there.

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
        reset_before: the pipeline reset the estimator before this step (timing and
            input checks; not the reset after an absurd estimate).
        published: the pipeline published this step's estimate (in the decoding run).
        publishable: the pipeline's message checks allowed publishing this step (False
            for prediction sub-steps and for inputs missing beyond their limits).
        judged: the pipeline judged this step for stale inputs (checks the variances).
        max_speed: the pipeline's plausibility limit of |Vx|, |Vy|, m/s.
        max_sideslip: its plausibility limit of |beta|, rad.
        statistics: the pipeline's statistics at the end of the decoding replay.
        recorded_with: ``arrays_cache.config_hash`` of the decoding configuration.
        truth: truth series key (``TruthCollector`` keys) -> (time s, value).
        steer_time: log time of every steering message, s (for the plot).
        steer_positions: (k, 4) ``position[:4]`` of those messages, rad.
        duration_s: log-time span of the messages read, s.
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
    published: np.ndarray
    publishable: np.ndarray
    judged: np.ndarray
    max_speed: float = math.inf
    max_sideslip: float = math.inf
    statistics: PipelineStatistics | None = None
    recorded_with: str = ""
    truth: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    steer_time: FloatArray = field(default_factory=lambda: np.zeros(0))
    steer_positions: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))
    duration_s: float = 0.0

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    def truth_collector(self) -> TruthCollector:
        """The truth series as the per-message replay collects them."""
        collector = TruthCollector()
        for key, (time, value) in self.truth.items():
            collector.series[key] = TruthSeries(
                np.asarray(time, dtype=float), np.asarray(value, dtype=float)
            )
        return collector

    def signals(self, k: int) -> VehicleSignals:
        """Row ``k`` as the ``VehicleSignals`` the estimator received."""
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

    def first(self, count: int) -> StepArrays:
        """The first ``count`` steps (at most all of them)."""
        return self._part(0, min(max(count, 0), len(self)))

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
        columns = {name: getattr(self, name)[rows].copy() for name in _ROW_FIELDS}
        return StepArrays(
            **columns,
            max_speed=self.max_speed,
            max_sideslip=self.max_sideslip,
            recorded_with=self.recorded_with,
            truth=truth,
            duration_s=float(t1 - t0) if end > begin else 0.0,
        )


_ROW_FIELDS: tuple[str, ...] = (
    "stamp_ns",
    *SCALAR_COLUMNS,
    *WHEEL_COLUMNS,
    "reset_before",
    "published",
    "publishable",
    "judged",
)
"""The per-step fields (sliced by ``head`` / ``tail``)."""


def _split_index(n: int, fraction: float) -> int:
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"split fraction must be in (0, 1), got {fraction}")
    return int(round(n * fraction))


FILTER_INVALID_REASONS = frozenset({"filter held", "filter re-initialised", "absurd estimate"})
"""Reason keys of invalid steps that the estimates decide (the compiled loop's own)."""


class _RecordingEstimator:
    """The pipeline's estimator, wrapped: every step's signals and every reset are kept."""

    def __init__(self, estimator: Estimator) -> None:
        self._estimator = estimator
        self.signals: list[VehicleSignals] = []
        self.reset_before: list[bool] = []
        self.published: list[bool] = []
        self.publishable: list[bool] = []
        self.judged: list[bool] = []
        self.pending: list[tuple[int, Estimate]] = []
        """(step index, estimate) since the pipeline last returned: alive, so ids are unique."""
        self._reset_pending = False
        self.sub_step = False
        """The pipeline is predicting through a gap (its steps are never published)."""
        self.absurd = False
        """The pipeline is resetting after an absurd estimate (the loop does its own)."""

    def __getattr__(self, name: str) -> Any:  # names, settings, retune: the real one's
        return getattr(self._estimator, name)

    def step(self, signals: VehicleSignals) -> Estimate:
        self.signals.append(signals)
        self.reset_before.append(self._reset_pending)
        self._reset_pending = False
        estimate = self._estimator.step(signals)
        self.pending.append((len(self.published), estimate))
        self.published.append(False)
        self.publishable.append(not self.sub_step)
        self.judged.append(False)
        return estimate

    def reset(self) -> None:
        if not self.absurd:
            self._reset_pending = True
        self._estimator.reset()


_HOOKS = ((EstimationPipeline, "_predict_through"), (StepValidity, "judge"))
"""The pipeline's internals the recording wraps (checked at construction)."""


class RecordingPipeline(EstimationPipeline):
    """The node's pipeline with its estimator observed (``_RecordingEstimator``).

    The estimates the pipeline publishes (returns) are matched to the steps that
    made them, so that a batch run can publish the same rows.
    """

    def __init__(self, config: Configuration) -> None:
        missing = [f"{c.__name__}.{name}" for c, name in _HOOKS if not hasattr(c, name)]
        if missing:  # the pipeline was restructured: these hooks must follow it
            raise RuntimeError(f"no {missing}: update RecordingPipeline")
        super().__init__(config)
        self.recorder = _RecordingEstimator(self._estimator)
        self._estimator = self.recorder  # type: ignore[assignment]
        # An absurd estimate resets the real estimator through StepValidity (bound at
        # construction), so the recorder does not see it: the compiled loop does its own.
        self._validity.judge = self._judge  # type: ignore[method-assign]
        self._validity_judge = partial(StepValidity.judge, self._validity)

    def _mark(self, estimates: list[Estimate]) -> list[Estimate]:
        recorder = self.recorder
        ids = {id(e) for e in estimates}
        for index, estimate in recorder.pending:
            if id(estimate) in ids:
                recorder.published[index] = True
        recorder.pending.clear()
        return estimates

    def ingest(self, name: str, message: Any, *args: Any, **kwargs: Any) -> list[Estimate]:
        """``EstimationPipeline.ingest``, noting the estimates it publishes."""
        return self._mark(super().ingest(name, message, *args, **kwargs))

    def ingest_many(self, items: Any, *args: Any, **kwargs: Any) -> list[Estimate]:
        """``EstimationPipeline.ingest_many``, noting the estimates it publishes."""
        return self._mark(super().ingest_many(items, *args, **kwargs))

    def flush(self) -> list[Estimate]:
        """``EstimationPipeline.flush``, noting the estimates it publishes."""
        return self._mark(super().flush())

    def published(self) -> np.ndarray:
        """Per recorded step: its estimate was published."""
        return np.array(self.recorder.published, dtype=np.bool_)

    def _predict_through(self, signals: VehicleSignals) -> VehicleSignals:
        self.recorder.sub_step = True
        try:
            return super()._predict_through(signals)
        finally:
            self.recorder.sub_step = False

    def _judge(
        self,
        step: Any,
        estimate: Estimate,
        input_notes: tuple[str, ...] = (),
        invalid_notes: tuple[str, ...] = (),
    ) -> str:
        """``StepValidity.judge``, noting whether the messages alone made it invalid."""
        invalid = self.statistics.invalid
        before = Counter(invalid)
        level = self._validity_judge(step, estimate, input_notes, invalid_notes)
        recorder = self.recorder
        recorder.judged[-1] = bool(step.stale_inputs) or bool(input_notes or invalid_notes)
        added = invalid - before
        if any(key not in FILTER_INVALID_REASONS for key in added):
            recorder.publishable[-1] = False
        return level


def decode_replay(bag: Path, config: Configuration) -> tuple[StepArrays, ReplayResult]:
    """The per-message replay of ``bag`` (``replay_bag``), with what its estimator received.

    Returns the arrays of every estimator step (signals, resets, published flags,
    truth, the pipeline's statistics) and the replay's own result.

    Raises:
        BagError: missing, empty or corrupt bag, or a needed topic is absent.
    """
    made: list[RecordingPipeline] = []

    def factory(cfg: Configuration) -> RecordingPipeline:
        made.append(RecordingPipeline(cfg))
        return made[-1]

    result = replay_bag(bag, config, pipeline_factory=factory)
    pipeline = made[0]
    recorder = pipeline.recorder
    arrays = _stack(recorder.signals, recorder.reset_before)
    arrays.published = pipeline.published()
    arrays.publishable = np.array(recorder.publishable, dtype=np.bool_)
    arrays.judged = np.array(recorder.judged, dtype=np.bool_)
    arrays.max_speed = pipeline.robustness.max_speed
    arrays.max_sideslip = pipeline.robustness.max_sideslip
    arrays.statistics = result.statistics
    arrays.truth = {key: result.truth.get(key) for key in result.truth.series}
    arrays.steer_time = np.asarray(result.steer_time, dtype=float)
    arrays.steer_positions = np.asarray(result.steer, dtype=float).reshape(-1, 4)
    arrays.duration_s = float(result.duration_s)
    return arrays, result


def decode_bag(bag: Path, config: Configuration) -> StepArrays:
    """``decode_replay``'s arrays.

    Raises:
        BagError: missing, empty or corrupt bag, or a needed topic is absent.
    """
    return decode_replay(bag, config)[0]


def _stack(signals: list[VehicleSignals], reset_before: list[bool]) -> StepArrays:
    """Rows of the recorded signals and the pipeline's resets before them."""
    n = len(signals)

    def column(name: str) -> FloatArray:
        return np.fromiter(map(attrgetter(name), signals), dtype=float, count=n)

    def wheels(name: str) -> FloatArray:
        if n == 0:
            return np.zeros((0, 4))
        return np.array(list(map(attrgetter(name), signals)), dtype=float).reshape(n, 4)

    return StepArrays(
        stamp_ns=np.fromiter(map(attrgetter("stamp_ns"), signals), dtype=np.int64, count=n),
        **{name: column(name) for name in SCALAR_COLUMNS},
        **{name: wheels(name) for name in WHEEL_COLUMNS},
        reset_before=np.array(reset_before, dtype=np.bool_),
        published=np.ones(n, dtype=np.bool_),
        publishable=np.ones(n, dtype=np.bool_),
        judged=np.zeros(n, dtype=np.bool_),
    )


def force_lag_of(arrays: StepArrays, config: Configuration) -> ForceLag:
    """``force_lag.measure_force_lag`` of decoded steps, with ``config``'s vehicle and delay."""
    values = config.values
    return measure_force_lag(
        arrays.stamp_ns * 1e-9,
        arrays.yaw_rate,
        arrays.steer,
        arrays.fx,
        arrays.fy,
        float(values["vehicle.cog_to_front_axle"]),
        float(values["vehicle.cog_to_rear_axle"]),
        float(values["wheel_force_delay"]),
    )


def lateral_balance_of(arrays: StepArrays) -> LateralBalance:
    """``lateral_balance.measure_lateral_balance`` of decoded steps."""
    return measure_lateral_balance(
        arrays.stamp_ns * 1e-9,
        arrays.speed,
        arrays.yaw_rate,
        arrays.steer,
        arrays.fx,
        arrays.fy,
        arrays.fz,
    )


def load_split_of(arrays: StepArrays) -> LoadSplit:
    """``load_split.measure_load_split`` of decoded steps."""
    return measure_load_split(arrays.stamp_ns * 1e-9, arrays.speed, arrays.fx, arrays.fz)


def yaw_inertia_of(arrays: StepArrays, config: Configuration) -> YawInertia:
    """``yaw_inertia.measure_yaw_inertia`` of decoded steps, with ``config``'s geometry."""
    vehicle = config.filter.vehicle
    return measure_yaw_inertia(
        arrays.stamp_ns * 1e-9,
        arrays.yaw_rate,
        arrays.steer,
        arrays.fx,
        arrays.fy,
        vehicle.cog_to_front_axle,
        vehicle.cog_to_rear_axle,
        vehicle.track_front,
        vehicle.track_rear,
    )


def log_checks_of(arrays: StepArrays, config: Configuration) -> dict[str, Any]:
    """The whole-log checks of decoded steps as ``ReplayResult`` fields.

    ``force_lag``, ``lateral_balance``, ``load_split`` and ``yaw_inertia`` (``log_checks``).
    """
    return {
        "force_lag": force_lag_of(arrays, config),
        "lateral_balance": lateral_balance_of(arrays),
        "load_split": load_split_of(arrays),
        "yaw_inertia": yaw_inertia_of(arrays, config),
    }
