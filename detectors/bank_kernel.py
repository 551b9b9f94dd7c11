"""One compiled call per bank step: inputs, predict, update and adaptive noise of all filters.

The bank's ``"batched"`` engine. It composes the UKF engine's own kernels
(:mod:`detectors.ukf`: sigma points with Cholesky repair, unscented transform, update) with
the process and measurement models of :mod:`detectors.process_model`, so no Python runs
between the stages and the per-step cost is that of the arithmetic. Filters ``2i`` and
``2i + 1`` belong to aircraft ``i``; chunks of aircraft can run in parallel threads.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from detectors.process_model import AIR_CHANNELS, DELTA, propagate
from detectors.ukf import (
    REPAIR_ABS_FLOOR,
    REPAIR_REL_FLOOR,
    _draw_range,
    _predict_range,
    _update_state_head_range,
)
from uasfault_env.aerodynamics import air_data
from uasfault_env.atmosphere import isa
from uasfault_env.params import KernelParams

#: Columns of a sensor sample (``MEASUREMENT_NAMES`` then altitude) used as inputs.
_THRUST, _ALTITUDE = 11, 12
#: Aircraft per parallel work item.
_CHUNK = 16


@njit(cache=True)
def surface_variance(nis: float, adapt: np.ndarray) -> float:
    """Surface random-walk variance (rad^2) after a squared normalised innovation ``nis``.

    ``adapt`` is ``q_min^2, q_max^2, nis_low, nis_high``: the variance rises linearly from
    ``q_min^2`` at ``nis_low`` to ``q_max^2`` at ``nis_high`` (see ``UKFBank.step``).
    """
    w = min(max((nis - adapt[2]) / (adapt[3] - adapt[2]), 0.0), 1.0)
    return (1.0 - w) * adapt[0] + w * adapt[1]


@njit(cache=True)
def bank_range(lo: int, hi: int, meas: np.ndarray, dt: float, order: int, kp: KernelParams,
               Wm: np.ndarray, Wc: np.ndarray, scale: float, adapt: np.ndarray,
               x: np.ndarray, P: np.ndarray, Q: np.ndarray, R: np.ndarray,
               repairs: np.ndarray) -> int:
    """Advance the filters of aircraft ``lo..hi-1`` by one sample; returns repairs made.

    Args:
        meas: (N, 13) sensor samples. dt: step (s). order: integrator order (1, 2 or 4).
        kp: airframe constants. Wm, Wc: sigma weights. scale: ``n + lambda``.
        adapt: (4,) ``q_min^2, q_max^2, nis_low, nis_high`` of the adaptive surface noise.
        x, P, Q: (2N, 9), (2N, 9, 9), (2N, 9, 9) filter states, covariances, process noise
            (updated in place). R: (1, 11, 11) measurement noise. repairs: (2N,) counts.

    The sigma points and the other per-step quantities live only in this call (sized for
    the chunk), so the memory kept per aircraft is its states, covariances and noise.
    """
    a, b = 2 * lo, 2 * hi
    nb = b - a
    n = x.shape[1]
    ns = Wm.shape[0]
    m = R.shape[1]
    xs, Ps, Qs, reps = x[a:b], P[a:b], Q[a:b], repairs[a:b]
    sig = np.empty((nb, ns, n))
    sig_f = np.empty((nb, ns, n))
    sig_air = np.empty((nb, ns, AIR_CHANNELS))
    x_prior, P_prior = np.empty((nb, n)), np.empty((nb, n, n))
    zp, S, y, z = np.empty((nb, m)), np.empty((nb, m, m)), np.empty((nb, m)), np.empty((nb, m))
    # The update's optional outputs (gain, posterior copies, distance, likelihood) are not
    # asked for: empty placeholders.
    x_post, P_post, K = np.empty((0, n)), np.empty((0, n, n)), np.empty((0, n, m))
    maha, loglik = np.empty(0), np.empty(0)
    total = _draw_range(0, nb, xs, Ps, scale, sig, reps, REPAIR_REL_FLOOR, REPAIR_ABS_FLOOR)
    for i in range(lo, hi):
        f = 2 * (i - lo)
        thrust = meas[i, _THRUST]
        rho = isa(meas[i, _ALTITUDE])[2]
        # Each filter's other surface: the other filter's latest estimate (paper Fig. 1).
        ail = xs[f, DELTA]
        ele = xs[f + 1, DELTA]
        for k in range(ns):
            propagate(sig[f, k], True, ele, thrust, rho, dt, order, kp, sig_f[f, k])
            propagate(sig[f + 1, k], False, ail, thrust, rho, dt, order, kp, sig_f[f + 1, k])
        for j in range(m):
            z[f, j] = meas[i, j]
            z[f + 1, j] = meas[i, j]
    total += _predict_range(0, nb, sig_f, Wm, Wc, Qs, scale, xs, Ps, x_prior, P_prior, sig,
                            reps, REPAIR_REL_FLOOR, REPAIR_ABS_FLOOR)
    # The measurement's first 8 channels are the state itself (eq. 47), whose statistics
    # the update takes from P; only the air data are computed per sigma point. Sigma points
    # along the covariance factor's columns 4-9 share the mean's u, v, w (the factor is
    # lower triangular), hence its air data.
    for f in range(nb):
        va, alpha, beta = air_data(sig[f, 0, 0], sig[f, 0, 1], sig[f, 0, 2])
        for k in range(ns):
            if (sig[f, k, 0] != sig[f, 0, 0] or sig[f, k, 1] != sig[f, 0, 1]
                    or sig[f, k, 2] != sig[f, 0, 2]):
                sig_air[f, k, 0], sig_air[f, k, 1], sig_air[f, k, 2] = air_data(
                    sig[f, k, 0], sig[f, k, 1], sig[f, k, 2])
            else:
                sig_air[f, k, 0], sig_air[f, k, 1], sig_air[f, k, 2] = va, alpha, beta
    total += _update_state_head_range(0, nb, x_prior, P_prior, sig, sig_air, z, R, Wm, Wc, xs,
                                      Ps, x_post, P_post, zp, S, K, y, maha, loglik, reps,
                                      REPAIR_REL_FLOOR, REPAIR_ABS_FLOOR, False)
    # Innovation-adaptive random walk of the surface state (see UKFBank.step).
    for f in range(nb):
        key = 3 if f % 2 == 0 else 4  # roll rate for UKF1, pitch rate for UKF2
        Qs[f, DELTA, DELTA] = surface_variance(y[f, key] ** 2 / S[f, key, key], adapt)
    return total


@njit(cache=True)
def bank_serial(meas: np.ndarray, dt: float, order: int, kp_record: np.ndarray,
                Wm: np.ndarray, Wc: np.ndarray, scale: float, adapt: np.ndarray,
                x: np.ndarray, P: np.ndarray, Q: np.ndarray, R: np.ndarray,
                repairs: np.ndarray) -> int:
    """:func:`bank_range` over all aircraft, in this thread; ``kp_record``: the airframe as
    :func:`uasfault_env.params.kernel_record`."""
    return bank_range(0, meas.shape[0], meas, dt, order, kp_record[0], Wm, Wc, scale, adapt,
                      x, P, Q, R, repairs)


@njit(cache=True, parallel=True)
def bank_parallel(meas: np.ndarray, dt: float, order: int, kp_record: np.ndarray,
                  Wm: np.ndarray, Wc: np.ndarray, scale: float, adapt: np.ndarray,
                  x: np.ndarray, P: np.ndarray, Q: np.ndarray, R: np.ndarray,
                  repairs: np.ndarray) -> int:
    """:func:`bank_range` over chunks of aircraft in parallel threads (same results).

    ``kp_record``: the airframe as :func:`uasfault_env.params.kernel_record` (read inside
    the loop: numba 0.68 cannot hand a record variable to a parallel loop's body).
    """
    num = meas.shape[0]
    chunks = (num + _CHUNK - 1) // _CHUNK
    total = 0
    for c in prange(chunks):
        lo = c * _CHUNK
        hi = min(num, lo + _CHUNK)
        total += bank_range(lo, hi, meas, dt, order, kp_record[0], Wm, Wc, scale, adapt, x, P,
                            Q, R, repairs)
    return total
