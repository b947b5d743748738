"""On-disk cache of decoded bags (``StepArrays``), keyed by the bag's content.

Key = SHA-256 of: the bag's bytes (every file of a rosbag2 directory, by name),
the configuration values the decoding depends on (topics, limits, steering,
timing, measure_velocity, Ackermann geometry), and the source of the modules that
decode (reader, adapters, assembler, pipeline), so that a change of any of them
decodes anew instead of serving stale arrays. One ``.npz`` per key under the
cache directory: ``$VSE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME`` (or
``~/.cache``) ``/vehicle_state_estimator/arrays``. A cache file that cannot be read
is decoded again and rewritten (never an error).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import pickle
import tempfile
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from vehicle_state_estimator.parameters import Configuration
from vehicle_state_estimator.replay.arrays import (
    SCALAR_COLUMNS,
    WHEEL_COLUMNS,
    StepArrays,
    decode_replay,
)
from vehicle_state_estimator.replay.bag_source import BagError

FORMAT_VERSION = 3
_PACKAGE = Path(__file__).resolve().parents[1]
_DECODING_SOURCES: tuple[Path, ...] = (
    _PACKAGE.parent / "msg_adapters" / "inputs.py",
    _PACKAGE.parent / "msg_adapters" / "samples.py",
    _PACKAGE.parent / "msg_adapters" / "steering.py",
    _PACKAGE / "step_timing.py",
    _PACKAGE / "stream_checks.py",
    _PACKAGE / "degraded_inputs.py",
    _PACKAGE / "step_assembler.py",
    _PACKAGE / "input_readers.py",
    _PACKAGE / "pipeline_statistics.py",
    _PACKAGE / "validity.py",
    _PACKAGE / "pipeline.py",
    _PACKAGE / "wheel_force_check.py",
    _PACKAGE / "sign_check.py",
    _PACKAGE / "robustness.py",
    _PACKAGE / "replay" / "bag_source.py",
    _PACKAGE / "replay" / "cdr_fields.py",
    _PACKAGE / "replay" / "cdr_bulk.py",
    _PACKAGE / "replay" / "mcap_reader.py",
    _PACKAGE / "replay" / "truth.py",
    _PACKAGE / "replay" / "arrays.py",
    _PACKAGE / "replay" / "run.py",
)
_DECODING_PARAMETERS = (
    "model",  # the pipeline's hold and judging policy differ per model
    "measure_velocity",
    "trigger",
    "sensor_timeout",
    "sync_window",
    "max_step_dt",
    "nominal_sample_time",
    "wheel_force_delay",
    "vehicle.mass",  # the pipeline's wheel-load plausibility check (robustness)
    # the pipeline's fault policy (its message checks and the plausibility limit)
    "stamp_tolerance",
    "time_jump_confirmations",
    "min_interval_fraction",
    "max_steer_rate",
    "steer_step_tolerance",
    "frozen_input_time",
    "max_wheel_force_gain",
    "mirrored_input_check",
    "input_hold_time",
    "max_sideslip",
)
_DECODING_PREFIXES = ("topics.", "limits.", "steering.", "expected_rate.")


def cache_dir() -> Path:
    """The cache directory (see the module docstring); not created here."""
    explicit = os.environ.get("VSE_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vehicle_state_estimator" / "arrays"


def bag_files(bag: Path) -> list[Path]:
    """The files whose bytes make up ``bag`` (a file, or every file of a directory)."""
    if bag.is_dir():
        return sorted(p for p in bag.rglob("*") if p.is_file())
    return [bag]


_HASHES: dict[tuple, str] = {}
"""(files, sizes, mtimes) -> content hash: a bag is hashed once per process."""


def content_hash(bag: Path) -> str:
    """SHA-256 of the bag's bytes (files of a directory by relative name, in order).

    Raises:
        BagError: the bag does not exist or cannot be read.
    """
    if not bag.exists():
        raise BagError(f"{bag}: no such bag (file or directory)")
    try:
        stamp = tuple(
            (str(p.resolve()), p.stat().st_size, p.stat().st_mtime_ns) for p in bag_files(bag)
        )
    except OSError as error:
        raise BagError(f"{bag}: cannot be read ({error})") from error
    known = _HASHES.get(stamp)
    if known is None:
        known = _HASHES[stamp] = _hash_files(bag)
    return known


def _hash_files(bag: Path) -> str:
    digest = hashlib.sha256()
    try:
        for path in bag_files(bag):
            if bag.is_dir():  # a file's name is not content; a directory's layout is
                digest.update(str(path.relative_to(bag)).encode())
            with path.open("rb") as handle:
                for block in iter(lambda: handle.read(1 << 20), b""):
                    digest.update(block)
    except OSError as error:
        raise BagError(f"{bag}: cannot be read ({error})") from error
    return digest.hexdigest()


def decoding_values(config: Configuration) -> dict[str, Any]:
    """The configuration values the decoded arrays depend on."""
    values = config.values
    keep = {
        name: value
        for name, value in values.items()
        if name in _DECODING_PARAMETERS or name.startswith(_DECODING_PREFIXES)
    }
    if values.get("steering.mode") == "ackermann":
        for name in (
            "vehicle.cog_to_front_axle",
            "vehicle.cog_to_rear_axle",
            "vehicle.track_front",
        ):
            keep[name] = values[name]
    return keep


def _source_hash(paths: Iterable[Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.read_bytes() if path.exists() else b"")
    return digest.hexdigest()


_SOURCE_HASH = _source_hash(_DECODING_SOURCES)
_PACKAGE_HASH = _source_hash(
    sorted([*_PACKAGE.rglob("*.py"), *(_PACKAGE.parent / "msg_adapters").glob("*.py")])
)


def config_hash(config: Configuration) -> str:
    """Hash of the whole configuration and of the package's code (``recorded_with``).

    Arrays recorded with this hash hold the pipeline's decisions and statistics of
    exactly this configuration and code: a batch replay with them is the
    per-message replay.
    """
    text = json.dumps({"values": config.values, "code": _PACKAGE_HASH}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def cache_key(bag_hash: str, config: Configuration) -> str:
    """Cache key of a bag (by content hash) decoded under ``config``."""
    text = json.dumps(
        {
            "format": FORMAT_VERSION,
            "bag": bag_hash,
            "config": decoding_values(config),
            "source": _SOURCE_HASH,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def cache_path(bag: Path, config: Configuration, directory: Path | None = None) -> Path:
    """Where the arrays of ``bag`` decoded under ``config`` are (or will be) cached."""
    directory = cache_dir() if directory is None else directory
    return directory / f"{cache_key(content_hash(bag), config)}.npz"


def _warm_one(bag: Path, config: Configuration) -> None:
    load_arrays(bag, config)


def warm_cache(bags: Sequence[Path], config: Configuration, jobs: int) -> None:
    """Decode the bags not yet cached, in up to ``jobs`` processes (one bag each).

    Raises:
        BagError: as ``decode_bag`` (the first failing bag).
    """
    todo = [bag for bag in bags if not cache_path(bag, config).exists()]
    if jobs < 2 or len(todo) < 2:
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=context) as pool:
        list(pool.map(_warm_one, todo, [config] * len(todo)))


def cached_arrays(
    bag: Path, config: Configuration, directory: Path | None = None
) -> StepArrays | None:
    """The cached arrays of ``bag`` under ``config``'s decoding, or None (absent, unreadable).

    Raises:
        BagError: the bag does not exist or cannot be read.
    """
    path = cache_path(bag, config, directory)
    if not path.exists():
        return None
    try:
        return read_npz(path)
    except (OSError, ValueError, KeyError, pickle.UnpicklingError, EOFError, AttributeError):
        return None  # unreadable (a partial write, another version): decode anew


def store_arrays(
    arrays: StepArrays, bag: Path, config: Configuration, directory: Path | None = None
) -> None:
    """Cache ``arrays`` of ``bag`` (a read-only cache only costs speed)."""
    try:
        write_npz(arrays, cache_path(bag, config, directory))
    except OSError:
        pass


def decode_and_store(
    bag: Path, config: Configuration, directory: Path | None = None
) -> tuple[StepArrays, Any]:
    """``decode_replay`` of ``bag``, the arrays stored in the cache; (arrays, ReplayResult).

    Raises:
        BagError: as ``decode_replay``.
    """
    arrays, result = decode_replay(bag, config)
    arrays.recorded_with = config_hash(config)
    store_arrays(arrays, bag, config, directory)
    return arrays, result


def load_arrays(
    bag: Path, config: Configuration, directory: Path | None = None, use_cache: bool = True
) -> StepArrays:
    """The decoded arrays of ``bag``: from the cache, or decoded once and stored.

    Raises:
        BagError: as ``decode_replay``.
    """
    if use_cache:
        arrays = cached_arrays(bag, config, directory)
        if arrays is not None:
            return arrays
        return decode_and_store(bag, config, directory)[0]
    arrays = decode_replay(bag, config)[0]
    arrays.recorded_with = config_hash(config)
    return arrays


def write_npz(arrays: StepArrays, path: Path) -> None:
    """Store ``arrays`` at ``path`` atomically (write to a temporary file, then rename).

    The pipeline statistics are pickled (an object of this package, in the user's
    own cache directory); everything else is plain arrays and JSON.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    payload: dict[str, np.ndarray] = {
        "stamp_ns": arrays.stamp_ns,
        "reset_before": arrays.reset_before,
        "published": arrays.published,
        "publishable": arrays.publishable,
        "judged": arrays.judged,
        "steer_time": arrays.steer_time,
        "steer_positions": arrays.steer_positions,
        "statistics": np.frombuffer(pickle.dumps(arrays.statistics), dtype=np.uint8),
    }
    for name in (*SCALAR_COLUMNS, *WHEEL_COLUMNS):
        payload[name] = getattr(arrays, name)
    keys = list(arrays.truth)
    for i, key in enumerate(keys):
        payload[f"truth_time_{i}"], payload[f"truth_value_{i}"] = arrays.truth[key]
    meta = {
        "truth_keys": keys,
        "recorded_with": arrays.recorded_with,
        "duration_s": arrays.duration_s,
        "max_speed": arrays.max_speed,
        "max_sideslip": arrays.max_sideslip,
    }
    payload["meta"] = np.array(json.dumps(meta))
    handle, temporary = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(handle, "wb") as out:
            np.savez(out, **payload)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def read_npz(path: Path) -> StepArrays:
    """The ``StepArrays`` stored by ``write_npz``."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        columns = {name: data[name] for name in (*SCALAR_COLUMNS, *WHEEL_COLUMNS)}
        return StepArrays(
            stamp_ns=data["stamp_ns"],
            reset_before=data["reset_before"],
            published=data["published"],
            publishable=data["publishable"],
            judged=data["judged"],
            **columns,
            statistics=pickle.loads(data["statistics"].tobytes()),
            recorded_with=meta["recorded_with"],
            truth={
                key: (data[f"truth_time_{i}"], data[f"truth_value_{i}"])
                for i, key in enumerate(meta["truth_keys"])
            },
            steer_time=data["steer_time"],
            steer_positions=data["steer_positions"],
            duration_s=float(meta["duration_s"]),
            max_speed=float(meta["max_speed"]),
            max_sideslip=float(meta["max_sideslip"]),
        )
