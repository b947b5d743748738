"""``vse-benchmark`` section ``batch``: the batch path against the per-message replay.

On a 1 kHz four-wheel-sensor bag (``benchmark.REPLAY_BAG``) per model, in one
process, median of ``repeats`` warm runs each:

- ``per_message``: ``replay.run.replay_bag`` (reader -> adapters -> assembler ->
  ``Estimator.step`` per step), decoding included: today's path;
- ``trial``: one ``CompiledRunner.run`` over the decoded arrays (what a
  ``vse-tune`` trial costs per bag, setup of the constants included);
- ``replay_cold``: ``replay_bag_batch`` without the cache: what ``vse-replay``
  costs on a bag it has not seen, decoding included (the per-message replay, its
  arrays then cached; ``replay_cold_path`` says which path ran);
- ``replay_cached``: ``replay_bag_batch`` with the arrays in the cache (what
  ``vse-replay`` costs on a bag it has seen, hashing the bag included).

Each figure is a realtime factor (bag duration / wall time) and a ratio against
``per_message`` of the same run. One core: nothing here runs in parallel.

Where a trial's time goes: ``ukf_step_us_per_step`` is a compiled loop calling only
the model's estimator step on the same rows (the UKF: ``ukf/``), and
``loop_us_per_step`` the rest of the trial (the batch loop's holds, resets,
plausibility checks and output copies, and the Python set-up and result arrays): the
difference of two medians timed apart, so noise can hide it (shown as 0, not below).
"""

from __future__ import annotations

import gc
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.ukf.step import START_FRESH, START_RUNNING


def _median_time(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _steps_only(
    consts: Any, mem: Any, out: Any, dt: Any, speed: Any, yaw_rate: Any, sensor_vx: Any,
    sensor_vy: Any, steer: Any, fx: Any, fy: Any, fz: Any,
) -> None:  # fmt: skip
    """The model's estimator step on every row, nothing else (bound per model).

    As the trial calls it: the views built once (``ukf.kernel`` module docstring).
    """
    views = step_views(consts, mem, out)  # noqa: F821 - bound by ``_ukf_only``
    start = START_FRESH
    for k in range(dt.shape[0]):
        step_on_views(  # noqa: F821 - bound by ``_ukf_only``
            start, steer[k], fx[k], fy[k], fz[k], speed[k], yaw_rate[k], sensor_vx[k],
            sensor_vy[k], dt[k], consts, views,
        )  # fmt: skip
        start = START_RUNNING


def _ukf_only(config: Any, arrays: Any) -> Callable[[], None]:
    """A call running ``_steps_only`` over ``arrays`` from a fresh filter."""
    from vehicle_state_estimator.models import get_model
    from vehicle_state_estimator.ukf.kernel import StepBuffers, make_kernel, model_tag, specialise

    model = get_model(config.filter.model)
    kernel = make_kernel(model)
    loop = specialise(
        _steps_only,
        model_tag(model) + "_bench",
        step_views=kernel.step_views,
        step_on_views=kernel.step_on_views,
    )
    settings = config.filter

    def run() -> None:
        buffers = StepBuffers(settings)
        mem = buffers.mem.copy()
        n = buffers.n
        mem[:n] = settings.initial_state
        mem[n : n + n * n] = np.asarray(settings.initial_covariance).ravel()
        loop(
            buffers.consts, mem, buffers.new_out(), arrays.dt, arrays.speed, arrays.yaw_rate,
            arrays.sensor_vx, arrays.sensor_vy, arrays.steer, arrays.fx, arrays.fy, arrays.fz,
        )  # fmt: skip

    return run


def _figures(bag: Path, config: Any, repeats: int) -> dict[str, Any]:
    """The four timings of one model on ``bag`` as realtime factors and ratios."""
    from vehicle_state_estimator.replay.arrays_cache import load_arrays
    from vehicle_state_estimator.replay.batch import CompiledRunner, replay_bag_batch
    from vehicle_state_estimator.replay.run import replay_bag

    arrays = load_arrays(bag, config)
    duration = arrays.duration_s
    replay_bag(bag, config)  # warm every kernel and the file cache
    CompiledRunner(config.filter).run(arrays)
    ukf_only = _ukf_only(config, arrays)
    ukf_only()
    path = replay_bag_batch(bag, config, use_cache=False).report()["replay_path"]
    timings = {
        "per_message": _median_time(lambda: replay_bag(bag, config), repeats),
        "trial": _median_time(lambda: CompiledRunner(config.filter).run(arrays), repeats),
        "ukf_only": _median_time(ukf_only, repeats),  # right after the trial: same load
        "replay_cold": _median_time(
            lambda: replay_bag_batch(bag, config, use_cache=False), repeats
        ),
        "replay_cached": _median_time(lambda: replay_bag_batch(bag, config), repeats),
    }
    base = timings["per_message"]
    steps = len(arrays)
    ukf = timings.pop("ukf_only") / steps * 1e6
    trial = timings["trial"] / steps * 1e6
    return {
        "model": config.filter.model,
        "steps": steps,
        "duration_s": duration,
        **{f"{k}_realtime_factor": duration / v for k, v in timings.items()},
        **{f"{k}_over_per_message": base / v for k, v in timings.items()},
        "replay_cold_path": path,
        "trial_us_per_step": trial,
        "ukf_step_us_per_step": ukf,
        # two medians timed apart: on a loaded machine their difference can cross 0
        "loop_us_per_step": max(0.0, trial - ukf),
    }


def bench_batch(
    steps: int, bag: Path, configs: dict[str, Path], repeats: int = 5
) -> dict[str, Any]:
    """The section on ``bag`` with each model's parameter file (``steps`` is not used)."""
    from vehicle_state_estimator.parameters import build_configuration, load_yaml

    del steps
    if not bag.exists():
        return {"skipped": f"{bag} not found"}
    saved = os.environ.get("VSE_CACHE_DIR")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["VSE_CACHE_DIR"] = cache
        try:
            return {
                model: _figures(bag, build_configuration(load_yaml(path)), repeats)
                for model, path in configs.items()
            }
        finally:
            if saved is None:
                os.environ.pop("VSE_CACHE_DIR", None)
            else:
                os.environ["VSE_CACHE_DIR"] = saved
