"""Keep numba's on-disk cache in a folder keyed by the package sources.

numba's ``cache=True`` re-validates a cached function only against its own source file, so
an edit to a function it calls in another module (the aerodynamics called by the plant,
say) would leave stale machine code in use. Keying the cache folder by a hash of every
source file of ``uasfault_env`` and ``detectors`` makes any edit start a fresh cache.
A cache folder chosen by the user (``NUMBA_CACHE_DIR``) is respected, with the same key
appended. Imported first by both packages, before any compiled function is defined.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

_ROOT = Path(__file__).resolve().parent.parent


def _source_key() -> str:
    digest = hashlib.sha256(numba.__version__.encode())
    for package in ("uasfault_env", "detectors"):
        for path in sorted((_ROOT / package).glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def configure() -> Path:
    """Point numba's cache at ``<base>/<key>`` and return that folder."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    base = Path(user) if user else Path(os.environ.get(
        "XDG_CACHE_HOME", Path.home() / ".cache")) / "uasfault" / "numba"
    folder = base / _source_key()
    numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]
    return folder


CACHE_FOLDER = configure()
