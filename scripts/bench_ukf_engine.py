"""Benchmark `detectors.ukf.BatchUKF` against filterpy's `UnscentedKalmanFilter`.

Model: a 9-state nonlinear toy system with cheap dynamics (the size of one filter of the
Yang et al. (2013) bank: 9 states, 8 measurements ``z = [I8 0] x``), dt = 0.01 s.
Before timing, the script checks that BatchUKF (batch=1) reproduces filterpy on this model
and exits with status 1 if it does not.

Usage:
    .venv/bin/python scripts/bench_ukf_engine.py [--steps 2000] [--batches 1024 4096]

Prints microseconds per ``predict() + update()`` for filterpy (one filter), for BatchUKF at
batch=1, and per step and per filter for the larger batches, serial and parallel
(numba threads), with and without the cost of the user's ``fx``/``hx``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

import numba
import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import NDArray

from detectors.ukf import BatchUKF

N_X, N_Z, DT = 9, 8, 0.01
_A = -0.5 * np.eye(N_X) + 0.2 * np.diag(np.ones(N_X - 1), 1) - 0.2 * np.diag(np.ones(N_X - 1), -1)
_Q = 1e-6 * np.eye(N_X)
_R = 1e-3 * np.eye(N_Z)


def fx_one(x: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Toy dynamics for one state vector (9,)."""
    return x + dt * (_A @ x + 0.3 * np.sin(np.roll(x, 1)) * np.cos(x))


def hx_one(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """First eight states, (8,)."""
    return x[:N_Z]


def fx_batch(X: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Same dynamics for all sigma points of all filters, (batch, 19, 9)."""
    return X + dt * (X @ _A.T + 0.3 * np.sin(np.roll(X, 1, axis=-1)) * np.cos(X))


def hx_batch(X: NDArray[np.float64]) -> NDArray[np.float64]:
    """First eight states, (batch, 19, 8)."""
    return X[..., :N_Z]


def _make_filterpy() -> UnscentedKalmanFilter:
    points = MerweScaledSigmaPoints(N_X, 1e-3, 2.0, 0.0)
    ukf = UnscentedKalmanFilter(N_X, N_Z, DT, hx_one, fx_one, points)
    ukf.x = np.linspace(0.1, 0.9, N_X)
    ukf.P = 0.1 * np.eye(N_X)
    ukf.Q, ukf.R = _Q.copy(), _R.copy()
    return ukf


def _make_batch(batch: int, parallel: bool | None = None) -> BatchUKF:
    ukf = BatchUKF(N_X, N_Z, DT, fx_batch, hx_batch, batch=batch, parallel=parallel)
    ukf.x = np.linspace(0.1, 0.9, N_X)
    ukf.P = 0.1 * np.eye(N_X)
    ukf.Q, ukf.R = _Q, _R
    return ukf


def _time(step: Callable[[int], None], steps: int) -> float:
    """Best-of-3 mean seconds per call of step(k)."""
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for k in range(steps):
            step(k)
        best = min(best, (time.perf_counter() - t0) / steps)
    return float(best)


def _check_against_filterpy(zs: NDArray[np.float64]) -> float:
    ref, ours = _make_filterpy(), _make_batch(1)
    worst = 0.0
    for z in zs[:300]:
        ref.predict()
        ref.update(z)
        ours.predict()
        ours.update(z[None])
        worst = max(worst, float(np.linalg.norm(ours.x[0] - ref.x) / np.linalg.norm(ref.x)))
    return worst


def main() -> int:
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps timed at batch=1")
    parser.add_argument("--batches", type=int, nargs="+", default=[1024, 4096])
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    zs = np.linspace(0.1, 0.8, N_Z) + 0.03 * rng.standard_normal((args.steps, N_Z))

    err = _check_against_filterpy(zs)
    print(f"consistency: max relative |x_BatchUKF - x_filterpy| over 300 steps = {err:.2e}")
    if not err < 1e-6:
        print("BatchUKF disagrees with filterpy; not benchmarking")
        return 1

    ref = _make_filterpy()

    def fp_step(k: int) -> None:
        ref.predict()
        ref.update(zs[k])

    one = _make_batch(1)
    zb = zs[:, None, :].copy()

    def b1_step(k: int) -> None:
        one.predict()
        one.update(zb[k])

    n_fp = max(200, args.steps // 4)
    t_fp = _time(fp_step, n_fp)
    b1_step(0)  # JIT warm-up (compiled kernels are cached on disk after the first run)
    t_b1 = _time(b1_step, args.steps)
    print(f"numba {numba.__version__}, threads={numba.get_num_threads()}, 9 states, 8 measurements")
    print(f"filterpy UnscentedKalmanFilter  batch=1   : {t_fp * 1e6:8.1f} us / predict+update")
    X1 = np.broadcast_to(np.linspace(0.1, 0.9, N_X), (1, 2 * N_X + 1, N_X)).copy()

    def model1(k: int) -> None:
        hx_batch(fx_batch(X1, DT))

    t_model1 = _time(model1, args.steps)
    print(f"BatchUKF                        batch=1   : {t_b1 * 1e6:8.1f} us / predict+update"
          f"   ({t_fp / t_b1:.1f}x faster; engine only, without fx/hx: "
          f"{(t_b1 - t_model1) * 1e6:.1f} us)")

    for nb in args.batches:
        zbn = np.broadcast_to(zs[:, None, :], (args.steps, nb, N_Z))
        nsteps = max(5, min(200, 200_000 // nb))
        X = np.broadcast_to(np.linspace(0.1, 0.9, N_X), (nb, 2 * N_X + 1, N_X)).copy()

        def model_only(k: int, X: NDArray[np.float64] = X) -> None:
            hx_batch(fx_batch(X, DT))

        t_model = _time(model_only, nsteps)
        for parallel in (False, True):
            ukf = _make_batch(nb, parallel=parallel)

            def bn_step(k: int, ukf: BatchUKF = ukf, zbn: NDArray[np.float64] = zbn) -> None:
                ukf.predict()
                ukf.update(zbn[k])

            bn_step(0)
            t = _time(bn_step, nsteps)
            label = "parallel" if parallel else "serial  "
            print(
                f"BatchUKF {label}  batch={nb:<5d}: {t * 1e3:8.2f} ms / step = "
                f"{t / nb * 1e6:6.2f} us per filter (engine only, without fx/hx: "
                f"{(t - t_model) / nb * 1e6:6.2f} us)"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
