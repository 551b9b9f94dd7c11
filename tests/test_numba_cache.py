"""The numba cache folder: keyed by the sources, and other versions' folders pruned."""

from __future__ import annotations

import os
from pathlib import Path

from uasfault_env import _numba_cache as cache

DAY = 24 * 3600.0
NOW = 1_800_000_000.0  # a fixed clock (s) for the folders' modification times


def _folder(base: Path, name: str, age_days: float) -> Path:
    path = base / name
    path.mkdir()
    (path / "kernel.nbi").write_bytes(b"x")
    os.utime(path, (NOW - age_days * DAY, NOW - age_days * DAY))
    return path


def test_prune_removes_old_and_surplus_versions_only(tmp_path: Path) -> None:
    current = _folder(tmp_path, "0" * 16, age_days=100.0)  # the running version: kept
    recent = [_folder(tmp_path, f"{i:016x}", age_days=0.1 * i) for i in range(1, 11)]
    old = _folder(tmp_path, "f" * 16, age_days=cache.MAX_AGE_S / DAY + 1.0)
    foreign = _folder(tmp_path, "not-a-key", age_days=1000.0)  # someone else's: kept
    removed = cache.prune(tmp_path, current.name, now=NOW)
    # 10 recent versions: the 8 most recent stay, the 2 oldest go; the old one goes too.
    assert sorted(removed) == sorted([recent[8], recent[9], old])
    assert current.is_dir() and foreign.is_dir()
    assert all(p.is_dir() for p in recent[:8])
    assert not any(p.exists() for p in removed)


def test_prune_of_a_missing_folder_does_nothing(tmp_path: Path) -> None:
    assert cache.prune(tmp_path / "absent", "0" * 16) == []


def test_the_cache_folder_is_keyed_by_the_sources() -> None:
    folder = cache.CACHE_FOLDER
    assert folder.name == cache._source_key() and len(folder.name) == 16
    assert folder.is_dir()
