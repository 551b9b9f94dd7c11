"""Kernels compiled in a child process into the cache, and the bank's step called at its
address (the first run's two time savers: ``uasfault_env._numba_cache.compile_in_child``,
``detectors.bank_kernel.call_compiled``)."""

from __future__ import annotations

import copy
import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import uasfault_env  # noqa: F401  (registers UASFault-v0)
from detectors import UKFBankObservation
from uasfault_env import _numba_cache as cache

ROOT = Path(__file__).resolve().parents[1]

_CHILD_ISA = textwrap.dedent("""
    import json, sys
    from uasfault_env import _numba_cache as cache
    from uasfault_env.atmosphere import isa
    child = cache.compile_in_child([(isa, (100.0,))])
    same = child is not None and cache.compile_in_child([(isa, (100.0,))]) is child
    if sys.argv[1] == "kill":
        child._process.kill()
    done = child.wait() if child is not None else None
    again = cache.compile_in_child([(isa, (100.0,))])
    value = isa(100.0)[0]
    print(json.dumps({"child": child is not None, "same": same, "done": done,
                      "again": again is not None,
                      "hits": sum(isa.stats.cache_hits.values()),
                      "misses": sum(isa.stats.cache_misses.values()), "value": value}))
""")


def _run_child_isa(tmp_path: Path, how: str, setting: str) -> tuple[dict[str, object], str]:
    # Run as a script from a folder that holds a decoy package: the child must import the
    # packages the parent runs (its module path), not those of its working folder.
    script = tmp_path / "script.py"
    script.write_text(_CHILD_ISA)
    decoy = tmp_path / "decoy" / "uasfault_env"
    decoy.mkdir(parents=True)
    (decoy / "__init__.py").write_text("raise ImportError('the decoy package')\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": str(ROOT), cache.CHILD_VARIABLE: setting}
    done = subprocess.run([sys.executable, str(script), how], env=env, cwd=decoy.parent,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), done.stderr


@pytest.mark.slow
def test_a_child_compiles_into_the_cache_and_the_caller_loads(tmp_path: Path) -> None:
    out, stderr = _run_child_isa(tmp_path, "wait", "1")
    # The child compiled (a second request while it ran was the same child); the caller
    # loaded the kernel, compiled nothing, and printed the notice (once) for the child; a
    # request after it finds the kernel cached.
    assert out == {"child": True, "same": True, "done": True, "again": False, "hits": 1,
                   "misses": 0, "value": pytest.approx(288.15 - 0.0065 * 100.0)}
    assert stderr == cache.COMPILE_NOTICE + "\n"


@pytest.mark.slow
def test_a_killed_child_leaves_the_compile_to_the_caller(tmp_path: Path) -> None:
    out, stderr = _run_child_isa(tmp_path, "kill", "1")
    assert out["child"] is True and out["done"] is False
    assert out["misses"] == 1 and out["hits"] == 0  # compiled by the caller
    assert out["value"] == pytest.approx(288.15 - 0.0065 * 100.0)
    assert stderr.count(cache.COMPILE_NOTICE) == 1


@pytest.mark.slow
def test_no_child_when_switched_off(tmp_path: Path) -> None:
    out, _ = _run_child_isa(tmp_path, "wait", "0")
    assert out["child"] is False and out["same"] is False and out["misses"] == 1


def test_a_copy_of_a_child_compile_does_not_wait() -> None:
    process = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        child = cache.ChildCompile(process)
        assert pickle.loads(pickle.dumps(child)).wait() is False  # returns at once
        assert copy.deepcopy(child).wait() is False
    finally:
        process.kill()
        process.wait()


def _flown(env: UKFBankObservation, steps: int) -> list[np.ndarray]:
    obs, _ = env.reset(seed=3)
    trace = []
    for _ in range(steps):
        obs, *_ = env.step(obs[15:18].copy())
        trace.append(obs)
    return trace


def test_the_bank_step_address_is_found_again_by_a_copy() -> None:
    env = UKFBankObservation(gym.make("UASFault-v0"))
    _flown(env, 3)
    assert env._group_step[0] != 0
    for copied in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert copied._group_step == (0, 0)  # an address of this process is not copied
        np.testing.assert_array_equal(_flown(copied, 20), _flown(env, 20))


def test_an_address_for_other_types_raises_instead_of_calling() -> None:
    env = UKFBankObservation(gym.make("UASFault-v0"))
    obs = _flown(env, 1)[-1]
    env._group_step = (env._group_step[0], env._group_step[1] ^ 1)
    with pytest.raises(ValueError, match="a kernel's for other argument types"):
        env.step(obs[15:18].copy())


def test_no_child_on_a_busy_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    from uasfault_env.atmosphere import isa

    monkeypatch.delenv(cache.CHILD_VARIABLE, raising=False)
    monkeypatch.setattr(cache, "_idle_cores", lambda: 0.0)
    assert cache.compile_in_child([(isa, (np.float32(100.0),))]) is None
