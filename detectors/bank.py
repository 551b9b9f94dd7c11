"""The paper's bank of two UKFs (Yang et al. 2013, Sec. III-B and Fig. 1), for N aircraft.

UKF1 estimates the effective aileron as a ninth state and takes UKF2's elevator estimate as
if it were the command; UKF2 estimates the effective elevator and takes UKF1's aileron
estimate. Both run on the measurements ``u v w p q r phi theta`` plus airspeed, angle of
attack and sideslip, with the measured thrust and altitude as inputs.

Two engines run the same bank:

* ``"batched"``: all 2N filters (filter ``2i`` is aircraft i's UKF1, ``2i + 1`` its UKF2)
  advanced in one compiled call (:mod:`detectors.bank_kernel`) built from the kernels of
  the UKF engine :mod:`detectors.ukf` and the compiled process and measurement models;
* ``"filterpy"``: one :class:`filterpy.kalman.UnscentedKalmanFilter` object per filter, the
  reference a user trusts (slow: Python calls per sigma point).

The bank knows nothing of Gymnasium; :mod:`detectors.wrappers` connects it to the env.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from detectors.bank_kernel import (
    bank_parallel,
    bank_serial,
    pack_constants,
    store_size,
    store_views,
    surface_variance,
)
from detectors.process_model import DELTA, DIM_X, DIM_Z, measure, propagate
from detectors.ukf import merwe_weights
from uasfault_env.atmosphere import isa
from uasfault_env.params import AerosondeParams, KernelParams, kernel_record

if TYPE_CHECKING:
    from filterpy.kalman import UnscentedKalmanFilter

ENGINES = ("batched", "filterpy")
#: From this many aircraft on, the batched engine runs in parallel threads.
PARALLEL_MIN_AIRCRAFT = 64
#: Process-model discretisations and their order.
INTEGRATORS = {"euler": 1, "heun": 2, "rk4": 4}
#: Column of thrust and altitude in a sensor sample (``MEASUREMENT_NAMES`` then altitude).
THRUST, ALTITUDE = 11, 12
_DEG = math.pi / 180.0
#: Rigid-body states taken from UKF1 (v, p, r, phi); the others from UKF2 (see x_hat).
FROM_UKF1 = np.array([False, True, False, True, False, True, True, False])


@dataclass(frozen=True)
class BankParams:
    """Tuning of the bank (process noise as standard deviations per filter step).

    The paper gives no filter tuning; these values are ours, chosen on the paper presets
    (``scripts/reproduce_paper.py``) and held by the tests.
    """

    #: Discretisation of the process model: "euler" (the paper's eq. 27), "heun" or "rk4".
    integrator: str = "heun"
    alpha: float = 1.0  #: Merwe sigma spread (1: no negative mean weight)
    beta: float = 2.0  #: Merwe prior-distribution parameter (2: Gaussian)
    kappa: float = 0.0  #: Merwe secondary scaling
    q_velocity: float = 0.005  #: m/s per step, u v w
    q_rate: float = 0.0005  #: rad/s per step, p q r
    q_angle: float = 1e-4  #: rad per step, phi theta
    #: rad per step, random walk of the surface states while the surface is steady ...
    q_surface_min: float = 0.1 * _DEG
    #: ... and while it moves: see :meth:`UKFBank.step` (innovation-adaptive process noise).
    q_surface_max: float = 1.0 * _DEG
    #: Squared normalised innovation of the surface's key rate (p for the aileron, q for
    #: the elevator) at which adaptation starts, and at which it is complete.
    adapt_low: float = 4.0
    adapt_high: float = 25.0
    initial_surface_std: float = 5.0 * _DEG  #: rad, prior spread of the surface states
    #: Floor on each measurement standard deviation (keeps R invertible without noise),
    #: as a fraction of the paper's noise level of that channel.
    noise_floor: float = 1e-2

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"BankParams.integrator must be one of {tuple(INTEGRATORS)}, "
                             f"got {self.integrator!r}")
        for f in fields(self):
            if f.name == "integrator":
                continue
            value = getattr(self, f.name)
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value)):
                raise ValueError(f"BankParams.{f.name} must be a finite number, got {value!r}")
            if f.name != "kappa" and value <= 0.0:
                raise ValueError(f"BankParams.{f.name} must be > 0, got {value!r}")
        if not self.q_surface_min <= self.q_surface_max:
            raise ValueError("BankParams.q_surface_min must be <= q_surface_max")
        if not self.adapt_low < self.adapt_high:
            raise ValueError("BankParams.adapt_low must be < adapt_high")

    def process_noise(self) -> np.ndarray:
        """Q (9, 9) of a filter whose surface is steady."""
        std = np.array([self.q_velocity] * 3 + [self.q_rate] * 3 + [self.q_angle] * 2
                       + [self.q_surface_min])
        return np.diag(std**2)


def measurement_noise(sensor_std: np.ndarray, floor: float) -> np.ndarray:
    """R (11, 11) from the sensors' standard deviations (``SensorParams.std()``)."""
    from uasfault_env.sensors import SensorParams

    paper = SensorParams().std()[:DIM_Z]
    given = np.asarray(sensor_std, dtype=np.float64)
    if given.ndim != 1 or given.shape[0] < DIM_Z or not np.all(np.isfinite(given)):
        raise ValueError(f"sensor_std must be a finite 1-D array of at least {DIM_Z} "
                         f"standard deviations (SensorParams.std()), got shape {given.shape}")
    std = np.maximum(given[:DIM_Z], floor * paper)
    return np.diag(std**2)


@numba.njit(cache=True)
def _surface_readout(x: np.ndarray, P: np.ndarray, hat: np.ndarray, std: np.ndarray) -> None:
    """Each aircraft's two surface estimates and standard deviations (rad) from its filters
    (one compiled call: four numpy slice assignments cost 2 us for one aircraft)."""
    for i in range(hat.shape[0]):
        for j in range(2):
            hat[i, j] = x[2 * i + j, DELTA]
            std[i, j] = math.sqrt(P[2 * i + j, DELTA, DELTA])


@numba.njit(cache=True)
def state_estimate(x: np.ndarray, from_ukf1: np.ndarray, out: np.ndarray) -> None:
    """Each aircraft's 8 rigid-body states, entry j from UKF1 where ``from_ukf1[j]``."""
    for i in range(out.shape[0]):
        for j in range(8):
            out[i, j] = x[2 * i if from_ukf1[j] else 2 * i + 1, j]


class UKFBank:
    """Two UKFs per aircraft estimating the effective aileron and elevator.

    Args:
        num: number of aircraft N.
        dt: filter step (s): the simulation step.
        sensor_std: the sensors' standard deviations (13,), ``SensorParams.std()``.
        airframe: the airframe the process model flies (default Aerosonde).
        params: tuning; :class:`BankParams` defaults when None.
        engine: ``"batched"`` or ``"filterpy"``.

    Read-outs are views of the bank's buffers, valid until the next :meth:`step`; copy
    them to keep them.

    Attributes:
        x_hat: (N, 8) state estimates ``u v w p q r phi theta`` (lateral from UKF1,
            longitudinal from UKF2).
        delta_hat: (N, 2) effective aileron and elevator estimates (rad).
        delta_std: (N, 2) their standard deviations (rad).
    """

    def __init__(self, num: int, dt: float, sensor_std: np.ndarray,
                 airframe: AerosondeParams | None = None, params: BankParams | None = None,
                 engine: str = "batched") -> None:
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if not (isinstance(num, int) and num >= 1):
            raise ValueError(f"num must be an integer >= 1, got {num!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        self.num = num
        self.dt = float(dt)
        self.engine = engine
        self.params = params or BankParams()
        self.kernel_params: KernelParams = (airframe or AerosondeParams()).kernel()
        self._kernel_record = kernel_record(self.kernel_params)
        self._order = INTEGRATORS[self.params.integrator]
        self._own_is_aileron = np.tile(np.array([True, False]), num)
        # Each filter's key channel: roll rate p for UKF1, pitch rate q for UKF2.
        self._key = np.tile(np.array([3, 4]), num)
        self._rows = np.arange(2 * num)
        r = measurement_noise(sensor_std, self.params.noise_floor)
        self._r_std = np.sqrt(np.diag(r))
        nb = 2 * num
        wm, wc = merwe_weights(DIM_X, self.params.alpha, self.params.beta, self.params.kappa)
        # (lambda + n), with the same arithmetic as filterpy's sigma_points.
        lambda_ = self.params.alpha**2 * (DIM_X + self.params.kappa) - DIM_X
        scale = float(lambda_ + DIM_X)
        self._adapt = np.array([self.params.q_surface_min**2, self.params.q_surface_max**2,
                                self.params.adapt_low, self.params.adapt_high])
        self._r = r[np.newaxis].copy()
        self._consts = pack_constants(self.dt, scale, self._adapt, wm, wc)
        # Filters and read-outs in one buffer, the compiled step's one argument for them.
        self._store = np.zeros(store_size(num))
        (self._x, self._P, self._q, self._delta_hat,
         self._delta_std) = store_views(self._store, num)
        self._P[:] = np.eye(DIM_X)
        self._q[:] = np.diag(self.params.process_noise())  # Q's diagonal
        self._filters: list[UnscentedKalmanFilter] = []
        if engine == "filterpy":
            self._filters = [self._filterpy_filter(np.diag(self._q[b]), r,
                                                   bool(self._own_is_aileron[b]))
                             for b in range(nb)]
            # Per-filter inputs and read-outs of the reference engine.
            self._y = np.zeros((nb, DIM_Z))
            self._s_key = np.ones(nb)
            self._other = np.zeros(nb)
            self._thrust = np.zeros(nb)
            self._rho = np.zeros(nb)
            self._z = np.zeros((nb, DIM_Z))
        self._repairs = np.zeros(nb, dtype=np.int64)
        parallel = num >= PARALLEL_MIN_AIRCRAFT and numba.get_num_threads() > 1
        self._kernel = None if engine == "filterpy" else (bank_parallel if parallel
                                                          else bank_serial)

    # --- models ------------------------------------------------------------------------
    def _filterpy_filter(self, q: np.ndarray, r: np.ndarray,
                         own_is_aileron: bool) -> UnscentedKalmanFilter:
        # Imported here, not with the module: filterpy's import pulls in scipy.stats.
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

        kp = self.kernel_params
        order = self._order
        def fx(x: np.ndarray, dt: float, other: float, thrust: float,
               rho: float) -> np.ndarray:
            out = np.empty(DIM_X)
            propagate(np.ascontiguousarray(x), own_is_aileron, other, thrust, rho, dt, order,
                      kp, out)
            return out

        def hx(x: np.ndarray) -> np.ndarray:
            out = np.empty(DIM_Z)
            measure(np.ascontiguousarray(x), out)
            return out

        points = MerweScaledSigmaPoints(DIM_X, alpha=self.params.alpha,
                                        beta=self.params.beta, kappa=self.params.kappa)
        f = UnscentedKalmanFilter(DIM_X, DIM_Z, self.dt, hx, fx, points)
        f.Q = q.copy()
        f.R = r.copy()
        return f

    # --- life cycle --------------------------------------------------------------------
    def reset(self, index: int, measurement: np.ndarray, surfaces: np.ndarray) -> None:
        """Start aircraft ``index``'s two filters from a sensor sample (13,).

        The rigid-body states start at the measurement with the sensor noise as spread;
        the surfaces start at ``surfaces`` (effective aileron, elevator; rad), e.g. the
        commanded trim, with ``initial_surface_std``.
        """
        meas = np.asarray(measurement, dtype=np.float64)
        x0 = np.empty((2, DIM_X))
        x0[:, :8] = meas[:8]
        x0[0, DELTA], x0[1, DELTA] = surfaces[0], surfaces[1]
        p0 = np.diag(np.r_[self._r_std[:8] ** 2, self.params.initial_surface_std**2])
        rows = [2 * index, 2 * index + 1]
        self._q[rows, DELTA] = self.params.q_surface_min**2
        if self.engine == "filterpy":
            for k, b in enumerate(rows):
                self._filters[b].x = x0[k].copy()
                self._filters[b].P = p0.copy()
                self._filters[b].Q = np.diag(self._q[b])
        self._x[rows] = x0
        self._P[rows] = p0
        self._read_out()

    def step(self, measurement: np.ndarray) -> None:
        """One predict/update of every filter with the sensor samples (N, 13).

        Innovation-adaptive process noise (our extension; the paper uses a fixed Q): a
        surface is steady most of the time and then moves fast (a fault's onset, a
        hard-over at the servo's rate limit). After each update, the squared normalised
        innovation of the filter's key rate sets the surface's random-walk variance for
        the next step between ``q_surface_min``^2 and ``q_surface_max``^2, so the filter
        smooths when the surface is steady and follows it when it moves.
        """
        meas = np.asarray(measurement, dtype=np.float64)
        if meas.shape != (self.num, 13):
            raise ValueError(f"measurement must have shape ({self.num}, 13) (N sensor "
                             f"samples), got {meas.shape}")
        if self._kernel is not None:
            self._kernel(meas, self._order, self._kernel_record, self._consts, self._r,
                         self._store, self._repairs)
        else:
            self._step_filterpy(meas)
            self._read_out()

    def kernel_state(self) -> tuple[Any, ...]:
        """The arguments of :func:`detectors.bank_kernel.bank_serial` after the samples, for
        compiled callers that step the bank among other work (the batched engine only;
        the arrays are the bank's own, updated in place)."""
        if self._kernel is None:
            raise ValueError("kernel_state needs the batched engine")
        return self._order, self._kernel_record, self._consts, self._r, self._store, self._repairs

    def _step_filterpy(self, meas: np.ndarray) -> None:
        # Each filter's other surface: the other filter's latest estimate (paper Fig. 1).
        self._other[0::2] = self._x[1::2, DELTA]
        self._other[1::2] = self._x[0::2, DELTA]
        self._thrust[0::2] = self._thrust[1::2] = meas[:, THRUST]
        rho = np.array([isa(h)[2] for h in meas[:, ALTITUDE]])
        self._rho[0::2] = self._rho[1::2] = rho
        self._z[0::2] = self._z[1::2] = meas[:, :DIM_Z]
        for b, f in enumerate(self._filters):
            f.predict(other=self._other[b], thrust=self._thrust[b], rho=self._rho[b])
            f.update(self._z[b])
            self._x[b] = f.x
            self._P[b] = f.P
            self._y[b] = f.y
            self._s_key[b] = f.S[self._key[b], self._key[b]]
        nis = self._y[self._rows, self._key] ** 2 / self._s_key
        for b, f in enumerate(self._filters):
            self._q[b, DELTA] = surface_variance(float(nis[b]), self._adapt)
            f.Q[DELTA, DELTA] = self._q[b, DELTA]

    def _read_out(self) -> None:
        _surface_readout(self._x, self._P, self._delta_hat, self._delta_std)

    # --- read-outs ---------------------------------------------------------------------
    @property
    def x_hat(self) -> np.ndarray:
        """(N, 8) rigid-body state estimates ``u v w p q r phi theta``.

        Lateral states (v, p, r, phi) come from UKF1, which estimates the aileron that
        drives them; longitudinal states (u, w, q, theta) from UKF2, which estimates the
        elevator. (Each filter treats the other surface as a known input, so its own
        estimate of the states that surface drives is over-confident.)
        """
        out = np.empty((self.num, 8))
        state_estimate(self._x, FROM_UKF1, out)
        return out

    @property
    def delta_hat(self) -> np.ndarray:
        """(N, 2) effective aileron (UKF1) and elevator (UKF2) estimates, rad."""
        return self._delta_hat

    @property
    def delta_std(self) -> np.ndarray:
        """(N, 2) standard deviations of the surface estimates, rad."""
        return self._delta_std

    @property
    def states(self) -> np.ndarray:
        """(2N, 9) every filter's augmented state (filter 2i: UKF1 of aircraft i)."""
        return self._x

    @property
    def covariances(self) -> np.ndarray:
        """(2N, 9, 9) every filter's covariance."""
        return self._P

    @property
    def repairs(self) -> int:
        """Covariance repairs so far (batched engine; filterpy raises instead)."""
        return int(self._repairs.sum())
