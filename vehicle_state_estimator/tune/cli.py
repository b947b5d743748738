"""``vse-tune``: Q and R (and any named parameter) from a team's own logs.

    vse-tune BAG... --params BASE.yaml [--model bicycle|four_wheel] [--set NAME=VALUE ...]
        --objective truth|innovation --trials N [--jobs N] [--storage URL] [--study NAME]
        [--test BAG... | --split FRACTION] [--space NAME=LOW:HIGH ...] [--sampler tpe|cmaes]
        [--force-delay measure|keep] --output TUNED.yaml --report TUNE.json [--plot TUNE.png]

Each bag is decoded once (cached on disk by content); every trial runs the compiled
estimator over the decoded steps. Before the search, ``wheel_force_delay`` is measured
on the training bags and kept when it lowers the objective (``tune.force_delay``);
with forces smooth from step to step (derived from low-passed accelerations,
``log_checks.force_smoothness``) the innovation objective searches R only
(``tune.space.for_low_passed_forces``). Trial 0 of a new study is the base
configuration with that delay (``tune.study.enqueue_base``); it counts towards
``--trials``. The study lives in ``--storage`` (default: a journal file beside
``--output``); rerunning the same command resumes it, Ctrl-C keeps the finished trials
and still writes the outputs. The progress bar is on stderr, the closing summary (best
against base, files written) on stdout, warnings on stderr. Exit status 0 on success,
2 on a usage, parameter, search-space or bag error (a message naming it), 130 when
interrupted.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vehicle_state_estimator.log_checks.force_smoothness import (
    ForceSmoothness,
    combined,
    measure_force_smoothness,
)
from vehicle_state_estimator.log_checks.lateral_balance import unit_advice
from vehicle_state_estimator.models import model_names
from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.replay.arrays import (
    lateral_balance_of,
    load_split_of,
    yaw_inertia_of,
)
from vehicle_state_estimator.replay.arrays_cache import (
    content_hash,
    decoding_values,
    load_arrays,
    warm_cache,
)
from vehicle_state_estimator.replay.bag_source import BagError
from vehicle_state_estimator.replay.cli import (
    NODE_HELP,
    configuration_from_args,
    is_set,
    plot_format,
)
from vehicle_state_estimator.replay.truth import SIDESLIP_TOPIC
from vehicle_state_estimator.tune import study as st
from vehicle_state_estimator.tune.force_delay import PARAMETER as FORCE_DELAY
from vehicle_state_estimator.tune.force_delay import choose_force_delay
from vehicle_state_estimator.tune.objective import OBJECTIVES, Part, make_part
from vehicle_state_estimator.tune.report import summary, write_outputs
from vehicle_state_estimator.tune.space import (
    SearchSpace,
    SpaceError,
    build_space,
    for_low_passed_forces,
    parse_bounds,
)
from vehicle_state_estimator.tune.trial import Setup

_STIFFNESS_WEIGHT = 0.1


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vse-tune",
        description="Tune the estimator's noise parameters on bags (Optuna study).",
    )
    parser.add_argument(
        "bags", nargs="+", type=Path, help="training bags (rosbag2 dir, .mcap, .db3)"
    )
    parser.add_argument("--params", type=Path, required=True, help="base parameter YAML")
    parser.add_argument("--node", metavar="NAME", help=NODE_HELP)
    parser.add_argument(
        "--model",
        choices=model_names(),
        help="model instead of the YAML's (its Q, R, x0, P0 then take the model's defaults)",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="override a parameter"
    )
    parser.add_argument("--objective", choices=OBJECTIVES, required=True, help="what to minimise")
    parser.add_argument(
        "--trials",
        type=int,
        required=True,
        help="completed trials of the study, the first the base configuration",
    )
    parser.add_argument("--jobs", type=int, default=1, help="worker processes on this machine")
    parser.add_argument("--storage", help="Optuna storage URL (default: journal beside --output)")
    parser.add_argument("--study", help="study name (default: derived from the command)")
    split = parser.add_mutually_exclusive_group()
    split.add_argument("--test", nargs="+", type=Path, metavar="BAG", help="test bags")
    split.add_argument(
        "--split", type=float, metavar="FRACTION", help="train on this first part of each bag"
    )
    parser.add_argument(
        "--space",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH",
        help="search a parameter, or re-bound a family (q.lateral, q.yaw_rate, q.force, "
        "q.stiffness, q.friction, q.speed, r.speed, r.yaw_rate, r.force, r.velocity)",
    )
    parser.add_argument(
        "--force-delay",
        choices=("measure", "keep"),
        default="measure",
        help="measure: set wheel_force_delay from the training bags' force lag when that "
        "lowers the objective of the base configuration (forces derived from filtered "
        "accelerations); keep: the base value (also when --set gives it)",
    )
    parser.add_argument("--sampler", choices=st.SAMPLERS, default="tpe", help="Optuna sampler")
    parser.add_argument("--seed", type=int, default=0, help="sampler seed")
    parser.add_argument(
        "--stiffness-weight",
        type=float,
        default=_STIFFNESS_WEIGHT,
        help="truth objective: deg added per unit of stiffness relative RMS (default 0.1)",
    )
    parser.add_argument("--output", type=Path, required=True, help="TUNED.yaml")
    parser.add_argument("--report", type=Path, required=True, help="TUNE.json")
    parser.add_argument("--plot", type=Path, help="TUNE.png: score per trial")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


class UsageError(Exception):
    """A problem of the command line or its inputs (printed, exit status 2)."""


def build_setup(args: argparse.Namespace) -> Setup:
    """Configuration, space, decoded parts and study settings of the command line.

    Raises:
        UsageError: anything the user has to fix (the message names it).
    """
    if args.trials < 1:
        raise UsageError("--trials must be at least 1")
    if args.jobs < 1:
        raise UsageError("--jobs must be at least 1")
    if args.split is not None and not 0.0 < args.split < 1.0:
        raise UsageError(f"--split {args.split}: must be a fraction in (0, 1)")
    if not (math.isfinite(args.stiffness_weight) and args.stiffness_weight >= 0.0):
        raise UsageError(f"--stiffness-weight {args.stiffness_weight}: must be a number >= 0")
    _check_paths(args)
    storage = st.storage_of(args.storage, args.output)
    try:
        st.make_storage(storage)  # a bad URL is said before the bags are decoded
    except ValueError as error:
        raise UsageError(str(error)) from error
    args.backend = None
    try:
        config = configuration_from_args(args, "vse-tune")
    except (OSError, ValueError) as error:
        raise UsageError(str(error)) from error
    try:
        space = build_space(config, args.space, tuple(decoding_values(config)))
    except SpaceError as error:
        raise UsageError(str(error)) from error
    train, test, hashes, log_notes = _parts(args, config)
    if args.objective == "truth":
        for part in train:
            if not part.has_truth:
                raise UsageError(
                    f"{part.name}: no ground truth ({SIDESLIP_TOPIC}); --objective truth needs "
                    "it (use --objective innovation for bags without truth)"
                )
    smoothness = combined([measure_force_smoothness(part.arrays.fy) for part in train])
    base_train, base_test, delay_choice = train, test, None
    if args.force_delay == "measure" and not is_set(args.set, FORCE_DELAY):
        try:
            chosen, delay_choice = choose_force_delay(
                args.bags, config, args.split, args.jobs, args.objective, args.stiffness_weight
            )
            if chosen is not config:  # the trials run with it; the report's base without
                config = chosen
                train, test, _, _ = _parts(args, config)
        except BagError as error:
            raise UsageError(str(error)) from error
    space, space_note = _innovation_space(args, smoothness, space)
    log_notes += _part_notes(args, train, test, hashes)
    cores = os.cpu_count() or 1
    if args.jobs > cores:
        log_notes.append(
            f"--jobs {args.jobs} on {cores} cores: the workers share them (each also sets "
            f"up the filter and reads the bags), so more than {cores} is slower, not faster"
        )
    key = {
        "objective": args.objective,
        "bags": hashes,
        "split": args.split,
        "space": [d.as_dict() for d in space.dimensions],
        "base": {k: v for k, v in config.values.items()},
        "stiffness_weight": args.stiffness_weight if args.objective == "truth" else None,
        "sampler": args.sampler,
    }
    name = args.study or st.default_study_name(key)
    base = None if space.base_outside() else space.base_point()  # trial 0 of a new study
    worker = st.WorkerSettings(
        storage, name, args.sampler, args.seed, args.trials, args.storage is not None, base
    )
    return Setup(
        args,
        config,
        space,
        train,
        test,
        worker,
        delay_choice,
        base_train,
        base_test,
        space_note,
        log_notes,
        smoothness,
    )


def _check_paths(args: argparse.Namespace) -> None:
    """Refuse outputs that overwrite each other or the base, and a plot format not written.

    Said before the bags are decoded, not after the trials (matplotlib's formats).
    """
    named = {"--params": args.params, "--output": args.output, "--report": args.report}
    if args.plot is not None:
        named["--plot"] = args.plot
    seen: dict[Path, str] = {}
    for option, path in named.items():
        resolved = Path(path).resolve()
        if resolved in seen:
            raise UsageError(f"{option} {path}: the same file as {seen[resolved]}")
        seen[resolved] = option
    if args.plot is not None and not plot_format(args.plot):
        raise UsageError(
            f"--plot {args.plot}: not a format matplotlib writes (e.g. .png, .pdf, .svg)"
        )


SHORT_PART_S = 1.0
"""A scored part shorter than this (s) is warned about: too little to judge a setting."""


def _part_notes(
    args: argparse.Namespace, train: list[Part], test: list[Part], hashes: list
) -> list[str]:
    """Warnings on the split: a test bag that is a training bag, a part too short."""
    notes = []
    train_hashes = dict(zip(hashes, args.bags, strict=True))
    for bag in args.test or ():
        twin = train_hashes.get(content_hash(bag))
        if twin is not None:
            notes.append(
                f"--test {bag}: the same log as the training bag {twin}; its test score "
                "says nothing about other logs"
            )
    for part in [*train, *test]:
        duration = part.arrays.duration_s if len(part.arrays) else 0.0
        if duration < SHORT_PART_S:
            notes.append(
                f"{part.name}: {duration:.2f} s of steps ({len(part.arrays)}); a part this "
                "short cannot tell noise settings apart (a --split nearer 0.5?)"
            )
    return notes


def _innovation_space(
    args: argparse.Namespace, smoothness: ForceSmoothness, space: SearchSpace
) -> tuple[SearchSpace, str | None]:
    """The space of the study and why it was narrowed (``space.for_low_passed_forces``).

    Narrowed for ``--objective innovation`` when the training parts' forces are smooth
    from one step to the next (``log_checks.force_smoothness``): forces derived from
    low-passed accelerations, whose one-step innovations are smaller than their error.
    """
    if args.objective != "innovation" or not smoothness.smooth:
        return space, None
    named = {parse_bounds(text)[0] for text in args.space}
    narrowed, changed = for_low_passed_forces(space, named)
    if not changed:
        return narrowed, None
    kept_q = [n for n in changed if n.startswith("q.")]
    note = (
        "the forces are smooth from step to step (correlation of their increments "
        f"{smoothness.correlation:+.2f}; white noise gives -0.5), as forces derived from "
        "low-passed accelerations are: their one-step innovations are smaller than their "
        "error, and the innovation likelihood rewards a filter that follows them"
    )
    if kept_q:
        note += f"; not searched: {', '.join(kept_q)} (the base's Q kept)"
    if "r.force" in changed:
        note += "; r.force searched from 1 up"
    note += " (docs/tuning.md; name a family with --space to search it anyway)"
    return narrowed, note


def _parts(
    args: argparse.Namespace, config: Configuration
) -> tuple[list[Part], list[Part], list, list[str]]:
    """Training and test parts, the training bags' content hashes and the logs' notes."""
    train: list[Part] = []
    test: list[Part] = []
    hashes = []
    notes = []
    try:
        warm_cache([*args.bags, *(args.test or ())], config, args.jobs)
    except BagError as error:
        raise UsageError(str(error)) from error
    for bag in args.bags:
        arrays, digest = _decode(bag, config)
        hashes.append(digest)
        notes.extend(_log_notes(bag, arrays, config))
        if args.split is not None:
            train.append(make_part(f"{bag.name}[0:{args.split:g}]", arrays.head(args.split)))
            test.append(make_part(f"{bag.name}[{args.split:g}:1]", arrays.tail(args.split)))
        else:
            train.append(make_part(bag.name, arrays))
    for bag in args.test or ():
        arrays, _ = _decode(bag, config)
        test.append(make_part(bag.name, arrays))
        notes.extend(_log_notes(bag, arrays, config))
    return train, test, hashes, notes


def _log_notes(bag: Path, arrays: Any, config: Configuration) -> list[str]:
    """What vse-replay's log checks say is wrong before tuning on ``bag`` (or nothing).

    A speed, yaw rate or forces in a wrong unit (``unit_advice``), a CoG elsewhere than
    the vehicle block's (``LoadSplit.advice``), another yaw inertia (``YawInertia.advice``):
    tuning noise levels on such a log fits the filter to that error.
    """
    balance = lateral_balance_of(arrays)
    vehicle = config.filter.vehicle
    found = [
        unit_advice(balance.cornering_ratio, balance.cornering_s),
        load_split_of(arrays).advice(vehicle.cog_to_front_axle, vehicle.cog_to_rear_axle),
        yaw_inertia_of(arrays, config).advice(vehicle.yaw_inertia),
    ]
    return [f"{bag}: {text}; tuning on it fits the noise to that error" for text in found if text]


def _decode(bag: Path, config: Configuration) -> tuple[Any, str]:
    try:
        arrays = load_arrays(bag, config)
        digest = content_hash(bag)
    except BagError as error:
        raise UsageError(str(error)) from error
    if len(arrays) == 0:
        raise UsageError(f"{bag}: no filter step could be assembled from its inputs")
    return arrays, digest


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""Ctrl-C, a kill / CI cancel / ``timeout``, a closed terminal: each stops the study
after the running trial, the outputs written (a trial left running by a process that
died is counted as running for an hour on a journal: ``study.STALE_S``)."""


def _abort(signum: int, frame: Any) -> None:
    """A second stop signal: the running trial is aborted (recorded as failed).

    Once: the signals after it are ignored, so that none lands in the abort's own
    unwinding or in the writing of the outputs.
    """
    del signum, frame
    for other in STOP_SIGNALS:
        signal.signal(other, signal.SIG_IGN)
    raise KeyboardInterrupt


class _Interrupt:
    """Stop handling: the first signal stops after the running trial, a second aborts it."""

    def __init__(self, announce: bool) -> None:
        self.requested = False
        self.signum = 0
        self._announce = announce

    def install(self) -> None:
        """Handle the ``STOP_SIGNALS`` in this process (main thread only)."""
        for signum in STOP_SIGNALS:
            signal.signal(signum, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        del frame
        self.requested = True
        self.signum = signum
        st.request_stop()
        for other in STOP_SIGNALS:
            signal.signal(other, _abort)
        if self._announce:
            name = "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name
            print(
                f"\nvse-tune: {name}: stopping after the running trial (Ctrl-C again to abort it)",
                file=sys.stderr,
            )


def _worker_process(argv: list[str], index: int) -> int:
    """Entry point of a ``--jobs`` worker process (re-reads the cached arrays)."""
    _Interrupt(announce=False).install()
    try:
        setup = build_setup(_parser().parse_args(argv))
        return st.run_worker(setup.worker, setup.space, setup.evaluate, index)
    except KeyboardInterrupt:  # the running trial is recorded as failed by Optuna
        return 0


class _Progress:
    """The progress on stderr: completed trials and the best so far.

    On a terminal a tqdm bar (one line, redrawn). Into a file or a pipe (a CI log), a
    plain line per change of the count or the best trial, and the last one at
    ``close``: tqdm's redraws there are carriage returns, which a log viewer shows
    as one line. The trials a resumed study had already completed count from the
    start, not in the rate.
    """

    def __init__(self, total: int, initial: int = 0) -> None:
        self._total = total
        self._tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
        self._drawn: tuple[int, int | None] = (-1, None)
        self._line = ""
        self._printed = ""
        self._bar = None
        if self._tty:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total, initial=min(initial, total), unit="trial", desc="vse-tune",
                file=sys.stderr,
            )  # fmt: skip

    def show(self, completed: int, best: Any) -> None:
        """Show ``completed`` trials and the best one (a FrozenTrial, or None)."""
        n = min(completed, self._total)
        best_text = "" if best is None else f", best {best.value:.5g} (#{best.number})"
        if self._bar is not None:
            self._bar.n = n
            if best is not None:
                self._bar.set_postfix_str(best_text[2:], refresh=False)
            self._bar.refresh()
            return
        state = (n, None if best is None else best.number)
        self._line = f"vse-tune: {n}/{self._total} trials{best_text}"
        if state != self._drawn and n < self._total:
            self._print()
            self._drawn = state

    def _print(self) -> None:
        print(self._line, file=sys.stderr, flush=True)
        self._printed = self._line

    def close(self) -> None:
        """Draw the last line (unless it is the one printed last) and end it."""
        if self._bar is not None:
            self._bar.close()
        elif self._line and self._line != self._printed:
            self._print()


def _run_workers(setup: Setup, argv: list[str], interrupt: _Interrupt) -> None:
    """Run the study to its budget, or until Ctrl-C (``interrupt.requested``)."""
    args = setup.args
    study = st.open_study(setup.worker.storage, setup.worker.study_name)
    bar = None if args.quiet else _Progress(args.trials, len(st.scored_trials(study)))

    def show() -> None:
        if bar is not None:
            bar.show(len(st.scored_trials(study)), st.best_trial(study))

    processes: list[Any] = []
    try:
        show()
        if args.jobs == 1:
            st.run_worker(setup.worker, setup.space, setup.evaluate, 0, lambda _t: show())
        else:
            context = multiprocessing.get_context("spawn")
            processes = [
                context.Process(target=_worker_process, args=(argv, i)) for i in range(args.jobs)
            ]
            for process in processes:
                process.start()
            _watch(processes, interrupt, show)
        told = False
        while not interrupt.requested and st.others_running(study, args.trials):
            show()  # a shared study: wait for the last trials of the other workers
            if not told:
                told = True
                print(f"\nvse-tune: {_waiting(st.running_elsewhere(study))}", file=sys.stderr)
            time.sleep(0.5)
        show()
    except KeyboardInterrupt:  # second Ctrl-C: the running trial was recorded as failed
        interrupt.requested = True
        for process in processes:
            if process.is_alive() and process.pid is not None:
                os.kill(process.pid, signal.SIGINT)
        for process in processes:
            process.join()
    finally:
        if bar is not None:
            bar.close()


def _waiting(running: list[Any]) -> str:
    """What a worker waits for at the end of a shared study (the trials of others)."""
    since = [
        f"{t.number} (since {t.datetime_start:%H:%M:%S})" if t.datetime_start else str(t.number)
        for t in running
    ]
    return (
        f"waiting for trial(s) {', '.join(since)} of other workers of the study; a trial "
        f"of a worker that died counts as running for {st.STALE_S / 60:.0f} min on a journal, "
        f"{st.GRACE_S:g} s on a database (Ctrl-C stops waiting; the outputs are written)"
    )


def _watch(processes: list[Any], interrupt: _Interrupt, show: Any) -> None:
    """Wait for the worker processes; pass a Ctrl-C on to those that did not get it."""
    forwarded_at: float | None = None
    while any(p.is_alive() for p in processes):
        show()
        time.sleep(0.5)
        if interrupt.requested and forwarded_at is None:
            forwarded_at = time.monotonic()
        elif forwarded_at is not None and time.monotonic() - forwarded_at > 2.0:
            # A terminal's Ctrl-C reaches the whole process group; a kill -INT of this
            # process reaches only it: forward it once.
            for process in processes:
                if process.is_alive() and process.pid is not None:
                    os.kill(process.pid, signal.SIGINT)
            forwarded_at = math.inf
    for process in processes:
        process.join()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vse-tune``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    storage = st.storage_of(args.storage, args.output)
    journal = st.journal_file(storage)
    existed = journal is not None and journal.exists()
    try:
        setup = build_setup(args)
        study = st.open_study(setup.worker.storage, setup.worker.study_name)
        st.enqueue_base(study, setup.worker.base)  # before any --jobs worker starts
        completed_before = len(st.scored_trials(study))
    except (UsageError, ValueError) as error:
        st.drop_empty_journal(storage, existed)  # refused: leave nothing behind
        print(f"vse-tune: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vse-tune: interrupted before the first trial", file=sys.stderr)
        return 130
    if not setup.worker.shared:
        # this command's own journal: a trial still running was left by a run that was
        # killed (no other command runs this study), not by a live worker
        left = st.fail_running(study)
        if left:
            print(
                f"vse-tune: trial(s) {', '.join(map(str, left))} left running by a run that "
                "was killed: recorded as failed, run again",
                file=sys.stderr,
            )
    interrupt = _Interrupt(announce=True)
    previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    st.request_stop(False)
    interrupt.install()
    try:
        _run_workers(setup, argv, interrupt)
    except KeyboardInterrupt:  # a second signal between trials
        interrupt.requested = True
    finally:
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN)  # the outputs are written whatever comes
    try:
        return _finish(setup, study, interrupt, completed_before)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _finish(setup: Setup, study: Any, interrupt: _Interrupt, completed_before: int) -> int:
    """Write the outputs and say what was done (the stop signals ignored meanwhile)."""
    args = setup.args
    if interrupt.requested:
        print("vse-tune: writing the outputs of the completed trials", file=sys.stderr)
    try:
        report = write_outputs(setup, study)
    except ValueError as error:
        print(f"vse-tune: error: {error}", file=sys.stderr)
        return 2
    completed = report["trials_completed"]
    for line in summary(report, args, completed - completed_before):
        print(f"vse-tune: {line}")
    sys.stdout.flush()  # before the warnings on stderr
    for warning in report["warnings"]:
        print(f"vse-tune: warning: {warning}", file=sys.stderr)
    if interrupt.requested:
        done = len(st.scored_trials(study))
        print(
            f"vse-tune: interrupted after {done} completed trials (kept in "
            f"{st.masked(setup.worker.storage)}); rerun the same command to continue",
            file=sys.stderr,
        )
        return 128 + (interrupt.signum or signal.SIGINT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
