"""The numba cache: folders keyed per module and its imports, pruning, the compile notice."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from uasfault_env import _numba_cache as cache
from uasfault_env.atmosphere import isa

ROOT = Path(__file__).resolve().parents[1]
DAY = 24 * 3600.0
NOW = 1_800_000_000.0  # a fixed clock (s) for the folders' modification times


def _folder(base: Path, name: str, age_days: float) -> Path:
    path = base / name
    path.mkdir()
    (path / "kernel.nbi").write_bytes(b"x")
    os.utime(path, (NOW - age_days * DAY, NOW - age_days * DAY))
    return path


def test_prune_removes_old_and_surplus_versions_per_module(tmp_path: Path) -> None:
    module = "uasfault_env.dynamics"
    current = _folder(tmp_path, f"{module}-{0:016x}", age_days=100.0)  # in use: kept
    recent = [_folder(tmp_path, f"{module}-{i:016x}", age_days=0.1 * i) for i in range(1, 11)]
    old = _folder(tmp_path, f"{module}-{'f' * 16}", age_days=cache.MAX_AGE_S / DAY + 1.0)
    # Another module's versions are counted apart: its one old folder stays.
    neighbour = _folder(tmp_path, f"detectors.ukf-{1:016x}", age_days=1.0)
    # The earlier layout (one folder for all modules) ages out like any other version.
    layout_recent = _folder(tmp_path, f"{2:016x}", age_days=1.0)
    layout_old = _folder(tmp_path, f"{3:016x}", age_days=cache.MAX_AGE_S / DAY + 1.0)
    foreign = _folder(tmp_path, "not-a-key", age_days=1000.0)  # someone else's: kept
    removed = cache.prune(tmp_path, {module: current.name.rpartition("-")[2]}, now=NOW)
    # 10 recent versions: the 8 most recent stay, the 2 oldest go; the old one goes too.
    assert sorted(removed) == sorted([recent[8], recent[9], old, layout_old])
    assert all(p.is_dir() for p in [current, neighbour, layout_recent, foreign, *recent[:8]])
    assert not any(p.exists() for p in removed)


def test_prune_of_a_missing_folder_does_nothing(tmp_path: Path) -> None:
    assert cache.prune(tmp_path / "absent", {}) == []


def test_the_package_kernels_are_cached_in_their_module_folder() -> None:
    folder = cache.LOCATOR.folder("uasfault_env.atmosphere")
    assert isa.stats.cache_path == str(folder)
    assert folder.is_dir() and folder.parent == cache.LOCATOR.base


def _copy_sources(root: Path) -> cache.SourceTree:
    for package in cache.PACKAGES:
        shutil.copytree(ROOT / package, root / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    return cache.SourceTree(root, cache.PACKAGES)


def _edit(path: Path) -> None:
    path.write_text(path.read_text().replace('"""', '"""Edited. ', 1))


def test_an_edit_changes_the_keys_of_its_importers_only(tmp_path: Path) -> None:
    keys = _copy_sources(tmp_path).keys()
    _edit(tmp_path / "detectors" / "decision.py")
    after = cache.SourceTree(tmp_path, cache.PACKAGES).keys()
    changed = {module for module in keys if after[module] != keys[module]}
    # Importers of the decision logic, directly or through another module.
    assert {"detectors.decision", "detectors.metrics", "detectors.wrappers",
            "detectors.vector_wrappers", "detectors", "agents.evaluation"} <= changed
    # The simulator and env know nothing of the detector; the filters' engine neither.
    assert not any(module.startswith("uasfault_env") for module in changed)
    assert not changed & {"detectors.process_model", "detectors.ukf", "detectors.ukf_lanes",
                          "detectors.bank_kernel", "agents.pid", "agents.suites"}

    _edit(tmp_path / "uasfault_env" / "aerodynamics.py")
    last = cache.SourceTree(tmp_path, cache.PACKAGES).keys()
    changed = {module for module in keys if last[module] != after[module]}
    # The plant, the simulator and the detector's process model call the aerodynamics.
    assert {"uasfault_env.aerodynamics", "uasfault_env.dynamics", "uasfault_env.simulator",
            "uasfault_env.env", "detectors.process_model", "detectors.bank_kernel"} <= changed
    assert not changed & {"uasfault_env.atmosphere", "uasfault_env.randomness",
                          "uasfault_env.wind", "detectors.ukf", "detectors.decision"}


def test_imports_are_resolved_to_modules_relative_ones_included(tmp_path: Path) -> None:
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "from pkg.a import x\n",
        "a.py": "x = 1\n",
        "b.py": "from . import a, missing\nfrom .sub import c as renamed\n",
        "sub/__init__.py": "",
        "sub/c.py": "def f():\n    from ..b import renamed  # inside a function\n",
        "sub/d.py": "import pkg.sub.c\nfrom pkg import x\nfrom .. import *\n",
    }
    for name, text in files.items():
        (package / name).write_text(text)
    tree = cache.SourceTree(tmp_path, ["pkg"])
    assert tree.imports("pkg") == {"pkg.a"}
    assert tree.imports("pkg.b") == {"pkg.a", "pkg", "pkg.sub.c"}  # `missing`: a name of pkg
    assert tree.imports("pkg.sub.c") == {"pkg.b"}
    assert tree.imports("pkg.sub.d") == {"pkg.sub.c", "pkg"}
    assert tree.module_at(str(package / "sub" / "__init__.py")) == "pkg.sub"
    assert tree.module_at(str(tmp_path / "elsewhere.py")) is None


_TINY = {
    "__init__.py": "",
    "callee.py": "from numba import njit\n\nSCALE = 2.0\n\n\n"
                 "@njit(cache=True)\ndef scale(x):\n    return SCALE * x\n",
    "caller.py": "from numba import njit\n\nfrom tiny.callee import scale\n\n\n"
                 "@njit(cache=True)\ndef twice(x):\n    return scale(x) + 1.0\n",
    "other.py": "from numba import njit\n\n\n"
                "@njit(cache=True)\ndef shift(x):\n    return x - 1.0\n",
}
_RUN_TINY = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from uasfault_env import _numba_cache as cache
    cache.install(cache.SourceTree(Path(sys.argv[1]), ["tiny"]), Path(sys.argv[2]))
    from tiny.callee import scale
    from tiny.caller import twice
    from tiny.other import shift
    values = {"twice": twice(1.0), "shift": shift(1.0)}
    stats = {f.__name__: [sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values())]
             for f in (scale, twice, shift)}
    print(json.dumps({"values": values, "stats": stats}))
""")


def _run(code: str, *args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    done = subprocess.run([sys.executable, "-c", code, *args], env={**os.environ, **env},
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return done


@pytest.mark.slow
def test_an_edited_callee_recompiles_its_caller_and_only_it(tmp_path: Path) -> None:
    package = tmp_path / "src" / "tiny"
    package.mkdir(parents=True)
    for name, text in _TINY.items():
        (package / name).write_text(text)
    env = {"PYTHONPATH": f"{tmp_path / 'src'}{os.pathsep}{ROOT}",
           "NUMBA_CACHE_DIR": str(tmp_path / "package-cache")}

    def run() -> tuple[dict[str, float], dict[str, list[int]], str]:
        done = _run(_RUN_TINY, str(tmp_path / "src"), str(tmp_path / "tiny-cache"), env=env)
        out = json.loads(done.stdout)
        return out["values"], out["stats"], done.stderr

    values, stats, stderr = run()  # an empty cache: everything compiles, one notice
    assert values == {"twice": 3.0, "shift": 0.0}
    assert stats == {"scale": [0, 1], "twice": [0, 1], "shift": [0, 1]}
    assert stderr.count(cache.COMPILE_NOTICE) == 1
    values, stats, stderr = run()  # everything loads (the callee inside its caller), no notice
    assert stats == {"scale": [0, 0], "twice": [1, 0], "shift": [1, 0]}
    assert values == {"twice": 3.0, "shift": 0.0} and cache.COMPILE_NOTICE not in stderr

    callee = package / "callee.py"
    callee.write_text(callee.read_text().replace("SCALE = 2.0", "SCALE = 3.0"))
    values, stats, stderr = run()  # the callee and its caller compile; the other loads
    assert values == {"twice": 4.0, "shift": 0.0}  # not the stale 3.0
    assert stats == {"scale": [0, 1], "twice": [0, 1], "shift": [1, 0]}
    assert stderr.count(cache.COMPILE_NOTICE) == 1
    folders = sorted(p.name.rpartition("-")[0] for p in (tmp_path / "tiny-cache").iterdir())
    assert folders == ["sources", "sources", "tiny.callee", "tiny.callee", "tiny.caller",
                       "tiny.caller", "tiny.other"]


_RUN_ISA = "from uasfault_env.atmosphere import isa; print(isa(100.0)[0])"


@pytest.mark.slow
def test_the_first_compile_prints_one_notice_and_a_cached_run_none(tmp_path: Path) -> None:
    env = {"NUMBA_CACHE_DIR": str(tmp_path)}
    first = _run(_RUN_ISA, env=env)
    assert first.stderr == cache.COMPILE_NOTICE + "\n"
    second = _run(_RUN_ISA, env=env)
    assert second.stderr == "" and second.stdout == first.stdout


@pytest.mark.slow
def test_an_unwritable_cache_folder_warns_and_compiles_in_a_temporary_one(
        tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    done = _run(_RUN_ISA, env={"NUMBA_CACHE_DIR": str(blocker / "cache")})
    assert f"the numba cache folder {blocker / 'cache'} is not writable" in done.stderr
    assert float(done.stdout) == pytest.approx(288.15 - 0.0065 * 100.0)
