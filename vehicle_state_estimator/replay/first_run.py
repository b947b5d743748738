"""The compiled first replay of a bag: arrays from the bytes, steps compiled, the pipeline's counts.

``compiled_replay`` is ``replay.run.replay_bag`` for a bag whose streams need none
of the pipeline's fault handling (``input_columns``, ``stream_steps`` say when):
inputs read into arrays, steps assembled by the compiled assembler, the estimator
run by the compiled batch loop (which also decides, as the pipeline, which steps
are published), and the pipeline's statistics counted from the arrays:

- per input: received = accepted = its messages, first and last stamps, messages
  missed by the stamps (a gap longer than 1.5 expected periods misses
  round(gap / period) - 1);
- per step: valid, or degraded by a repaired covariance or gated rows, or invalid
  (the filter held or failed, or an absurd estimate), with the pipeline's reason
  texts; the NIS sums and the count above the chi-square 99 % quantile.

It returns a reason instead when a bag needs the message-by-message replay.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.pipeline import (
    _NIS_HIGH,
    DEGRADED,
    GAP_FACTOR,
    INVALID,
    VALID,
    PipelineStatistics,
    StepStatus,
    _reason_key,
    expected_inputs,
)
from vehicle_state_estimator.replay import batch_kernel as bk
from vehicle_state_estimator.replay.arrays import StepArrays
from vehicle_state_estimator.replay.input_columns import InputColumns, read_input_columns
from vehicle_state_estimator.replay.stream_steps import REFUSALS, assemble, step_columns
from vehicle_state_estimator.replay.truth import TruthCollector
from vehicle_state_estimator.robustness import robustness_settings
from vehicle_state_estimator.step_assembler import ALL_INPUTS, _TimingNs


def compiled_arrays(
    bag: Path, config: Configuration, types: dict[str, str], optional: dict[str, str]
) -> tuple[StepArrays, InputColumns] | str:
    """The ``StepArrays`` of ``bag`` without a per-message replay, or why not.

    Raises:
        BagError: missing, empty or corrupt bag, or a needed topic is absent.
    """
    inputs = expected_inputs(config)
    columns = read_input_columns(bag, config, inputs, types, optional)
    if isinstance(columns, str):
        return columns
    robust = robustness_settings(config)
    timing = config.timing
    ns = _TimingNs(timing, robust.streams)
    expected = np.array([name in inputs for name in ALL_INPUTS], dtype=np.bool_)
    trigger = ALL_INPUTS.index(timing.trigger)
    steps_max = int(np.count_nonzero(columns.input_id == trigger))
    step_stamp = np.empty(steps_max, dtype=np.int64)
    picked = np.empty((steps_max, len(ALL_INPUTS)), dtype=np.int64)
    steps = assemble(
        columns.input_id, columns.stamp_ns, columns.value, expected, trigger, ns.ahead,
        ns.sync_window, ns.max_step_dt,
        np.array([ns.min_interval[name] for name in ALL_INPUTS], dtype=np.int64),
        np.array([ns.fresh[name] for name in ALL_INPUTS], dtype=np.int64),
        float(robust.streams.max_steer_rate), float(robust.streams.steer_step_tolerance),
        float(timing.nominal_sample_time), GAP_FACTOR * timing.nominal_sample_time,
        step_stamp, picked,
    )  # fmt: skip
    if steps < 0:
        return REFUSALS[steps]
    if steps == 0:
        return "no estimator step"
    stamps = step_stamp[:steps]
    dt = np.empty(steps)
    dt[0] = timing.nominal_sample_time
    dt[1:] = np.diff(stamps) * 1e-9
    values = step_columns(columns.value, picked[:steps])
    none = np.zeros(steps, dtype=np.bool_)
    arrays = StepArrays(
        stamp_ns=stamps.copy(), dt=dt, **values, reset_before=none, published=~none,
        publishable=~none, judged=none.copy(), max_speed=robust.max_speed,
        max_sideslip=robust.max_sideslip,
    )  # fmt: skip
    scan = columns.scan
    arrays.truth = _truth(scan)
    steer_topic = config.topics["steering"]
    arrays.steer_time = scan.log_times.get(steer_topic, np.zeros(0, dtype=np.int64)) * 1e-9
    arrays.steer_positions = columns.raw[steer_topic][:, :4].copy()
    first, last = scan.first_log_ns or 0, scan.last_log_ns or 0
    arrays.duration_s = (last - first) * 1e-9
    return arrays, columns


def _truth(scan: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The truth series as ``replay.run`` collects them (log time s, value)."""
    truth = TruthCollector()
    for topic, log_times in scan.log_times.items():
        if topic in scan.values:
            truth.add_arrays(topic, log_times, scan.values[topic])
    return {key: (series.time, series.value) for key, series in truth.series.items()}


def pipeline_statistics(
    arrays: StepArrays, columns: InputColumns, run: Any, config: Configuration
) -> PipelineStatistics:
    """The pipeline's statistics of a compiled first replay (module docstring)."""
    stats = PipelineStatistics()
    robust = robustness_settings(config)
    for index, name in enumerate(ALL_INPUTS):
        stamps = columns.stamp_ns[columns.input_id == index]
        if not len(stamps):
            continue
        s = stats.inputs[name]
        s.received = s.accepted = len(stamps)
        s.first_stamp_ns, s.last_stamp_ns = int(stamps[0]), int(stamps[-1])
        rate = robust.expected_rates.get(name)
        if rate:
            period = round(1e9 / rate)
            gaps = np.diff(stamps)
            long = gaps[gaps > period + (period >> 1)]
            s.missed = int(np.sum((long + (period >> 1)) // period - 1))
    outcome = run.outcome
    assert outcome is not None  # a compiled run
    held = outcome.code != bk.RAN
    failed = (outcome.status == 2) & ~held
    repaired = (outcome.status == 1) & ~held
    stats.steps = len(arrays)
    stats.held = Counter(run.held)
    stats.resets = stats.divergences = int(
        np.count_nonzero(failed) + np.count_nonzero(outcome.absurd)
    )
    stats.covariance_repairs = int(np.count_nonzero(repaired))
    observable = outcome.observable & ~held
    stats.observable_steps = int(np.count_nonzero(observable))
    stats.last_observable = bool(observable[-1])
    stats.last_stamp = float(arrays.stamp_ns[-1] * 1e-9)
    nis = outcome.est[:, bk.O_NIS]
    counted = (outcome.dof > 0) & ~held & ~failed & np.isfinite(nis)
    dof = outcome.dof[counted]
    stats.nis_sum = float(sum(nis[counted].tolist()))  # in step order, as the pipeline adds
    stats.nis_dof_sum = int(dof.sum())
    stats.nis_steps = int(np.count_nonzero(counted))
    high = np.array(_NIS_HIGH)[np.minimum(dof, 32)]
    stats.nis_high = int(np.count_nonzero(nis[counted] > high))
    stats.nis.extend(zip(nis[counted][-1000:].tolist(), dof[-1000:].tolist(), strict=True))
    names = get_model(config.filter.model).measurement_names(config.filter.measure_velocity)
    special = held | failed | repaired | (outcome.gated != 0) | outcome.absurd
    stats.valid_steps = int(np.count_nonzero(~special))
    level: str = VALID
    reasons: tuple[str, ...] = ()
    for k in np.flatnonzero(special).tolist():
        gated = tuple(n for r, n in enumerate(names) if int(outcome.gated[k]) >> r & 1)
        for row in gated:
            stats.gated[row] += 1
        invalid, degraded = [], []
        if held[k]:
            reason = bk.hold_reason(
                int(outcome.code[k]), float(arrays.dt[k]), float(outcome.check[k]),
                config.filter, get_model(config.filter.model),
            )  # fmt: skip
            invalid.append(f"filter held: {reason}")
        if failed[k]:
            invalid.append("filter re-initialised (numerical divergence)")
        if repaired[k]:
            degraded.append("covariance repaired")
        if gated:
            degraded.append(f"innovation gate refused {', '.join(gated)}")
        if outcome.absurd[k]:
            invalid, degraded = ["absurd estimate"], []
        if invalid:
            stats.invalid_steps += 1
            for reason in invalid:
                stats.invalid[_reason_key(reason)] += 1
            level, reasons = INVALID, tuple(invalid + degraded)
        else:
            stats.degraded_steps += 1
            for reason in degraded:
                stats.degraded[_reason_key(reason)] += 1
            level, reasons = DEGRADED, tuple(degraded)
    if not special[-1]:
        level, reasons = VALID, ()
    stats.status = StepStatus(level, reasons, int(arrays.stamp_ns[-1]))
    return stats
