"""``vse-replay``: run the estimator over bags offline, with a report, a table and a plot.

    vse-replay BAG... --params config/FILE.yaml [--model bicycle|four_wheel]
        [--set name=value ...] [--backend filterpy] [--output OUT.mcap]
        [--report REPORT.json] [--plot REPORT.png] [--jobs N]

With several bags, ``--output`` and ``--plot`` name directories that get one file
per bag (``<bag stem>.mcap`` / ``.png``); REPORT.json always holds one entry per bag.
Exit status: 0 on success, 2 on a usage, parameter or bag error (the message names
the file and the topic).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from vehicle_state_estimator import cli_help
from vehicle_state_estimator.parameters import (
    Configuration,
    build_configuration,
    load_yaml,
    parse_override,
)
from vehicle_state_estimator.replay.bag_source import BagError


def _parser() -> argparse.ArgumentParser:
    parser = cli_help.parser(
        "vse-replay",
        "Replay bags through the vehicle state estimator (the node's code path, without "
        "ROS): report, plot and an output bag of the estimates.",
    )
    parser.add_argument("bags", nargs="+", type=Path, help="rosbag2 directory, .mcap or .db3")
    parser.add_argument(
        "--params",
        type=Path,
        help="ROS 2 parameter YAML (the section keyed /**: or vehicle_state_estimator:)",
    )
    parser.add_argument(
        "--model",
        choices=("bicycle", "four_wheel"),
        help="model instead of the YAML's (its Q, R, x0, P0 then take the model's defaults)",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help=cli_help.SET_HELP
    )
    parser.add_argument(
        "--backend",
        choices=("numba", "numpy", "filterpy"),
        help="UKF backend instead of the YAML's ukf_backend",
    )
    parser.add_argument(
        "--output",
        type=Path,
        help="output bag (.mcap) with the estimates (a directory with several bags)",
    )
    parser.add_argument("--report", type=Path, help="REPORT.json with the accuracy figures")
    parser.add_argument(
        "--plot", type=Path, help="PNG of estimate against truth (a directory with several bags)"
    )
    parser.add_argument("--jobs", type=int, default=0, help="parallel processes (0: auto)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    return parser


def configuration_from_args(args: argparse.Namespace) -> Configuration:
    """YAML, then --model/--backend, then --set overrides -> validated configuration."""
    values: dict[str, Any] = load_yaml(args.params) if args.params else {}
    if args.model:
        values["model"] = args.model
        if not args.params or load_yaml(args.params).get("model") != args.model:
            # Q, R, x0, P0 of a YAML belong to its model; another model takes its defaults.
            for name in (
                "process_noise",
                "measurement_noise",
                "initial_state",
                "initial_covariance",
            ):
                values.pop(name, None)
    if args.backend:
        values["ukf_backend"] = args.backend
    for text in args.set:
        name, value = parse_override(text)
        values[name] = value
    return build_configuration(values)


def _target(base: Path | None, bag: Path, several: bool, suffix: str) -> Path | None:
    if base is None:
        return None
    return base / f"{bag.name.split('.')[0]}{suffix}" if several else base


def _run_one(
    bag: Path,
    config: Configuration,
    output: Path | None,
    plot: Path | None,
    show_progress: bool,
) -> dict[str, Any]:
    from vehicle_state_estimator.replay.run import count_messages, replay_bag

    progress = None
    bar = None
    run = replay_bag
    if config.filter.backend == "numba":  # the batch path: decoded once (cached), compiled loop
        from vehicle_state_estimator.replay.batch import replay_bag_batch as run

        show_progress = False
    if show_progress:
        from tqdm import tqdm

        bar = tqdm(total=count_messages(bag, config), unit="msg", desc=bag.name, leave=False)
        progress = bar.update
    try:
        result = run(bag, config, progress)
    finally:
        if bar is not None:
            bar.close()
    if output is not None:
        from vehicle_state_estimator.replay.output_bag import write_estimates

        if output.exists():
            output.unlink()
        write_estimates(output, result.estimates, config.frame_id, config.values["frames.cog_x"])
    if plot is not None:
        from vehicle_state_estimator.replay.plot import plot_replay

        plot.parent.mkdir(parents=True, exist_ok=True)
        plot_replay(result, plot, f"{bag.name}: {config.filter.model}")
    report = result.report()
    report["model"] = config.filter.model
    report["measure_velocity"] = config.filter.measure_velocity
    report["backend"] = config.filter.backend
    return report


def _fmt(value: Any, digits: int = 3) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.{digits}f}"
    return str(value)


def results_table(reports: Sequence[dict[str, Any]]) -> str:
    """Markdown table: one row per bag with sideslip and stiffness errors and speed."""
    lines = [
        "| bag | model | sideslip RMS [deg] | max [deg] | truth RMS [deg] | RMS/truth | "
        "stiffness rel. RMS | realtime x |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in reports:
        stiffness = r.get("cornering_stiffness", {})
        tyres = ", ".join(f"{t}: {_fmt(v['relative_rms'], 2)}" for t, v in stiffness.items())
        model = r["model"] + (" +velocity" if r.get("measure_velocity") else "")
        lines.append(
            f"| {Path(r['bag']).name} | {model} | {_fmt(r.get('sideslip_rms_deg', math.nan))} | "
            f"{_fmt(r.get('sideslip_max_abs_deg', math.nan))} | "
            f"{_fmt(r.get('sideslip_truth_rms_deg', math.nan))} | "
            f"{_fmt(r.get('sideslip_rms_ratio', math.nan), 2)} | {tyres} | "
            f"{_fmt(r['realtime_factor'], 1)} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vse-replay``."""
    args = _parser().parse_args(argv)
    try:
        config = configuration_from_args(args)
    except (OSError, ValueError) as error:
        print(f"vse-replay: error: {error}", file=sys.stderr)
        return 2
    several = len(args.bags) > 1
    for directory in (args.output, args.plot):
        if several and directory is not None:
            directory.mkdir(parents=True, exist_ok=True)
    jobs = args.jobs or min(len(args.bags), os.cpu_count() or 1)
    tasks = [
        (
            bag,
            config,
            _target(args.output, bag, several, ".mcap"),
            _target(args.plot, bag, several, ".png"),
            not args.quiet and not several and sys.stderr.isatty(),
        )
        for bag in args.bags
    ]
    reports: list[dict[str, Any]] = []
    try:
        if jobs > 1 and several:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                reports = list(pool.map(_run_one, *zip(*tasks, strict=True)))
        else:
            reports = [_run_one(*task) for task in tasks]
    except BagError as error:
        print(f"vse-replay: error: {error}", file=sys.stderr)
        return 2
    if args.report is not None:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(json.dumps({"bags": reports}, indent=2, allow_nan=True) + "\n")
    if not args.quiet:
        print(results_table(reports))
    return 0


if __name__ == "__main__":
    sys.exit(main())
