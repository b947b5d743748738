"""``vse-benchmark`` section ``batch``: the batch path against the per-message replay.

On a 1 kHz four-wheel-sensor bag (``benchmark.REPLAY_BAG``) per model, in one
process, median of ``repeats`` warm runs each:

- ``per_message``: ``replay.run.replay_bag`` (reader -> adapters -> assembler ->
  ``Estimator.step`` per step), decoding included: today's path;
- ``trial``: one ``CompiledRunner.run`` over the decoded arrays (what a
  ``vse-tune`` trial costs per bag, setup of the constants included);
- ``replay_cold``: ``replay_bag_batch`` without the cache: the per-message replay
  with its estimator recorded (what ``vse-replay`` costs on a bag it has not seen
  with these parameters);
- ``replay_cached``: ``replay_bag_batch`` with the arrays in the cache (what
  ``vse-replay`` costs on a bag it has seen, hashing the bag included).

Each figure is a realtime factor (bag duration / wall time) and a ratio against
``per_message`` of the same run. One core: nothing here runs in parallel.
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


def _median_time(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _figures(bag: Path, config: Any, repeats: int) -> dict[str, float]:
    """The four timings of one model on ``bag`` as realtime factors and ratios."""
    from vehicle_state_estimator.replay.arrays_cache import load_arrays
    from vehicle_state_estimator.replay.batch import CompiledRunner, replay_bag_batch
    from vehicle_state_estimator.replay.run import replay_bag

    arrays = load_arrays(bag, config)
    duration = arrays.duration_s
    replay_bag(bag, config)  # warm every kernel and the file cache
    CompiledRunner(config.filter).run(arrays)
    timings = {
        "per_message": _median_time(lambda: replay_bag(bag, config), repeats),
        "trial": _median_time(lambda: CompiledRunner(config.filter).run(arrays), repeats),
        "replay_cold": _median_time(
            lambda: replay_bag_batch(bag, config, use_cache=False), repeats
        ),
        "replay_cached": _median_time(lambda: replay_bag_batch(bag, config), repeats),
    }
    base = timings["per_message"]
    return {
        "steps": len(arrays),
        "duration_s": duration,
        **{f"{k}_realtime_factor": duration / v for k, v in timings.items()},
        **{f"{k}_over_per_message": base / v for k, v in timings.items()},
        "trial_us_per_step": timings["trial"] / len(arrays) * 1e6,
    }


def bench_batch(
    steps: int, bag: Path, configs: dict[str, Path], repeats: int = 5
) -> dict[str, dict]:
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
