"""numba_cache.drop_stale_caches: cache files written by other sources are deleted, once."""

from __future__ import annotations

from pathlib import Path

from vehicle_state_estimator import numba_cache


def _package(tmp_path: Path, source: str) -> Path:
    folder = tmp_path / "ukf"
    (folder / "__pycache__").mkdir(parents=True)
    (folder / "layout.py").write_text(source)
    for name in ("layout.sizes-10.py311.nbi", "layout.sizes-10.py311.1.nbc"):
        (folder / "__pycache__" / name).write_bytes(b"old")
    (folder / "__pycache__" / "layout.cpython-311.pyc").write_bytes(b"bytecode")
    return folder


def test_stale_cache_files_are_deleted_once_and_bytecode_kept(tmp_path: Path) -> None:
    folder = _package(tmp_path, "A = 1\n")
    packages = (folder,)
    digest = numba_cache.source_hash(packages)
    assert numba_cache.drop_stale_caches(packages, digest) == 2  # no stamp yet: unknown
    assert sorted(p.name for p in (folder / "__pycache__").iterdir()) == [
        "layout.cpython-311.pyc",
        numba_cache.STAMP,
    ]
    # files numba writes for this source afterwards are kept
    (folder / "__pycache__" / "layout.sizes-10.py311.nbi").write_bytes(b"new")
    assert numba_cache.drop_stale_caches(packages, digest) == 0
    # an edit of any source of the package: its files are stale again
    (folder / "layout.py").write_text("A = 2\n")
    assert numba_cache.source_hash(packages) != digest
    assert numba_cache.drop_stale_caches(packages, numba_cache.source_hash(packages)) == 1


def test_the_package_hash_covers_the_ukf_and_model_sources() -> None:
    names = {p.name for p in numba_cache.PACKAGES}
    assert names == {"ukf", "models"}
    assert all((p / "__init__.py").is_file() for p in numba_cache.PACKAGES)
    assert numba_cache.SOURCE_HASH == numba_cache.source_hash()


def test_a_fresh_checkout_gets_its_stamp_on_the_first_import(tmp_path: Path) -> None:
    """No ``__pycache__`` yet (a fresh clone): the first process writes the stamp, so the
    caches it compiles are not taken for stale ones by the next process."""
    folder = tmp_path / "models"
    folder.mkdir()
    (folder / "base.py").write_text("B = 1\n")
    packages = (folder,)
    digest = numba_cache.source_hash(packages)
    assert numba_cache.drop_stale_caches(packages, digest) == 0
    assert (folder / "__pycache__" / numba_cache.STAMP).read_text() == digest
    (folder / "__pycache__" / "base.f-1.py311.nbi").write_bytes(b"compiled by the first")
    assert numba_cache.drop_stale_caches(packages, digest) == 0  # the next process
    assert (folder / "__pycache__" / "base.f-1.py311.nbi").is_file()
