"""Keep numba's on-disk cache in a folder keyed by the package sources.

numba's ``cache=True`` re-validates a cached function only against its own source file, so
an edit to a function it calls in another module (the aerodynamics called by the plant,
say) would leave stale machine code in use. Keying the cache folder by a hash of every
source file of ``uasfault_env`` and ``detectors`` makes any edit start a fresh cache.
A cache folder chosen by the user (``NUMBA_CACHE_DIR``) is respected, with the same key
appended. Imported first by both packages, before any compiled function is defined.

Each edit leaves the previous version's folder behind (3-10 MB each), so on import the
folders of other source versions are pruned: those unused for :data:`MAX_AGE_S` and all
but the :data:`KEEP_OTHERS` most recently used (the current folder's modification time is
refreshed on every import, marking it used).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import time
from pathlib import Path

import numba

_ROOT = Path(__file__).resolve().parent.parent
#: Cache folders of other source versions kept, most recently used first.
KEEP_OTHERS = 8
#: Folders of other source versions unused for longer than this are removed (s).
MAX_AGE_S = 14 * 24 * 3600.0
_KEY = re.compile(r"[0-9a-f]{16}")


def _source_key() -> str:
    digest = hashlib.sha256(numba.__version__.encode())
    for package in ("uasfault_env", "detectors"):
        for path in sorted((_ROOT / package).glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def prune(base: Path, current: str, now: float | None = None) -> list[Path]:
    """Remove stale cache folders of other source versions under ``base``.

    Only folders named like a key (16 hex digits) other than ``current`` are touched:
    those last used more than :data:`MAX_AGE_S` ago (``now``: a time stamp, default the
    clock) and all but the :data:`KEEP_OTHERS` most recent. Returns the removed folders;
    errors (a folder another process removes first, permissions) are ignored.
    """
    now = time.time() if now is None else now
    try:
        others = [(entry.stat().st_mtime, entry) for entry in base.iterdir()
                  if entry.is_dir() and _KEY.fullmatch(entry.name) and entry.name != current]
    except OSError:
        return []
    others.sort(reverse=True)
    stale = [path for rank, (mtime, path) in enumerate(others)
             if rank >= KEEP_OTHERS or now - mtime > MAX_AGE_S]
    for path in stale:
        shutil.rmtree(path, ignore_errors=True)
    return stale


def configure() -> Path:
    """Point numba's cache at ``<base>/<key>``, prune the other versions' folders and
    return the folder."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    base = Path(user) if user else Path(os.environ.get(
        "XDG_CACHE_HOME", Path.home() / ".cache")) / "uasfault" / "numba"
    key = _source_key()
    folder = base / key
    numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # marks this version used
    except OSError:
        return folder  # an unwritable cache: numba warns and compiles in memory
    prune(base, key)
    return folder


CACHE_FOLDER = configure()
