"""Speed benchmark of one predict + update: numba vs numpy vs filterpy (``vse-benchmark``).

For each model the three backends run side by side in this process on
identical inputs (a model-generated sine-steer run, default noise), timing the
backend step only (``UkfBackend.step``: sigma points, f, h, update, health),
plus the whole ``Estimator.step`` of the numba backend. Reported: microseconds
per step (median, p99) and filterpy / numba ratio.

Section ``estimator_step``: the whole ``Estimator.step`` (signals in, estimate out).
Section ``replay``: realtime factor of ``replay_bag`` on bags/dlc_80kmh.mcap (four-wheel
and bicycle BMW configs) with its break-down per message / step.
Section ``node``: the live node at 1 kHz x 7 topics (EventsExecutor against the default
executor): messages received and dropped, latency, CPU share.
Section ``batch``: a ``vse-tune`` trial and cached / first ``vse-replay`` of the same bag
as realtime factors and ratios against the per-message replay (``--steps`` not used).
Section ``soak`` (not run by default): the node for ``--soak-seconds``, memory growth
and drops.

Sections: ``SECTIONS`` is a list of (name, callable(steps) -> dict); another
section (e.g. the node) is added by appending to it.
"""

from __future__ import annotations

import gc
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from vehicle_state_estimator import cli_help
from vehicle_state_estimator.estimator import Estimator
from vehicle_state_estimator.models import get_model
from vehicle_state_estimator.models.base import pack_signals
from vehicle_state_estimator.models.parameters import SPEED, parameter_vector
from vehicle_state_estimator.models.synthetic import generate, sine_steer
from vehicle_state_estimator.replay.benchmark_batch import bench_batch
from vehicle_state_estimator.settings import BACKEND_NAMES, FilterSettings, default_settings
from vehicle_state_estimator.ukf.backend import StepInputs
from vehicle_state_estimator.ukf.backends import make_backend

MODELS = ("bicycle", "four_wheel")
"""The models the backend and estimator sections time (registry names)."""
_STIFFNESS = {"bicycle": (9.0e4, 1.6e5), "four_wheel": (4.5e4, 4.5e4, 8.0e4, 8.0e4)}


def _stats(samples_s: list[float]) -> dict[str, float]:
    us = np.asarray(samples_s) * 1e6
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def _backend_inputs(settings: FilterSettings, steps: int) -> list[tuple]:
    """Per step (u, p, z, mask) of the generated run, in the model's layout."""
    spec = get_model(settings.model)
    man = generate(
        settings.model,
        steps,
        sine_steer(np.deg2rad(2.0), 0.5, 0.0),
        _STIFFNESS[settings.model],
        seed=3,
    )
    out = []
    m = len(spec.measurement_names(False))
    for s in man.signals:
        p = parameter_vector(settings.vehicle, s.speed)
        u = np.empty(spec.n_input)
        z = np.empty(m)
        spec.step_inputs(pack_signals(s), False, u, z)
        out.append((u, p, z, np.ones(z.size, dtype=np.bool_)))
    return out


def bench_backends(steps: int) -> dict[str, dict]:
    """Time ``UkfBackend.step`` of every backend and model on identical inputs."""
    result: dict[str, dict] = {}
    for model in MODELS:
        base = default_settings(model)
        inputs = _backend_inputs(base, steps)
        rows: dict[str, dict] = {}
        for backend in BACKEND_NAMES:
            s = default_settings(model, backend=backend)
            be = make_backend(s)
            x = np.array(s.initial_state, dtype=float)
            speed_state = get_model(model).speed_state
            if speed_state >= 0:
                x[speed_state] = inputs[0][1][SPEED]
            P = np.array(s.initial_covariance, dtype=float)
            Q = np.array(s.process_noise, dtype=float)
            freeze = np.zeros(x.size, dtype=np.bool_)
            n = steps if backend != "filterpy" else max(200, steps // 5)
            times: list[float] = []
            for u, p, z, mask in inputs[:n]:
                t0 = time.perf_counter()
                r = be.step(x, P, StepInputs(u, p, 1e-3, z, mask, Q, freeze))
                times.append(time.perf_counter() - t0)
                x, P = r.x, r.P
            rows[backend] = {**_stats(times), "steps": n}
        rows["ratio_filterpy_over_numba"] = (
            rows["filterpy"]["median_us"] / rows["numba"]["median_us"]
        )
        rows["ratio_numpy_over_numba"] = rows["numpy"]["median_us"] / rows["numba"]["median_us"]
        result[model] = rows
    return result


def bench_estimator(steps: int) -> dict[str, dict]:
    """Time the whole ``Estimator.step`` (numba backend: signal handling + kernel + Estimate)."""
    result: dict[str, dict] = {}
    for model in MODELS:
        man = generate(
            model, steps, sine_steer(np.deg2rad(2.0), 0.5, 0.0), _STIFFNESS[model], seed=3
        )
        est = Estimator(default_settings(model))
        times = []
        for s in man.signals:
            t0 = time.perf_counter()
            est.step(s)
            times.append(time.perf_counter() - t0)
        result[model] = _stats(times)
    return result


_REPO = Path(__file__).resolve().parents[1]
REPLAY_BAG = _REPO / "bags" / "dlc_80kmh.mcap"
REPLAY_CONFIGS = {
    "four_wheel": _REPO / "config" / "bmw_320i.yaml",
    "bicycle": _REPO / "config" / "bmw_320i_bicycle.yaml",
}


def bench_replay(steps: int, repeats: int = 3) -> dict[str, dict]:
    """Realtime factor of ``replay_bag`` on REPLAY_BAG and where the time goes.

    Per model: ``realtime_factor`` (bag duration / wall time, median of ``repeats``
    runs, decoding included), and the break-down measured phase by phase on the
    same bag with the garbage collector off as in the replay: reading + decoding
    (``iter_messages``: the bulk MCAP reader for .mcap), input adapters + step
    assembler (us per input message), ``Estimator.step`` (us per step).
    ``steps`` is not used (the bag fixes the work).
    """
    from vehicle_state_estimator.parameters import build_configuration, load_yaml
    from vehicle_state_estimator.pipeline import expected_inputs, sample_readers
    from vehicle_state_estimator.replay.bag_source import iter_messages
    from vehicle_state_estimator.replay.run import INPUT_TYPES, replay_bag
    from vehicle_state_estimator.replay.truth import TRUTH_TOPICS
    from vehicle_state_estimator.step_assembler import StepAssembler

    del steps
    if not REPLAY_BAG.exists():
        return {"skipped": f"{REPLAY_BAG} not found"}
    result: dict[str, dict] = {}
    for model, yaml_path in REPLAY_CONFIGS.items():
        config = build_configuration(load_yaml(yaml_path))
        replay_bag(REPLAY_BAG, config)  # warm: kernels, caches, file cache
        factors = []
        for _ in range(repeats):
            factors.append(replay_bag(REPLAY_BAG, config).report()["realtime_factor"])
        topic_to_input = {config.topics[n]: n for n in expected_inputs(config)}
        wanted = {**{t: INPUT_TYPES[n] for t, n in topic_to_input.items()}, **TRUTH_TOPICS}

        gc_was_enabled = gc.isenabled()
        gc.disable()  # as in replay_bag
        try:
            t0 = time.perf_counter()
            decoded = [(t, m) for t, _, m in iter_messages(REPLAY_BAG, wanted)]
            t_read = time.perf_counter() - t0
            raws = decoded
            inputs = [(topic_to_input[t], m) for t, m in decoded if t in topic_to_input]
            readers = sample_readers(config)
            assembler = StepAssembler(config.timing, expected_inputs(config))
            t0 = time.perf_counter()
            assembled = []
            for name, message in inputs:
                assembled.extend(assembler.add(name, readers[name](message)))
            assembled.extend(assembler.flush())
            t_assemble = time.perf_counter() - t0
            estimator = Estimator(config.filter)
            t0 = time.perf_counter()
            for step in assembled:
                estimator.step(step.signals)
            t_estimate = time.perf_counter() - t0
        finally:
            if gc_was_enabled:
                gc.enable()
        result[model] = {
            "realtime_factor": float(np.median(factors)),
            "messages": len(raws),
            "input_messages": len(inputs),
            "steps": len(assembled),
            "read_decode_us_per_msg": t_read / len(raws) * 1e6,
            "adapters_assembler_us_per_input_msg": t_assemble / len(inputs) * 1e6,
            "estimator_us_per_step": t_estimate / len(assembled) * 1e6,
        }
    return result


def bench_node(steps: int) -> dict[str, dict]:
    """The live node at 1 kHz on seven topics, EventsExecutor vs the default executor.

    Separate processes for node, publisher and recorder (``ros.benchmark_node``); ``steps``
    is not used: each executor runs for 5 s of 1 kHz input.
    """
    from vehicle_state_estimator.ros.benchmark_node import compare

    results = compare(rate_hz=1000.0, duration_s=5.0)
    keys = (
        "sent",
        "received",
        "dropped",
        "latency_ms",
        "node_cpu_share",
        "filter_step_time_us_p50",
    )
    return {name: {key: r[key] for key in keys} for name, r in results.items()}


SOAK_SECONDS = 600.0
"""Default duration of the soak section, s."""
_SOAK = {"seconds": SOAK_SECONDS}  # --soak-seconds


def bench_soak(steps: int) -> dict[str, dict]:
    """Soak: the live node for --soak-seconds (10 min) at 1 kHz on its seven inputs.

    Reports the node's RSS growth over the window after the 5 s warm-up (pass: < 5 MB),
    also over its second half and at its peak (queues filling while the node is behind
    stop growing at their depth; a leak goes on), messages dropped in transport (sent -
    received; pass: 0), those the middleware reported lost and those missing by the
    stamps, the input-to-output latency (p50/p99/max: the node's backlog), its CPU share
    and the machine's load average at the start and end of the window: on a shared
    machine a node starved of CPU falls behind, and drops follow once its input queues
    (1 s deep) are full. ``steps`` is not used.
    """
    from vehicle_state_estimator.ros.benchmark_node import run as run_node

    result = run_node("events", 1000.0, _SOAK["seconds"], warmup_s=5.0)
    keys = (
        "duration_s",
        "topics",
        "sent",
        "received",
        "dropped",
        "lost_reported",
        "missed_by_stamps",
        "rejected",
        "node_rss_growth_mb",
        "node_rss_growth_second_half_mb",
        "node_rss_peak_growth_mb",
        "latency_ms",
        "node_cpu_share",
        "load_average",
        "cpu_count",
    )
    summary = {key: result[key] for key in keys}
    summary["dropped_fraction"] = round(result["dropped"] / max(result["sent"], 1), 5)
    summary["pass"] = bool(result["node_rss_growth_mb"] < 5.0 and result["dropped"] == 0)
    return {"events": summary}


SECTIONS: list[tuple[str, Callable[[int], dict]]] = [
    ("ukf_step", bench_backends),
    ("estimator_step", bench_estimator),
    ("replay", bench_replay),
    ("node", bench_node),
    ("batch", lambda steps: bench_batch(steps, REPLAY_BAG, REPLAY_CONFIGS)),
    ("soak", bench_soak),
]
"""Benchmark sections: (name, function(steps) -> JSON-able dict). Append to add one."""


def run(
    steps: int = 5000, sections: Sequence[tuple[str, Callable[[int], dict]]] | None = None
) -> dict[str, dict]:
    """Run every section and return {section name: its numbers}."""
    return {name: fn(steps) for name, fn in (sections or SECTIONS)}


def _print(results: dict[str, dict]) -> None:
    ub = results.get("ukf_step", {})
    for model, rows in ub.items():
        print(f"[ukf_step] {model}: one predict+update, us per step")
        for be in BACKEND_NAMES:
            r = rows[be]
            print(
                f"  {be:9s} median {r['median_us']:9.1f}  p99 {r['p99_us']:9.1f}  "
                f"({r['steps']} steps)"
            )
        print(
            f"  filterpy/numba = {rows['ratio_filterpy_over_numba']:.1f}x, "
            f"numpy/numba = {rows['ratio_numpy_over_numba']:.1f}x"
        )
    for name, data in results.items():
        if name == "ukf_step":
            continue
        for key, val in data.items():
            if isinstance(val, dict) and "median_us" in val:
                print(
                    f"[{name}] {key}: median {val['median_us']:.1f} us, p99 {val['p99_us']:.1f} us"
                )
            elif isinstance(val, dict):
                print(f"[{name}] {key}:")
                for item, figure in val.items():
                    print(f"    {item}: {_shown(figure)}")
            else:
                print(f"[{name}] {key}: {_shown(val)}")


def _shown(value: object) -> str:
    """A figure as printed: floats to 4 significant digits, the rest as they are.

    A dict of figures goes on one line: "p50 1.743, p99 21.51".
    """
    if isinstance(value, dict):
        return ", ".join(f"{key} {_shown(figure)}" for key, figure in value.items())
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry: ``vse-benchmark [--steps N] [--json PATH] [--sections a,b]``."""
    ap = cli_help.parser("vse-benchmark", __doc__.split("\n\n", 1)[1].split("\n\nSections")[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per measurement")
    ap.add_argument("--json", type=str, default=None, help="also write the numbers to this file")
    names = [name for name, _ in SECTIONS]
    ap.add_argument(
        "--sections",
        default=",".join(n for n in names if n != "soak"),
        help=f"comma-separated subset of the sections {', '.join(names)} (default: all but soak)",
    )
    ap.add_argument(
        "--soak-seconds",
        type=float,
        default=SOAK_SECONDS,
        help=f"duration of the soak section, s (default {SOAK_SECONDS:g})",
    )
    args = ap.parse_args(argv)
    _SOAK["seconds"] = args.soak_seconds
    wanted = args.sections.split(",")
    unknown = sorted(set(wanted) - set(names))
    if unknown:
        ap.error(f"unknown section(s): {', '.join(unknown)} (the sections: {', '.join(names)})")
    results = run(max(10, args.steps), [(n, fn) for n, fn in SECTIONS if n in wanted])
    _print(results)
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(
                results,
                fh,
                indent=2,
                default=lambda o: None if (isinstance(o, float) and not math.isfinite(o)) else o,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
