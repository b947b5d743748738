"""Numba's on-disk cache of the ``ukf`` and ``models`` packages: one hash of their sources.

Numba keys a cached function on its own file's time stamp only, but the compiled code
inlines what it calls: the per-model kernels (``ukf.kernel``) inline every model and
UKF helper, and module-level functions inline their neighbours' constants
(``ukf.layout.sizes`` inlines ``ukf.adaptation.aux_size``). ``SOURCE_HASH`` covers both
packages: the kernels carry it in their cache names, and ``drop_stale_caches`` (run
when the package is imported, before anything is compiled) deletes the module-level
cache files that other sources wrote, so an updated checkout never runs old sizes
against new kernels. Imports nothing of the package.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

PACKAGES: tuple[Path, ...] = tuple(
    Path(__file__).resolve().parent / name for name in ("ukf", "models")
)
"""The source folders the kernels compile in."""
STAMP = "vse_sources.sha1"
"""File in each ``__pycache__`` holding the source hash its numba cache files belong to."""


def source_hash(packages: tuple[Path, ...] = PACKAGES) -> str:
    """SHA-1 over the names and contents of every ``*.py`` of ``packages``."""
    digest = hashlib.sha1()
    for folder in packages:
        for path in sorted(folder.glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


SOURCE_HASH = source_hash()
"""Taken at import, with the code this process compiles (a later edit of a source must
not name a cache entry of the code loaded before it)."""


def drop_stale_caches(packages: tuple[Path, ...] = PACKAGES, digest: str = SOURCE_HASH) -> int:
    """Delete the numba cache files (``*.nbi``, ``*.nbc``) of ``packages`` from other sources.

    Best effort: an unwritable ``__pycache__`` (a read-only install, where numba uses its
    own cache location) is left alone. Returns the number of files deleted.
    """
    deleted = 0
    for folder in packages:
        cache = folder / "__pycache__"
        stamp = cache / STAMP
        try:
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            # no stamp: a fresh checkout (nothing to delete) or caches of a version
            # before this guard; the stamp is written either way, so that the caches
            # this process and the next ones write are kept
            cache.mkdir(exist_ok=True)
            for path in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
                path.unlink(missing_ok=True)
                deleted += 1
            stamp.write_text(digest)
        except OSError:
            continue
    return deleted
