"""Campaigns past one process: run independent tasks (evaluation chunks, training seeds)
in this process, in worker processes, or on Ray.

An executor maps a function over tasks and returns the results in task order:
:func:`make_executor` builds one for a backend. ``"local"`` runs in this process
(``workers=1``) or in ``workers`` spawned processes; ``"ray"`` (the ``cluster`` extra,
``pip install -e '.[cluster]'``; imported only here and only then) starts an embedded
local Ray of ``workers`` CPUs, ``ray.init(num_cpus=workers)``, or joins the cluster at
``address`` (``ray.init(address=...)``, e.g. ``"auto"`` or ``"ray://head:10001"``; the
package must be installed on its nodes). Every task is seeded by its own arguments, so
the results do not depend on the backend or the number of workers.

numba's threads: each worker runs the compiled kernels in :data:`WORKER_THREADS` thread
(``numba.set_num_threads`` in a spawned worker, ``NUMBA_NUM_THREADS`` in the runtime
environment of Ray's; this process is left alone), because the parallelism is the
workers' and threads that wait on each other on a shared machine cost more than they
bring (measured: the test suite's vector env with the detector at N = 105 ran 3-4x slower
with two threads than with one while another process kept a core busy).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["BACKENDS", "WORKER_THREADS", "Executor", "make_executor"]

BACKENDS = ("local", "ray")
"""Backends of :func:`make_executor`."""
WORKER_THREADS = 1
"""numba threads of each worker process."""

Executor = Callable[[Callable[[Any], Any], Sequence[Any]], list[Any]]


def _serial(function: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
    return [function(t) for t in tasks]


def _worker_threads() -> None:
    """Initializer of a spawned worker: numba's threads (this process's only)."""
    import numba

    numba.set_num_threads(WORKER_THREADS)  # 1: at most the threads numba launched


def _processes(workers: int) -> Executor:
    def run(function: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        if len(tasks) <= 1:
            return _serial(function, tasks)
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=min(workers, len(tasks)),
                                                    mp_context=context,
                                                    initializer=_worker_threads) as pool:
            return list(pool.map(function, tasks))

    return run


def _ray(workers: int | None, address: str | None) -> Executor:
    try:
        import ray
    except ImportError:
        raise ValueError("backend 'ray' needs Ray: install the cluster extra, "
                         "pip install -e '.[cluster]'") from None

    def run(function: Callable[[Any], Any], tasks: Sequence[Any]) -> list[Any]:
        if not ray.is_initialized():
            env = {"env_vars": {"NUMBA_NUM_THREADS": str(WORKER_THREADS)}}
            if address is None:
                ray.init(num_cpus=workers, include_dashboard=False, runtime_env=env,
                         log_to_driver=False)
            else:
                ray.init(address=address, runtime_env=env, log_to_driver=False)
        remote = ray.remote(num_cpus=1)(function)
        return list(ray.get([remote.remote(t) for t in tasks]))

    return run


def make_executor(backend: str = "local", workers: int = 1,
                  address: str | None = None) -> Executor:
    """An executor (module docstring) for ``backend`` (one of :data:`BACKENDS`).

    Args:
        backend: ``"local"`` or ``"ray"``.
        workers: processes of the local backend (1: this process), CPUs of an embedded
            Ray (ignored when joining a cluster).
        address: a Ray cluster to join (backend ``"ray"`` only); None starts a local Ray.

    Raises:
        ValueError: on an unknown backend, ``workers`` < 1, an ``address`` with the local
            backend, or a Ray backend without Ray installed.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if backend == "local":
        if address is not None:
            raise ValueError("address names a Ray cluster: it needs backend 'ray'")
        return _serial if workers == 1 else _processes(workers)
    return _ray(workers, address)
