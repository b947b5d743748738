"""The Optuna study of ``vse-tune``: storage, sampler, and the worker loop.

Storage: a journal file by default (``journal:PATH``, or a path ending in
``.log``/``.journal``: embedded, nothing to start, safe for several processes of
one machine); any other URL is an Optuna RDB URL (``sqlite:///study.db``,
``postgresql://user:pass@host/db``), which workers on many machines can share.
RDB storages run a heartbeat, so the trial of a worker that died is marked failed
after ``GRACE_S`` and its slot is run again by another worker.

Budget: ``trials`` is the number of *completed* trials the study should hold.
Each worker asks for a trial, and runs it only if fewer than ``trials`` trials
numbered before it are complete or running; otherwise the trial is recorded as
pruned with the user attribute ``surplus`` (never scored, left out of reports)
and the worker stops. A trial left running by a process that was killed (not
interrupted) counts as running for ``STALE_S`` after its start (RDB storages fail
it after ``GRACE_S`` through the heartbeat). So concurrent workers finish a study with exactly
``trials`` completed trials, none run twice; a rerun with the same command finds
them done, or continues the count where an interrupted run stopped.

Base trial: a new study's first trial is the base configuration (``enqueue_base``:
the point of factors 1 and configured parameter values, enqueued only while the
study holds no trial, so a resume or a second worker does not add it again). It
counts towards ``trials``, so the best trial never scores worse on the training
parts than the base as the trials run it. Two workers that start a new study at
the same moment may both enqueue it; the later copy is recorded as ``surplus``
when it is popped, never scored; on SQLite both may even pop the same copy, and the
second to finish it leaves the record to the first (``run_worker``).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import re
import socket
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from vehicle_state_estimator.tune.space import SearchSpace

SAMPLERS = ("tpe", "cmaes")
HEARTBEAT_S = 10
GRACE_S = 60
_COUNTED = (TrialState.COMPLETE, TrialState.RUNNING)
STALE_S = 3600.0
BASE_ATTR = "base"
"""User attribute of the enqueued base-configuration trial."""
optuna.logging.set_verbosity(optuna.logging.ERROR)  # progress bar and report instead
_STOP = {"requested": False}


def request_stop(requested: bool = True) -> None:
    """Make every worker of this process stop after its running trial (Ctrl-C); False clears."""
    _STOP["requested"] = requested


class InvalidTrial(Exception):
    """The trial's parameters do not form a valid configuration (recorded as failed)."""


def default_storage(output: Path) -> str:
    """The embedded journal beside ``output`` (``TUNED.yaml`` -> ``TUNED.optuna.log``)."""
    return f"journal:{output.with_name(output.stem + '.optuna.log')}"


def storage_of(storage: str | None, output: Path) -> str:
    """The storage URL of ``--storage`` (``storage``), or the default beside ``output``."""
    return storage or default_storage(output)


def masked(url: str) -> str:
    """``url`` with a password replaced by *** (for messages and reports)."""
    return re.sub(r"(://[^:/@]+):[^@]*@", r"\1:***@", url)


def journal_file(url: str) -> Path | None:
    """The journal file of a journal storage ``url``, None for a database URL."""
    if url.startswith("journal:"):
        return Path(url[len("journal:") :])
    if url.endswith((".log", ".journal")) and "://" not in url:
        return Path(url)
    return None


def drop_empty_journal(url: str, existed: bool) -> None:
    """Delete the journal file of ``url`` if this command created it and wrote nothing.

    ``existed``: whether the file was there before the command opened the storage (a
    study that was resumed keeps its file, empty or not).
    """
    path = journal_file(url)
    if path is not None and not existed and path.is_file() and path.stat().st_size == 0:
        path.unlink(missing_ok=True)


def make_storage(url: str) -> optuna.storages.BaseStorage:
    """The storage of ``url`` (see the module docstring).

    Raises:
        ValueError: the URL cannot be opened (the message names it).
    """
    from optuna.storages.journal import JournalFileBackend

    if re.fullmatch(r"sqlite(\+\w+)?://(/(:memory:)?)?(\?.*)?", url.strip()):
        # an in-memory database: each connection, worker and heartbeat sees its own
        raise ValueError(
            f"--storage {url}: an in-memory SQLite database keeps no study (each connection "
            "gets its own); name a file: sqlite:///study.db"
        )
    journal = journal_file(url)
    path = None if journal is None else str(journal)
    try:
        if path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            return optuna.storages.JournalStorage(JournalFileBackend(path))
        return _rdb_storage(url)
    except Exception as error:  # optuna / sqlalchemy raise many types for a bad URL
        hint = ""
        if "DB access module" in str(error) or isinstance(error, ImportError):
            hint = (
                "; install the database's driver into the environment, e.g. "
                "psycopg2-binary for postgresql://, pymysql for mysql+pymysql://"
            )
        raise ValueError(f"--storage {masked(url)}: cannot be opened ({error}){hint}") from error


def _rdb_storage(url: str, attempts: int = 5) -> optuna.storages.RDBStorage:
    """An RDB storage with a heartbeat; retried while another worker creates the schema."""
    engine: dict[str, Any] = {}
    if url.startswith("sqlite"):
        engine = {"connect_args": {"timeout": 60}}
    for attempt in range(attempts):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                return optuna.storages.RDBStorage(
                    url, engine_kwargs=engine, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S
                )
        except Exception as error:
            # a URL that names no database or driver is not going to open on a retry
            if attempt == attempts - 1 or isinstance(error, ImportError) or _is_bad_url(error):
                raise
            time.sleep(0.5 * (attempt + 1))
    raise AssertionError("unreachable")


def _is_bad_url(error: Exception) -> bool:
    """SQLAlchemy's refusal of the URL itself (an unknown dialect, a malformed URL).

    By class name: SQLAlchemy is Optuna's dependency, not this package's.
    """
    return any(cls.__name__ == "ArgumentError" for cls in type(error).__mro__)


def default_study_name(key: dict[str, Any]) -> str:
    """A study name derived from what defines the study (same command -> same study)."""
    digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()
    return f"vse-tune-{key.get('objective', 'study')}-{digest[:12]}"


def make_sampler(
    name: str, seed: int, space: SearchSpace, n_trials: int
) -> optuna.samplers.BaseSampler:
    """TPE (multivariate, default) or CMA-ES (from the centre of the log-scaled box)."""
    if name == "cmaes":
        import cmaes  # noqa: F401 - Optuna's CmaEsSampler needs it: fail here, not mid-study

        # Starts at the centre of the (log) box: factor 1, the base, for the families.
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    startup = min(10, max(2, n_trials // 3))
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=startup)


def open_study(
    storage: str, study_name: str, sampler: optuna.samplers.BaseSampler | None = None
) -> optuna.Study:
    """Create the study or load it (resume); the direction is minimise."""
    return optuna.create_study(
        storage=make_storage(storage),
        study_name=study_name,
        sampler=sampler,
        direction="minimize",
        load_if_exists=True,
    )


def scored_trials(study: optuna.Study) -> list[FrozenTrial]:
    """Completed trials (the study's results), by number."""
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return sorted(trials, key=lambda t: t.number)


def best_trial(study: optuna.Study) -> FrozenTrial | None:
    """The completed trial of lowest score (None before the first)."""
    trials = scored_trials(study)
    return min(trials, key=lambda t: t.value) if trials else None  # type: ignore[arg-type,return-value]


@dataclass
class WorkerSettings:
    """What a worker process needs (picklable)."""

    storage: str
    study_name: str
    sampler: str
    seed: int
    trials: int
    shared: bool = False
    """The storage was given (--storage): other commands may run the same study."""
    base: dict[str, float] | None = None
    """The base configuration's point, enqueued as the first trial of a new study
    (None: it lies outside the space's bounds and is not enqueued)."""


def enqueue_base(study: optuna.Study, point: dict[str, float] | None) -> bool:
    """Enqueue ``point`` (the base configuration) when the study holds no trial yet.

    Returns True when it was enqueued. A study that has a trial (a resume, or
    another worker got there first) is left as it is, unless its base trial failed
    (aborted by a second Ctrl-C), which is enqueued again. A copy enqueued by a
    worker racing this one is dropped when popped (``run_worker``).
    """
    if point is None:
        return False
    trials = study.get_trials(deepcopy=False)
    if trials:
        bases = [t for t in trials if t.user_attrs.get(BASE_ATTR)]
        if not bases or any(t.state != TrialState.FAIL for t in bases):
            return False
    study.enqueue_trial(dict(point), user_attrs={BASE_ATTR: True})
    return True


def base_trial(study: optuna.Study) -> FrozenTrial | None:
    """The completed base-configuration trial of the study (None if it has none)."""
    bases = [
        t
        for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if t.user_attrs.get(BASE_ATTR)
    ]
    return min(bases, key=lambda t: t.number) if bases else None


def worker_seed(seed: int, worker_index: int, existing: int, shared: bool) -> int:
    """The sampler seed of a worker: distinct per worker, per resume, and per process if shared.

    A run on its own storage is reproducible for a given ``--seed`` (the seed mixes
    the worker index and the number of trials already in the study, so a resumed
    sampler does not redraw the first points). On a shared storage, identical
    commands on several machines must not draw the same points, so the host name
    and process id are mixed in as well.
    """
    words = [seed, worker_index, existing]
    if shared:
        words += [
            os.getpid(),
            int.from_bytes(hashlib.sha256(socket.gethostname().encode()).digest()[:4]),
        ]
    return int(np.random.SeedSequence(words).generate_state(1)[0])


Evaluate = Callable[[dict[str, float]], tuple[float, dict[str, Any]]]
"""point -> (score, per-part figures); raises InvalidTrial for an invalid point."""


def run_worker(
    settings: WorkerSettings,
    space: SearchSpace,
    evaluate: Evaluate,
    worker_index: int = 0,
    on_trial: Callable[[FrozenTrial], None] | None = None,
) -> int:
    """Run trials until the study holds ``settings.trials`` completed ones.

    Returns the number of trials this worker completed. KeyboardInterrupt
    propagates after the running trial is recorded as failed (Optuna's optimize).
    """
    probe = open_study(settings.storage, settings.study_name)
    enqueue_base(probe, settings.base)
    existing = len(probe.get_trials(deepcopy=False))
    seed = worker_seed(settings.seed, worker_index, existing, settings.shared)
    sampler = make_sampler(settings.sampler, seed, space, settings.trials)
    study = open_study(settings.storage, settings.study_name, sampler)
    if len(scored_trials(study)) >= settings.trials or _STOP["requested"]:
        return 0
    done = 0

    def objective(trial: optuna.Trial) -> float:
        if _ahead(study, trial.number) >= settings.trials:
            trial.set_user_attr("surplus", True)
            study.stop()
            raise optuna.TrialPruned("budget reached by other workers")
        if trial.user_attrs.get(BASE_ATTR) and _earlier_base(study, trial.number):
            trial.set_user_attr("surplus", True)  # a racing worker's copy: not run twice
            raise optuna.TrialPruned("the base configuration is already a trial")
        point = {
            d.name: trial.suggest_float(d.name, d.low, d.high, log=True) for d in space.dimensions
        }
        try:
            value, parts = evaluate(point)
        except InvalidTrial as error:
            trial.set_user_attr("error", str(error))
            raise
        trial.set_user_attr("parts", parts)
        return value

    def after(study_: optuna.Study, trial: FrozenTrial) -> None:
        nonlocal done
        if trial.state == TrialState.COMPLETE:
            done += 1
            if on_trial is not None:
                on_trial(trial)
        if _STOP["requested"] or len(scored_trials(study_)) >= settings.trials:
            study_.stop()

    while True:
        try:
            study.optimize(
                objective, callbacks=[after], catch=(InvalidTrial,), gc_after_trial=False
            )
        except ValueError as error:
            if not _finished_elsewhere(error):
                raise
            continue  # that trial's record is the other worker's; this worker asks anew
        return done


_FINISHED_ELSEWHERE = re.compile(r"Cannot tell a (COMPLETE|PRUNED|FAIL) trial\.")
"""Optuna's error when a worker tells a trial that is already finished."""


def _finished_elsewhere(error: ValueError) -> bool:
    """True when ``error`` says the trial just run was finished by another worker.

    On an SQLite storage two workers that start at the same moment can both pop the
    one enqueued trial (the base configuration: SQLite has no row lock for Optuna's
    read-then-set of its state); the second to finish it cannot record it. A trial
    the RDB heartbeat failed while its worker was stalled ends the same way.
    """
    return _FINISHED_ELSEWHERE.fullmatch(str(error)) is not None


def _earlier_base(study: optuna.Study, number: int) -> bool:
    """True when a base-configuration trial numbered before ``number`` is still live.

    Live: waiting, running or complete; a failed one does not count (its
    re-enqueued copy runs).
    """
    live = (TrialState.WAITING, TrialState.RUNNING, TrialState.COMPLETE)
    return any(
        t.number < number and t.user_attrs.get(BASE_ATTR)
        for t in study.get_trials(deepcopy=False, states=live)
    )


def _ahead(study: optuna.Study, number: int) -> int:
    """Trials numbered before ``number`` that are complete, or running and not stale."""
    now = datetime.datetime.now()
    return sum(
        1
        for t in study.get_trials(deepcopy=False, states=_COUNTED)
        if t.number < number and not _stale(t, now)
    )


def _stale(trial: FrozenTrial, now: datetime.datetime) -> bool:
    """A trial running for longer than ``STALE_S``: its worker is taken for dead."""
    return (
        trial.state == TrialState.RUNNING
        and trial.datetime_start is not None
        and (now - trial.datetime_start).total_seconds() > STALE_S
    )


def fail_running(study: optuna.Study) -> list[int]:
    """Record the study's running trials as failed; their numbers.

    For a command's own storage (the default journal), before its workers start: a
    trial running then was left by a process that was killed, and would otherwise
    hold its slot of the budget for ``STALE_S``.
    """
    running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    storage = study._storage  # Optuna has no public call to fail a trial of another process
    for trial in running:
        storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
    return sorted(t.number for t in running)


def running_elsewhere(study: optuna.Study) -> list[FrozenTrial]:
    """Running trials that still count (not stale), by number: other workers' trials."""
    now = datetime.datetime.now()
    running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    return sorted((t for t in running if not _stale(t, now)), key=lambda t: t.number)


def others_running(study: optuna.Study, trials: int) -> bool:
    """True while the budget is not complete and other workers still run trials of it."""
    if len(scored_trials(study)) >= trials:
        return False
    return _ahead(study, 1 << 62) > len(scored_trials(study))


def trial_records(study: optuna.Study) -> list[dict[str, Any]]:
    """Every trial of the report: number, state, params, score (surplus ones left out)."""
    records = []
    for trial in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        if trial.user_attrs.get("surplus"):
            continue
        records.append(
            {
                "number": trial.number,
                "state": trial.state.name,
                "params": dict(trial.params),
                "score": trial.value,
                **({"base": True} if trial.user_attrs.get(BASE_ATTR) else {}),
                **({"error": trial.user_attrs["error"]} if "error" in trial.user_attrs else {}),
            }
        )
    return records


def summaries(trials: Sequence[FrozenTrial]) -> list[tuple[int, float]]:
    """(number, score) of completed trials, by number (for the plot)."""
    return [(t.number, float(t.value)) for t in trials if t.value is not None]  # type: ignore[arg-type]
