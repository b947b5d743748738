"""``vse-replay``: run the estimator over bags offline, with a report, a table and a plot.

    vse-replay BAG... --params config/FILE.yaml [--model MODEL]
        [--set name=value ...] [--backend filterpy] [--output OUT.mcap]
        [--report REPORT.json] [--plot REPORT.png] [--jobs N]

With several bags, ``--output`` and ``--plot`` name directories that get one file
per bag (``<bag stem>.mcap`` / ``.png``); REPORT.json always holds one entry per bag
that could be replayed, the bags that could not (``failed``), and what reproduces the
run (``run``: params file, each --set, model, backend, package version). Without
--params it runs on the built-in defaults (the study's D-class sedan) and says so on
stderr, naming the shipped files to start from. In the table, a bag without ground
truth reads ``no truth`` and ``-`` in the truth columns.
Exit status: 0 on success; 1 when a run diverged (the filter re-initialised itself
after a numerical failure or an absurd estimate, or its NIS was inconsistent over
the whole bag; the bag is named); 2 on a usage, parameter or bag error (the message
names the file and the topic; the other bags are still replayed and reported) or
when a bag gave no estimate at all (every message refused or every step invalid:
the counts, the first refusal and what to check are said). Refused messages and
unpublished steps above 1 % of a bag's are said on stderr as a note.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import yaml

from vehicle_state_estimator import cli_help, report_json
from vehicle_state_estimator.log_checks.force_lag import lag_advice
from vehicle_state_estimator.log_checks.lateral_balance import balance_advice, unit_advice
from vehicle_state_estimator.log_checks.load_split import split_advice
from vehicle_state_estimator.log_checks.yaw_inertia import inertia_advice
from vehicle_state_estimator.models import model_names
from vehicle_state_estimator.parameters import (
    Configuration,
    NotAParameterFile,
    build_configuration,
    expected_frames,
    load_yaml,
    node_section_keys,
    parse_override,
    split_node_name,
)
from vehicle_state_estimator.replay.bag_source import BagError
from vehicle_state_estimator.replay.delay_choice import PARAMETER as FORCE_DELAY
from vehicle_state_estimator.replay.health_notes import (
    frame_note,
    health_note,
    no_estimate_error,
    rate_note,
    truth_note,
)
from vehicle_state_estimator.robustness import check_configuration, robustness_settings
from vehicle_state_estimator.settings import BACKEND_NAMES
from vehicle_state_estimator.signals import WHEELS

EXIT_DIVERGED, EXIT_ERROR = 1, 2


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
    parser.add_argument("--node", metavar="NAME", help=NODE_HELP)
    parser.add_argument(
        "--model",
        choices=model_names(),
        help="model instead of the YAML's (its Q, R, x0, P0 then take the model's defaults)",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help=cli_help.SET_HELP
    )
    parser.add_argument(
        "--backend",
        choices=BACKEND_NAMES,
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
    parser.add_argument(
        "--force-delay",
        choices=("measure", "keep"),
        default="measure",
        help="measure: time each bag's wheel forces against its yaw rate and, when they lag "
        "by 10 ms or more beyond wheel_force_delay (forces derived from filtered "
        "accelerations), replay it with the measured delay (said on stderr and in the "
        "report); keep: the configured value (also when --set gives it)",
    )
    parser.add_argument("--jobs", type=int, default=0, help="parallel processes (0: auto)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    return parser


def _read_params(path: Path, node: str | None) -> tuple[dict[str, Any], str | None]:
    """``load_yaml`` for ``--node`` (or the default node), every failure a ValueError.

    Without ``--node``, a file none of whose sections applies to
    ``/vehicle_state_estimator`` but which holds exactly one node's section without
    wildcards (``/car1/vehicle_state_estimator:``, a team's per-car file) is read for
    that node, as the node started there would read it.

    Returns:
        (the parameters, a note saying which section was read when it was not the default).
    """
    if not path.is_file():
        raise ValueError(f"--params {path}: no such file")
    try:
        if node is not None:
            name, namespace = split_node_name(node)
            return load_yaml(path, name, namespace), None
        try:
            return load_yaml(path), None
        except NotAParameterFile:
            raise
        except ValueError as error:
            keys = node_section_keys(path)
            if len(keys) != 1 or "*" in keys[0]:
                listed = ", ".join(keys[:8]) or "none"
                raise ValueError(
                    f"{error}; its sections: {listed} (--node NAME reads one of them)"
                ) from None
            name, namespace = split_node_name(keys[0])
            note = f"--params {path}: read the section of node {keys[0]} (the file's only one)"
            return load_yaml(path, name, namespace), note
    except (yaml.YAMLError, AttributeError, TypeError, UnicodeDecodeError) as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ValueError(f"--params {path}: not a ROS 2 parameter YAML file ({first})") from None


NODE_HELP = (
    "the node whose sections of --params apply, e.g. /car1/vehicle_state_estimator "
    "(default: /vehicle_state_estimator, or the file's only node section)"
)


MODEL_OWN = ("process_noise", "measurement_noise", "initial_state", "initial_covariance")
"""Parameters sized by the model: a YAML's belong to its model."""


def configuration_from_args(args: argparse.Namespace, prog: str = "vse-replay") -> Configuration:
    """YAML, then --model/--backend, then --set overrides -> validated configuration.

    Raises:
        ValueError: a file, an override or the set as a whole is invalid (named).
        OSError: the params file cannot be read.
    """
    values: dict[str, Any] = {}
    if args.params:
        values, note = _read_params(args.params, getattr(args, "node", None))
        if note:
            print(f"{prog}: note: {note}", file=sys.stderr)
    file_model = values.get("model")
    if args.model:
        values["model"] = args.model
        if not args.params or file_model != args.model:
            # Q, R, x0, P0 of a YAML belong to its model; another model takes its defaults.
            for name in MODEL_OWN:
                values.pop(name, None)
    if args.backend:
        values["ukf_backend"] = args.backend
    for text in args.set:
        try:
            name, value = parse_override(text)
        except yaml.YAMLError as error:
            first = str(error).strip().splitlines()[0]
            raise ValueError(f"--set {text!r}: the value is not valid YAML ({first})") from None
        if name == "model" and value != values.get("model") and set(MODEL_OWN) & set(values):
            raise ValueError(
                f"--set {text!r}: a model is chosen with --model {value} (its own Q, R, x0 "
                "and P0 then replace the YAML's, which belong to the YAML's model)"
            )
        values[name] = value
    config = build_configuration(values)
    check_configuration(config)
    return config


BAG_SUFFIXES = (".mcap", ".db3")
"""File suffixes of a bag that its outputs' names leave out."""


def output_names(bags: Sequence[Path]) -> list[str]:
    """One distinct file stem per bag, for the outputs of several bags in one directory.

    The bag's name without its .mcap / .db3 suffix (``drive.2024.05.01.mcap`` ->
    ``drive.2024.05.01``; a rosbag2 directory keeps its name); bags of the same name
    in different directories are told apart by their directory (``sim2_sine2``), and
    the same bag given twice by a number (``sine2_2``).
    """
    stems = [b.name[: -len(b.suffix)] if b.suffix in BAG_SUFFIXES else b.name for b in bags]
    names = [
        f"{b.resolve().parent.name}_{stem}" if stems.count(stem) > 1 else stem
        for b, stem in zip(bags, stems, strict=True)
    ]
    seen: dict[str, int] = {}
    unique = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        unique.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return unique


def _target(base: Path | None, name: str, several: bool, suffix: str) -> Path | None:
    if base is None:
        return None
    return base / f"{name}{suffix}" if several else base


def _run_one(
    bag: Path,
    config: Configuration,
    output: Path | None,
    plot: Path | None,
    show_progress: bool,
    measure_delay: bool = False,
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
    choice = None
    if measure_delay and config.filter.backend == "numba" and result.force_lag is not None:
        from vehicle_state_estimator.replay.delay_choice import replay_force_delay

        chosen, choice = replay_force_delay(bag, config, result.force_lag)
        if choice.changed:
            config = chosen
            result = run(bag, config)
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
    if choice is not None:
        report["wheel_force_delay"] = choice.report()
    return report


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vehicle_state_estimator")
    except PackageNotFoundError:
        return "unknown"


def run_description(args: argparse.Namespace, config: Configuration) -> dict[str, Any]:
    """What reproduces the run: inputs, overrides, model, backend, package version."""
    return {
        "params": None if args.params is None else str(args.params),
        "set": list(args.set),
        "model_override": args.model,
        "backend_override": args.backend,
        "model": config.filter.model,
        "measure_velocity": config.filter.measure_velocity,
        "backend": config.filter.backend,
        "package_version": _package_version(),
    }


def is_set(overrides: Sequence[str], name: str) -> bool:
    """``name`` is set by one of the ``--set NAME=VALUE`` overrides."""
    return any(item.split("=", 1)[0].strip() == name for item in overrides)


def force_delay_note(report: dict[str, Any]) -> str:
    """What ``--force-delay measure`` changed for a bag ("" if nothing)."""
    choice = report.get("wheel_force_delay")
    if not choice or choice["chosen_s"] == choice["configured_s"]:
        return ""
    return (
        f"{report['bag']}: replayed with wheel_force_delay {choice['chosen_s']:g} s instead "
        f"of {choice['configured_s']:g} ({choice['reason']}); the node needs "
        f"wheel_force_delay: {choice['chosen_s']:g} in its parameters to match "
        "(--force-delay keep replays as configured)"
    )


def force_lag_note(report: dict[str, Any]) -> str:
    """A hint when a bag's wheel forces lag its yaw rate like filtered ones ("" if not)."""
    lag = report.get("wheel_force_lag")
    if not lag or not lag["determined"] or "wheel_force_delay" in report:
        return ""  # with wheel_force_delay --force-delay measure decided (force_delay_note)
    advice = lag_advice(lag["lag_s"], lag["correlation"], lag["configured_s"], lag["suggested_s"])
    if not advice:
        return ""
    return (
        f"{report['bag']}: {advice} (vse-tune measures it and keeps it only where it scores better)"
    )


def balance_note(report: dict[str, Any]) -> str:
    """A hint when a bag's lateral balance is open (``lateral_balance.balance_advice``)."""
    balance = report.get("lateral_balance")
    if not balance:
        return ""
    cornering = balance.get("cornering_ratio")
    advice = unit_advice(math.nan if cornering is None else cornering, balance["cornering_s"])
    if not advice and balance["determined"]:
        advice = balance_advice(balance["ratio"], balance["steady_s"])
    return f"{report['bag']}: {advice} (REPORT.json lateral_balance)" if advice else ""


def load_split_note(report: dict[str, Any], lf: float, lr: float) -> str:
    """A hint when a bag's wheel loads put the CoG elsewhere (``load_split.split_advice``).

    ``lf``, ``lr``: ``vehicle.cog_to_front_axle``, ``vehicle.cog_to_rear_axle``, m.
    """
    split = report.get("load_split")
    if not split or not split["determined"]:
        return ""
    advice = split_advice(split["front_share"], split["steady_s"], lf, lr)
    return f"{report['bag']}: {advice} (REPORT.json load_split)" if advice else ""


def yaw_inertia_note(report: dict[str, Any], configured: float) -> str:
    """A hint when a bag's forces imply another yaw inertia (``yaw_inertia.inertia_advice``).

    ``configured``: ``vehicle.yaw_inertia``, kg m^2.
    """
    inertia = report.get("yaw_inertia")
    if not inertia or not inertia["determined"]:
        return ""
    advice = inertia_advice(inertia["value"], inertia["correlation"], configured)
    return f"{report['bag']}: {advice} (REPORT.json yaw_inertia)" if advice else ""


ZERO_ERROR_NOTE_ABOVE = 0.1
"""A learnt zero error this far (deg, deg/s) from the configured one is worth a note."""
ZERO_ERROR_NOTES: dict[str, tuple[str, str]] = {
    "steering_offset": (
        "steering_offset_deg",
        "the front road-wheel angles read {used:.3f} deg off (learnt where both axles "
        "carried no lateral force)",
    ),
    "yaw_rate_bias": (
        "yaw_rate_bias_deg_s",
        "the yaw rate reads {used:.3f} deg/s off (learnt while driving straight; or read "
        "it at standstill)",
    ),
}
"""Setting -> (its REPORT.json key, in deg or deg/s; what the note says it reads)."""


def zero_error_note(report: dict[str, Any], name: str, configured: float) -> str:
    """A hint when the filter learnt a sensor zero error ("" if none worth one).

    ``name``: ``steering_offset`` or ``yaw_rate_bias``; ``configured``: the run's
    setting, rad or rad/s. The report's key holds the value in use at the end
    (configured + learnt); the note names the setting that corrects a log's start too.
    """
    key, reads = ZERO_ERROR_NOTES[name]
    used = report.get(key, math.nan)
    if not abs(used - math.degrees(configured)) >= ZERO_ERROR_NOTE_ABOVE:
        return ""
    return (
        f"{report['bag']}: {reads.format(used=used)}; set {name}: {math.radians(used):.6f} "
        "so that the start of every log is corrected too"
    )


FORCE_OFFSET_NOTE_ABOVE = 100.0
"""A learnt Fy offset this large, N, is worth a note (a bearing's zero, not physics)."""


def force_offset_note(
    report: dict[str, Any], configured: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
) -> str:
    """A hint when the filter took a wheel's Fy zero error off ("" if none worth one).

    REPORT.json ``lateral_force_offsets_n`` holds the offsets in use at the end, N
    (``configured``, the run's ``lateral_force_offsets`` FL FR RL RR, plus what
    ``lateral_force_offset_learning_time`` learnt); a learnt part of
    ``FORCE_OFFSET_NOTE_ABOVE`` N or more is a load-sensing bearing's zero (or a
    wheel's toe) to check. The note gives the setting that corrects a log's start too.
    """
    offsets = report.get("lateral_force_offsets_n") or {}
    used = [float(offsets.get(wheel, math.nan)) for wheel in WHEELS]
    learnt = [u - c for u, c in zip(used, configured, strict=True)]
    large = [
        f"{wheel} {value:+.0f} N"
        for wheel, value in zip(WHEELS, learnt, strict=True)
        if abs(value) >= FORCE_OFFSET_NOTE_ABOVE
    ]
    if not large:
        return ""
    setting = ", ".join(f"{u:.0f}" if math.isfinite(u) else "0" for u in used)
    return (
        f"{report['bag']}: the lateral wheel forces read off their zero ({', '.join(large)}; "
        "learnt while driving straight and taken off, REPORT.json lateral_force_offsets_n); "
        "check those bearings' zero, or set lateral_force_offsets: "
        f"[{setting}] so that the start of every log (before 2 s of straight driving) is "
        "corrected too"
    )


SLOW_SETUP_S = 5.0
"""A replay whose setup (building the estimator) took longer than this, s, gets a note."""


def setup_note(report: dict[str, Any]) -> str:
    """Why a replay's setup took long, so that its speed is not misread ("" if it did not).

    The setup (REPORT.json ``setup_s``) is building the estimator: on the first run of an
    install it compiles the numba kernels (up to about a minute on a 2-core machine),
    and on the first replay of a bag already decoded (the second replay of a bag, as
    after ``make demo``) the compiled loop that replays decoded bags, once per model;
    afterwards it loads them from the cache (well under a second).
    """
    setup = report.get("setup_s", 0.0)
    if not setup > SLOW_SETUP_S:
        return ""
    return (
        f"{report['bag']}: {setup:.0f} s of this run built the {report.get('backend', '')} "
        "UKF kernels (the first run of an install compiles them, and the first replay of a "
        "bag already decoded the loop that replays it, once per model; later runs load "
        "them from the cache); the table's realtime factor leaves that out, REPORT.json "
        "realtime_factor counts it"
    )


MASS_NOTE_ABOVE = 0.02
"""The loads' mass this far (relative) from ``vehicle.mass`` is worth a note."""


def mass_note(report: dict[str, Any], configured: float, time_constant: float) -> str:
    """A hint when the wheels carry another mass than ``vehicle.mass`` ("" if not).

    ``configured``: ``vehicle.mass``, kg; ``time_constant``: ``mass_from_loads_time``,
    s (0: the filter used ``vehicle.mass`` and knows no other). The filter already used
    the loads' mass; ``vehicle.mass`` is still what the static loads (a wheel without
    Fz) and a filter with the option off use.
    """
    mass = report.get("mass_kg", math.nan)
    if time_constant <= 0.0 or not abs(mass / configured - 1.0) > MASS_NOTE_ABOVE:
        return ""
    return (
        f"{report['bag']}: the wheels carry {mass:.0f} kg, {100 * (mass / configured - 1):+.1f} "
        f"% off vehicle.mass {configured:.0f} (the filter used the loads' mass, "
        f"mass_from_loads_time); set vehicle.mass: {mass:.0f} for wheels without a load "
        "and for filters without the option"
    )


NO_VALUE = "-"
"""A table cell without a figure (no truth, or nothing to compute it from)."""
NO_TRUTH = "no truth"
"""The first truth column of a bag without ground truth (its sideslip errors are unknown)."""


def _fmt(value: Any, digits: int = 3) -> str:
    """A table cell: a float to ``digits`` decimals, NaN or a missing figure as ``-``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return NO_VALUE
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def results_table(reports: Sequence[dict[str, Any]]) -> str:
    """Markdown table: one row per bag with sideslip and stiffness errors and speed.

    A bag without ground truth (its report has no ``sideslip_rms_deg``) reads
    ``no truth`` in the first error column, with the estimate's own RMS, and ``-`` in
    the other truth columns; any
    other figure that could not be computed (NaN) reads ``-``. ``realtime x`` is the
    bag's duration over the replay's wall time less its one-off setup
    (``processing_realtime_factor``: the first run of an install spends up to a
    minute compiling the kernels, ``setup_note``).
    """
    lines = [
        "| bag | model | sideslip RMS [deg] | max [deg] | truth RMS [deg] | RMS/truth | "
        "stiffness rel. RMS | realtime x |",
        "|---|---|---|---|---|---|---|---|",
    ]
    names = [Path(r["bag"]).name for r in reports]
    for r, name in zip(reports, names, strict=True):
        if names.count(name) > 1:
            name = r["bag"]  # bags of one name from several directories: the path given
        stiffness = r.get("cornering_stiffness", {})
        tyres = ", ".join(f"{t}: {_fmt(v['relative_rms'], 2)}" for t, v in stiffness.items())
        model = r["model"] + (" +velocity" if r.get("measure_velocity") else "")
        rms = _fmt(r["sideslip_rms_deg"]) if "sideslip_rms_deg" in r else NO_TRUTH
        if "sideslip_rms_deg" not in r and "sideslip_estimate_rms_deg" in r:
            rms += f" (estimate RMS {_fmt(r['sideslip_estimate_rms_deg'])})"
        lines.append(
            f"| {name} | {model} | {rms} | "
            f"{_fmt(r.get('sideslip_max_abs_deg'))} | "
            f"{_fmt(r.get('sideslip_truth_rms_deg'))} | "
            f"{_fmt(r.get('sideslip_rms_ratio'), 2)} | {tyres or NO_VALUE} | "
            f"{_fmt(r.get('processing_realtime_factor', r['realtime_factor']), 1)} |"
        )
    return "\n".join(lines)


DEFAULTS_NOTE = (
    "no --params: running on the built-in defaults (the study's D-class sedan, as "
    "config/d_class_sedan.yaml); for a new car start from --params config/four_wheel.yaml "
    "with its vehicle.* block filled in, for the sample bags (a BMW 320i) use "
    "--params config/bmw_320i.yaml"
)
"""Said on stderr when no --params file is given (the defaults diverge on other cars)."""


def _error(text: str) -> None:
    print(f"vse-replay: error: {text}", file=sys.stderr)


FILE_SUFFIXES = (".mcap", ".db3", ".png", ".pdf", ".svg", ".jpg")
"""Suffixes of an output file, which with several bags would name a directory."""


def plot_format(path: Path) -> bool:
    """True when matplotlib writes ``path``'s suffix (png, pdf, svg, ...)."""
    from matplotlib.figure import Figure

    return path.suffix.lstrip(".").lower() in Figure().canvas.get_supported_filetypes()


def _prepare_outputs(args: argparse.Namespace, several: bool) -> str:
    """Create the output directories of several bags; "" or the problem."""
    for option, directory, suffix in (
        ("--output", args.output, ".mcap"),
        ("--plot", args.plot, ".png"),
    ):
        if directory is None:
            continue
        if several and not directory.exists() and directory.suffix.lower() in FILE_SUFFIXES:
            return (
                f"{option} {directory}: with several bags it names a directory that gets one "
                f"file per bag (<bag>{suffix}), not a {directory.suffix} file"
            )
        if not several and option == "--output" and directory.suffix.lower() != suffix:
            return f"{option} {directory}: an MCAP bag is written: name it with .mcap"
        if not several and option == "--plot" and not plot_format(directory):
            return f"{option} {directory}: not a format matplotlib writes (e.g. .png, .pdf, .svg)"
        try:
            if several:
                if directory.exists() and not directory.is_dir():
                    return (
                        f"{option} {directory} exists and is not a directory (with several "
                        "bags it names a directory that gets one file per bag)"
                    )
                directory.mkdir(parents=True, exist_ok=True)
            elif directory.is_dir():
                return f"{option} {directory} is a directory (with one bag it names a file)"
        except OSError as error:
            return f"{option} {directory}: {error.strerror or error}"
    return ""


def _outcome(future: Future[dict[str, Any]] | None, task: tuple[Any, ...]) -> dict[str, Any]:
    """The report of one bag, or {"bag", "error"} when it could not be replayed."""
    bag = task[0]
    try:
        return future.result() if future is not None else _run_one(*task)
    except BagError as error:
        return {"bag": str(bag), "error": str(error)}
    except (OSError, ValueError) as error:
        return {"bag": str(bag), "error": f"{bag}: {error}"}
    except Exception as error:  # noqa: BLE001 - a user gets a line, not a traceback
        return {"bag": str(bag), "error": f"{bag}: unexpected {type(error).__name__}: {error}"}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vse-replay``."""
    args = _parser().parse_args(argv)
    try:
        config = configuration_from_args(args)
    except (OSError, ValueError) as error:
        _error(str(error))
        return EXIT_ERROR
    if args.params is None:
        print(f"vse-replay: note: {DEFAULTS_NOTE}", file=sys.stderr)
    several = len(args.bags) > 1
    problem = _prepare_outputs(args, several)
    if problem:
        _error(problem)
        return EXIT_ERROR
    jobs = args.jobs or min(len(args.bags), os.cpu_count() or 1)
    tasks = [
        (
            bag,
            config,
            _target(args.output, name, several, ".mcap"),
            _target(args.plot, name, several, ".png"),
            not args.quiet and not several and sys.stderr.isatty(),
            args.force_delay == "measure" and not is_set(args.set, FORCE_DELAY),
        )
        for bag, name in zip(args.bags, output_names(args.bags), strict=True)
    ]
    if jobs > 1 and several:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(_run_one, *task) for task in tasks]
            outcomes = [_outcome(f, t) for f, t in zip(futures, tasks, strict=True)]
    else:
        outcomes = [_outcome(None, task) for task in tasks]
    reports = [o for o in outcomes if "error" not in o]
    failed = [o for o in outcomes if "error" in o]
    for entry in failed:
        _error(entry["error"])
    empty = [text for text in map(no_estimate_error, reports) if text]
    for text in empty:
        _error(text)
    for entry in reports:
        if entry.get("diverged"):
            print(
                f"vse-replay: {entry['bag']}: diverged: {'; '.join(entry['divergence'])}",
                file=sys.stderr,
            )
    frames = expected_frames(config)
    robust = robustness_settings(config)
    vehicle = config.filter.vehicle
    for entry in reports:
        notes = (
            setup_note(entry),
            force_delay_note(entry) or force_lag_note(entry),
            zero_error_note(entry, "steering_offset", config.filter.steering_offset),
            zero_error_note(entry, "yaw_rate_bias", config.filter.yaw_rate_bias),
            force_offset_note(entry, config.filter.lateral_force_offsets),
            mass_note(entry, vehicle.mass, config.filter.mass_from_loads_time),
            balance_note(entry),
            load_split_note(entry, vehicle.cog_to_front_axle, vehicle.cog_to_rear_axle),
            yaw_inertia_note(entry, vehicle.yaw_inertia),
            f"{entry['bag']}: {entry['nis_note']}" if entry.get("nis_note") else "",
            "" if no_estimate_error(entry) else health_note(entry),
            truth_note(entry),
            frame_note(entry, frames),
            rate_note(entry, robust.expected_rates, robust.rate_tolerance),
        )
        for note in notes:
            if note:
                print(f"vse-replay: note: {note}", file=sys.stderr)
    if args.report is not None:
        document = {"run": run_description(args, config), "bags": reports, "failed": failed}
        try:
            args.report.parent.mkdir(parents=True, exist_ok=True)
            args.report.write_text(report_json.dumps(document))
        except OSError as error:
            _error(f"--report {args.report}: {error.strerror or error}")
            return EXIT_ERROR
    if not args.quiet and reports:
        print(results_table(reports))
    if failed or empty:
        return EXIT_ERROR
    return EXIT_DIVERGED if any(entry.get("diverged") for entry in reports) else 0


if __name__ == "__main__":
    sys.exit(main())
