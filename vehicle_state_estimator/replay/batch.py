"""The batch replay: the estimator over a decoded bag (``StepArrays``), all steps at once.

Two drivers with the same result:

- ``run_reference``: a plain loop calling ``Estimator.step`` on each row's
  ``VehicleSignals`` (any backend; the reference the compiled one is tested
  against, and equal to the per-message replay by construction);
- ``run_compiled``: one numba call over all steps (``batch_kernel.run_steps``;
  numba backend only), which also yields log det S of every update for the
  innovation likelihood.

Both return a ``BatchRun``: the estimate arrays of ``EstimateLog.arrays()`` (what
the report, the plot and the output bag read) and the pipeline's step counters.
``replay_bag_batch`` is ``replay.run.replay_bag`` on this path (decode from the
cache, then ``run_batch``).
"""

from __future__ import annotations

import dataclasses
import gc
import logging
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.replay import batch_kernel as bk
from vehicle_state_estimator.replay.arrays import (
    StepArrays,
    decode_replay,
    log_checks_of,
)
from vehicle_state_estimator.replay.arrays_cache import (
    cached_arrays,
    config_hash,
    decode_and_store,
)
from vehicle_state_estimator.replay.estimate_log import EstimateLog
from vehicle_state_estimator.replay.run import ReplayResult
from vehicle_state_estimator.robustness import implausible
from vehicle_state_estimator.settings import FilterSettings
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf import health
from vehicle_state_estimator.ukf.kernel import StepBuffers

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class StepOutcome:
    """Per step of a compiled run: what ``batch_kernel.run_steps`` decided (its outputs)."""

    code: np.ndarray
    status: np.ndarray
    dof: np.ndarray
    gated: np.ndarray
    published: np.ndarray
    absurd: np.ndarray
    observable: np.ndarray
    check: np.ndarray
    est: np.ndarray


@dataclass
class BatchRun:
    """Estimates and counters of one batch run.

    Attributes:
        estimates: ``EstimateLog.arrays()`` keys (stamp s, sideslip rad, ...,
            ``stiffness/<tyre>`` N/rad).
        log_det: log det S of each step's update (NaN when no update ran).
        nis: v' S^-1 v of each step's update (NaN when no update ran); like
            ``log_det`` one entry per estimator step, published or not.
        steps: steps run or held.
        held: held steps by reason (the estimator's reason texts).
        resets: estimator resets (pipeline restarts and numerical resets).
        covariance_repairs: steps whose covariance was repaired.
    """

    estimates: dict[str, FloatArray]
    log_det: FloatArray
    nis: FloatArray = field(default_factory=lambda: np.zeros(0))
    steps: int = 0
    held: Counter[str] = field(default_factory=Counter)
    resets: int = 0
    covariance_repairs: int = 0
    outcome: StepOutcome | None = None
    """The compiled loop's per-step outputs (None for ``run_reference``)."""

    def innovation_nll(self) -> float:
        """Sum over updates of log det S + v' S^-1 v (the rows present), unitless.

        Twice the negative log-likelihood of the innovations up to the constant
        m log(2 pi) per update: the maximum-likelihood criterion for Q and R.
        """
        ran = np.isfinite(self.log_det)
        return float(np.sum(self.log_det[ran]) + np.sum(self.nis[ran]))

    def updates(self) -> int:
        """Steps with a measurement update (those ``innovation_nll`` sums over)."""
        return int(np.count_nonzero(np.isfinite(self.log_det)))

    def innovation_nll_per_update(self) -> float:
        """``innovation_nll`` divided by ``updates`` (NaN without updates)."""
        updates = self.updates()
        return self.innovation_nll() / updates if updates else math.nan


def run_reference(arrays: StepArrays, settings: FilterSettings) -> BatchRun:
    """``Estimator.step`` row after row, with the pipeline's resets, decisions and counters."""
    estimator = Estimator(settings)
    log = EstimateLog()
    steps = len(arrays)
    run = BatchRun(estimates={}, log_det=np.full(steps, math.nan), nis=np.full(steps, math.nan))
    published = np.zeros(steps, dtype=np.bool_)
    isfinite = math.isfinite
    for k in range(steps):
        if arrays.reset_before[k]:
            estimator.reset()
            run.resets += 1
        estimate = estimator.step(arrays.signals(k))
        hl = estimate.health
        run.steps += 1
        if hl.held:
            run.held[hl.hold_reason or "held"] += 1
        if hl.covariance_repaired:
            run.covariance_repairs += 1
        if hl.reset:
            run.resets += 1
        log_det = getattr(hl, "innovation_log_det", math.nan)
        if hl.nis_dof > 0 and isfinite(log_det):
            run.log_det[k] = log_det
            run.nis[k] = hl.nis
        log.append(estimate)
        if arrays.publishable[k] and not (hl.held or hl.reset):
            variances = bool(arrays.judged[k] or hl.covariance_repaired or hl.gated_rows)
            if implausible(estimate, arrays.max_speed, arrays.max_sideslip, variances):
                estimator.reset()  # the pipeline's reset after an absurd estimate
                run.resets += 1
            else:
                published[k] = True
    run.estimates = _published(log.arrays(), published)
    return run


def _published(estimates: dict[str, FloatArray], mask: np.ndarray) -> dict[str, FloatArray]:
    """The rows of the estimates the pipeline published (all, in a run without faults)."""
    if mask.all():
        return estimates
    return {key: value[mask] for key, value in estimates.items()}


class CompiledRunner:
    """``run_compiled`` with the estimator's constants built once per settings."""

    def __init__(self, settings: FilterSettings) -> None:
        """Build the kernel constants of ``settings`` and the model's compiled loop.

        Raises:
            ValueError: the settings' backend is not numba.
        """
        if settings.backend != "numba":
            raise ValueError(
                f"the compiled batch path needs the numba backend, not {settings.backend}"
            )
        model = get_model(settings.model)
        self._buffers = StepBuffers(settings)
        self._run_steps = bk.runner(model)
        self._settings = settings
        self._model = model
        self._keys = model.stiffness_keys
        self._x0 = np.ascontiguousarray(settings.initial_state, dtype=float)
        self._P0 = np.ascontiguousarray(settings.initial_covariance, dtype=float)

    def run(self, arrays: StepArrays) -> BatchRun:
        """All steps of ``arrays`` in one compiled call, from a fresh filter."""
        buffers, st = self._buffers, self._settings
        mem = buffers.mem.copy()
        n = buffers.n
        mem[:n] = self._x0
        mem[n : n + n * n] = self._P0.ravel()
        steps = len(arrays)
        k = len(self._keys)
        est = np.empty((steps, bk.columns(k)))
        code = np.empty(steps, dtype=np.int64)
        check = np.empty(steps)
        status = np.empty(steps, dtype=np.int64)
        dof = np.empty(steps, dtype=np.int64)
        observable = np.empty(steps, dtype=np.bool_)
        gated = np.empty(steps, dtype=np.int64)
        published = np.empty(steps, dtype=np.bool_)
        absurd = np.empty(steps, dtype=np.bool_)
        self._run_steps(
            buffers.consts, mem, buffers.new_out(), self._x0, self._P0,
            bool(st.measure_velocity), float(st.min_speed), float(st.resume_after_hold),
            arrays.dt, arrays.speed,
            arrays.yaw_rate, arrays.sensor_vx, arrays.sensor_vy, arrays.steer, arrays.fx,
            arrays.fy, arrays.fz, arrays.reset_before, arrays.publishable, arrays.judged,
            float(arrays.max_speed), float(arrays.max_sideslip), est, code, check, status,
            dof, observable, gated, published, absurd,
        )  # fmt: skip
        held = code != bk.RAN
        failed = status == health.FAILED
        o_stiff, o_var, o_vel, o_vcov = (
            buffers.o_stiff,
            buffers.o_var,
            buffers.o_vel,
            buffers.o_vcov,
        )
        estimates: dict[str, FloatArray] = {
            "stamp": arrays.stamp_ns * 1e-9,
            "sideslip": est[:, bk.O_SIDESLIP].copy(),
            "sideslip_variance": est[:, bk.O_SIDESLIP_VARIANCE].copy(),
            "velocity": est[:, o_vel : o_vel + 3].copy(),
            "velocity_covariance": est[:, o_vcov : o_vcov + 9].reshape(-1, 3, 3).copy(),
            "held": held,
            "nis": np.where(held | failed, math.nan, est[:, bk.O_NIS]),
            "nis_dof": dof,
            "observable": observable & ~held,
            # FilterHealth.excitation: NaN on held and reset steps (their health has none)
            "excitation": np.where(held | failed, math.nan, est[:, bk.O_EXCITATION]),
            "steering_offset": np.where(held | failed, math.nan, est[:, bk.O_STEER_OFFSET]),
            "yaw_rate_bias": np.where(held | failed, math.nan, est[:, bk.O_YAW_RATE_BIAS]),
            "mass": np.where(held | failed, math.nan, est[:, bk.O_MASS]),
            "lateral_force_offset": np.where(
                (held | failed)[:, None], math.nan, est[:, bk.O_FY_OFFSET : bk.O_FY_OFFSET + 4]
            ),
        }
        for j, key in enumerate(self._keys):
            estimates[f"stiffness/{key}"] = est[:, o_stiff + j].copy()
        del o_var
        log_det = np.where(held | failed | (dof == 0), math.nan, est[:, bk.O_LOG_DET])
        run = BatchRun(
            estimates=_published(estimates, published),
            log_det=log_det,
            nis=np.where(np.isfinite(log_det), est[:, bk.O_NIS], math.nan),
            steps=steps,
        )
        run.resets = int(
            np.count_nonzero(arrays.reset_before)
            + np.count_nonzero(failed & ~held)
            + np.count_nonzero(absurd)
        )
        run.outcome = StepOutcome(
            code, status, dof, gated, published, absurd, observable, check, est
        )
        run.covariance_repairs = int(np.count_nonzero((status == health.REPAIRED) & ~held))
        for i in np.flatnonzero(held):
            reason = bk.hold_reason(
                int(code[i]), float(arrays.dt[i]), float(check[i]), st, self._model
            )
            run.held[reason] += 1
        return run


def run_compiled(arrays: StepArrays, settings: FilterSettings) -> BatchRun:
    """All steps in one compiled call (numba backend)."""
    return CompiledRunner(settings).run(arrays)


def run_batch(arrays: StepArrays, settings: FilterSettings) -> BatchRun:
    """``run_compiled`` for the numba backend, ``run_reference`` for the others."""
    if settings.backend == "numba":
        return run_compiled(arrays, settings)
    return run_reference(arrays, settings)


@dataclass
class BatchReplayResult(ReplayResult):
    """A ``ReplayResult`` that says which path made it (``replay_path`` in the report)."""

    path: str = "batch"

    def report(self) -> dict[str, Any]:
        """``ReplayResult.report`` with ``replay_path``: batch, or per-message and why."""
        return {**super().report(), "replay_path": self.path}


def replay_bag_batch(
    bag: Path,
    config: Configuration,
    progress: Callable[[int], None] | None = None,
    use_cache: bool = True,
) -> ReplayResult:
    """``replay_bag`` on the batch path: the compiled loop over the cached arrays.

    Arrays cached for exactly this configuration and code
    (``arrays_cache.config_hash``) are replayed by the compiled loop with the
    statistics the per-message replay recorded with them. Otherwise, or when the
    backend is not numba, this is the per-message replay itself
    (``decode_replay``), whose arrays are then cached; the report's
    ``replay_path`` says which. The bag's messages go through the node's
    adapters and step assembler only, so that there is one implementation of
    each. ``progress`` is called once, with the number of steps.

    Raises:
        BagError: missing, empty or corrupt bag, or a needed topic is absent.
    """
    started = time.perf_counter()
    if config.filter.backend != "numba":
        return _per_message(bag, config, progress, use_cache, "backend is not numba")
    arrays = cached_arrays(bag, config) if use_cache else None
    if arrays is None or arrays.recorded_with != config_hash(config):
        return _per_message(bag, config, progress, use_cache, "first replay of this bag")
    gc_was_enabled = gc.isenabled()
    gc.disable()  # as replay_bag
    try:
        setup_started = time.perf_counter()
        runner = CompiledRunner(config.filter)
        # numba compiles (or loads) the loop at its first call: one step here, so that
        # the setup counts it and the realtime factor does not
        runner.run(arrays.first(1))
        setup = time.perf_counter() - setup_started
        run = runner.run(arrays)
        wall = time.perf_counter() - started
    finally:
        if gc_was_enabled:
            gc.enable()
    if progress is not None:
        progress(len(arrays))
    truth = arrays.truth_collector()
    t_ay, ay = truth.get("/ground_truth/lateral_acceleration")
    return BatchReplayResult(
        bag=bag,
        estimates=run.estimates,
        truth=truth,
        statistics=arrays.statistics,
        state_names=get_model(config.filter.model).state_names,
        wall_s=wall,
        setup_s=setup,
        duration_s=arrays.duration_s,
        steer_time=arrays.steer_time,
        steer=arrays.steer_positions,
        lateral_acceleration_time=t_ay,
        lateral_acceleration=ay,
        path="batch (cached arrays)",
        **log_checks_of(arrays, config),
    )


def _per_message(
    bag: Path,
    config: Configuration,
    progress: Callable[[int], None] | None,
    use_cache: bool,
    why: str,
) -> ReplayResult:
    """The per-message replay (its arrays cached), its report saying ``why``."""
    _LOG.info("%s: replayed message by message: %s", bag, why)
    if use_cache:
        arrays, result = decode_and_store(bag, config)
    else:
        arrays, result = decode_replay(bag, config)
    if progress is not None:
        progress(len(arrays))
    fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(ReplayResult)}
    fields.update(log_checks_of(arrays, config))
    return BatchReplayResult(**fields, path=f"per-message ({why})")
