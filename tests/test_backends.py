"""Campaign backends: worker processes and a local two-worker Ray give the serial results.

The reference is the in-process run (no executor): the same flights and the same training
seeds must come back equal, bit for bit, from other processes.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from agents.campaign import make_executor
from agents.ftpid import FaultTolerantPID
from agents.pid import PIDAutopilot
from agents.suites import Scenario, make_scenario
from agents.vector_evaluation import evaluate_batched
from detectors import DecisionParams
from uasfault_env.faults import Fault

DEG = math.pi / 180.0
ROOT = Path(__file__).resolve().parents[1]
ON = DecisionParams().warmup + 1.0


def _suite() -> list[Scenario]:
    return [make_scenario((Fault("elevator", "lock_in_place", ON, position=3 * DEG),), 31,
                          ON + 3.0, "none", name="lock"),
            make_scenario((Fault("aileron", "hard_over", ON, direction=-1),), 32, ON + 3.0,
                          "moderate", name="hard-over", plant_uncertainty=0.1),
            make_scenario((), 33, ON + 3.0, "moderate", name="nominal", plant_uncertainty=0.1)]


def test_bad_backends_are_refused() -> None:
    with pytest.raises(ValueError, match="backend must be one of"):
        make_executor("dask")
    with pytest.raises(ValueError, match="workers must be"):
        make_executor("local", 0)
    with pytest.raises(ValueError, match="needs backend 'ray'"):
        make_executor("local", 1, address="auto")


@pytest.mark.slow
def test_worker_processes_give_the_serial_results() -> None:
    factories = {"pid": PIDAutopilot, "ftpid": FaultTolerantPID}
    serial = evaluate_batched(factories, _suite(), batch=2)
    assert evaluate_batched(factories, _suite(), batch=2,
                            executor=make_executor("local", 2)) == serial


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    yield make_executor("ray", 2)
    ray.shutdown()


@pytest.mark.slow
def test_local_two_worker_ray_gives_the_serial_results(ray_local) -> None:
    import ray

    factories = {"pid": PIDAutopilot, "ftpid": FaultTolerantPID}
    serial = evaluate_batched(factories, _suite(), batch=2)
    assert evaluate_batched(factories, _suite(), batch=2, executor=ray_local) == serial
    assert ray.cluster_resources().get("CPU") == 2.0


@pytest.mark.slow
def test_evaluate_script_on_ray_equals_the_local_backend(tmp_path: Path) -> None:
    """``scripts/evaluate.py --backend ray`` (a local Ray of 2 CPUs), the shipped policy
    and the fault-tolerant PID on a suite of both conditions: the local results."""
    pytest.importorskip("ray")
    pytest.importorskip("stable_baselines3")
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps([s.to_dict() for s in _suite()]))
    runs = {}
    for backend in ("local", "ray"):
        out = tmp_path / f"{backend}.json"
        proc = subprocess.run(
            [sys.executable, str(ROOT / "scripts" / "evaluate.py"), "--controller", "ftpid",
             "--controller", "sb3:agents/policies/ppo_residual_ftpid", "--suite", str(suite),
             "--backend", backend, "--workers", "2", "--json", str(out)],
            capture_output=True, text=True, timeout=900, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        runs[backend] = json.loads(out.read_text())["results"]
    assert runs["ray"] == runs["local"] and len(runs["local"]) == 6


def _train(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "train.py"), *args],
                          capture_output=True, text=True, timeout=900, cwd=ROOT)


@pytest.mark.slow
@pytest.mark.training
def test_training_seeds_on_ray_equal_the_local_ones(tmp_path: Path) -> None:
    """``--seeds 0-1 --backend ray`` (a local Ray of 2 CPUs) trains the models that the
    local backend trains, parameter for parameter; summary.json lists both seeds."""
    pytest.importorskip("ray")
    torch = pytest.importorskip("torch")
    from agents.sb3_policy import SB3Policy

    common = ("--algo", "ppo", "--faults", "train", "--turbulence", "none,moderate",
              "--plant-uncertainty", "0.1", "--episode-seconds", "8", "--num-envs", "2",
              "--timesteps", "512", "--set", "n_steps=128", "--checkpoint-every", "0",
              "--no-progress", "--seeds", "0-1")
    local = _train(*common, "--out", str(tmp_path / "local"))
    assert local.returncode == 0, local.stderr
    on_ray = _train(*common, "--backend", "ray", "--workers", "2", "--out",
                    str(tmp_path / "ray"))
    assert on_ray.returncode == 0, on_ray.stderr
    for seed in (0, 1):
        a = SB3Policy.load(tmp_path / "local" / f"seed-{seed}").model.policy.state_dict()
        b = SB3Policy.load(tmp_path / "ray" / f"seed-{seed}").model.policy.state_dict()
        for key, value in a.items():
            assert torch.equal(value, b[key]), (seed, key)
        config = json.loads((tmp_path / "ray" / f"seed-{seed}" / "config.json").read_text())
        assert config["seed"] == seed and config["env"]["fault_sampler"] == "train"
    zero = SB3Policy.load(tmp_path / "local" / "seed-0").model.policy.state_dict()
    one = SB3Policy.load(tmp_path / "local" / "seed-1").model.policy.state_dict()
    assert any(not torch.equal(v, one[k]) for k, v in zero.items())
    summary = json.loads((tmp_path / "ray" / "summary.json").read_text())
    assert summary["seeds"] == [0, 1] and summary["backend"] == "ray"
