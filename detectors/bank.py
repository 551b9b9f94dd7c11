"""The paper's bank of two UKFs (Yang et al. 2013, Sec. III-B and Fig. 1), for N aircraft.

UKF1 estimates the effective aileron as a ninth state and takes UKF2's elevator estimate as
if it were the command; UKF2 estimates the effective elevator and takes UKF1's aileron
estimate. Both estimate the air-relative velocity, rates and attitude from the
measurements ``p q r phi theta`` and the air data (airspeed, angle of attack, sideslip),
with the measured thrust and altitude as inputs (:mod:`detectors.process_model`).

Two engines run the same bank:

* ``"batched"``: all 2N filters (filter ``2i`` is aircraft i's UKF1, ``2i + 1`` its UKF2)
  advanced in one compiled call (:mod:`detectors.bank_kernel`) built from the lane-wise
  UKF kernels of :mod:`detectors.ukf_lanes` (with the covariance repair and sigma weights
  of :mod:`detectors.ukf`) and the compiled process and measurement models;
* ``"filterpy"``: one :class:`filterpy.kalman.UnscentedKalmanFilter` object per filter, the
  reference a user trusts (slow: Python calls per sigma point).

The bank knows nothing of Gymnasium; :mod:`detectors.wrappers` connects it to the env.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np
from numba._dispatcher import compute_fingerprint

from detectors.bank_kernel import (
    PARALLEL_MIN_AIRCRAFT,
    PRE_STEP,
    GroupSteps,
    bank_parallel,
    bank_range,
    compiled_address,
    group_step_addresses,
    group_widths,
    gust_variances,
    input_noise,
    pack_constants,
    store_size,
    store_views,
    surface_variance,
)
from detectors.layout import (
    AIRSPEED,
    ALPHA,
    ALTITUDE,
    BETA,
    INPUT_INCREMENT,
    INPUT_SUSPECT,
    THRUST,
)
from detectors.process_model import (
    DELTA,
    DIM_X,
    DIM_Z,
    SAMPLE_FIRST,
    measure,
    order_key,
    propagate,
)
from detectors.ukf import merwe_weights
from uasfault_env.atmosphere import isa
from uasfault_env.param_checks import store_floats
from uasfault_env.params import AerosondeParams, KernelParams, kernel_record

if TYPE_CHECKING:
    from filterpy.kalman import UnscentedKalmanFilter

ENGINES = ("batched", "filterpy")
#: Process-model discretisations and their order.
INTEGRATORS = {"euler": 1, "heun": 2, "rk4": 4}
_DEG = math.pi / 180.0
#: Rigid-body states taken from UKF1 (v, p, r, phi); the others from UKF2 (see x_hat).
FROM_UKF1 = np.array([False, True, False, True, False, True, True, False])


class BankKernelState(NamedTuple):
    """A batched bank's arguments of :func:`detectors.bank_kernel.bank_range` after the
    samples and inputs and before its ``steps`` (:meth:`UKFBank.kernel_state`; the arrays
    are the bank's own, updated in place). Compiled callers take it as a plain tuple
    (``tuple(state)``: numba types a NamedTuple argument on a slow path, about 10 us a
    call) and unpack it by these names."""

    order: tuple[int, ...]  #: the integrator (:func:`detectors.process_model.order_key`)
    #: the group widths (:func:`detectors.bank_kernel.group_widths`)
    large: tuple[int, ...] | None
    small: tuple[int, ...] | None
    pair: tuple[int, ...] | None
    kp_record: np.ndarray  #: the airframe (:func:`uasfault_env.params.kernel_record`)
    consts: np.ndarray  #: :func:`detectors.bank_kernel.pack_constants`
    R: np.ndarray  #: (1, 8, 8) measurement noise
    store: np.ndarray  #: filters and read-outs (:func:`detectors.bank_kernel.store_views`)
    repairs: np.ndarray  #: (2N,) covariance repairs per filter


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
    #: m/s per step, floor of the air velocity's random walk (u v w), which follows the
    #: gusts (see :meth:`UKFBank.step`) ...
    q_velocity: float = 0.005
    #: ... with this time constant (s) of its estimate of the gusts' power.
    gust_time: float = 5.0
    q_rate: float = 0.0005  #: rad/s per step, p q r
    q_angle: float = 1e-4  #: rad per step, phi theta
    #: rad per step, random walk of the surface states beyond the healthy servo's motion
    #: while the surface follows it ...
    q_surface_min: float = 0.05 * _DEG
    #: ... and while it moves: see :meth:`UKFBank.step` (innovation-adaptive process noise);
    q_surface_max: float = 1.0 * _DEG
    #: rad per step, the floor instead of ``q_surface_min`` while the decision logic
    #: suspects the surface (it may not follow its commands).
    q_surface_suspect: float = 0.3 * _DEG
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
        store_floats(self)
        for f in fields(self):
            if f.name == "integrator":
                continue
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"BankParams.{f.name} must be a finite number, got {value!r}")
            if f.name != "kappa" and value <= 0.0:
                raise ValueError(f"BankParams.{f.name} must be > 0, got {value!r}")
        if not self.q_surface_min <= self.q_surface_max:
            raise ValueError("BankParams.q_surface_min must be <= q_surface_max")
        if not self.q_surface_suspect <= self.q_surface_max:
            raise ValueError("BankParams.q_surface_suspect must be <= q_surface_max")
        if not self.adapt_low < self.adapt_high:
            raise ValueError("BankParams.adapt_low must be < adapt_high")

    def process_noise(self) -> np.ndarray:
        """Q (9, 9) of a filter in still air whose surface is steady."""
        std = np.array([self.q_velocity] * 3 + [self.q_rate] * 3 + [self.q_angle] * 2
                       + [self.q_surface_min])
        return np.diag(std**2)


def measurement_noise(sensor_std: np.ndarray, floor: float) -> np.ndarray:
    """R (8, 8) from the sensors' standard deviations (``SensorParams.std()``: the filters'
    channels are its entries ``SAMPLE_FIRST`` to ``SAMPLE_FIRST + DIM_Z``)."""
    from uasfault_env.sensors import SensorParams

    channels = slice(SAMPLE_FIRST, SAMPLE_FIRST + DIM_Z)
    paper = SensorParams().std()[channels]
    given = np.asarray(sensor_std, dtype=np.float64)
    if (given.ndim != 1 or given.shape[0] < SAMPLE_FIRST + DIM_Z
            or not np.all(np.isfinite(given))):
        raise ValueError(f"sensor_std must be a finite 1-D array of at least "
                         f"{SAMPLE_FIRST + DIM_Z} standard deviations (SensorParams.std()), "
                         f"got shape {given.shape}")
    std = np.maximum(given[channels], floor * paper)
    return np.diag(std**2)


def air_velocity(airspeed: float, alpha: float, beta: float) -> np.ndarray:
    """Body-axis air velocity (3,) (m/s) of an airspeed (m/s), alpha and sideslip (rad)."""
    return airspeed * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                                math.sin(alpha) * math.cos(beta)])


@numba.njit(cache=True)
def _surface_readout(x: np.ndarray, P: np.ndarray, hat: np.ndarray, std: np.ndarray) -> None:
    """Each aircraft's two surface estimates and standard deviations (rad) from its filters
    (one compiled call in place of four NumPy slice assignments)."""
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


class FilterPairs:
    """What the banks share: two UKFs per aircraft (filter ``2i``, UKF1 of aircraft i,
    estimates its effective aileron; ``2i + 1``, UKF2, its elevator), their engine, and
    their read-outs (views of the bank's buffers, valid until the next ``step``; copy them
    to keep them). A bank sets ``_x``, ``_P`` (2N, n), (2N, n, n), ``_delta_hat``,
    ``_delta_std`` (N, 2) and ``_repairs`` (2N,) int64."""

    _x: np.ndarray
    _P: np.ndarray
    _delta_hat: np.ndarray
    _delta_std: np.ndarray
    _repairs: np.ndarray

    def __init__(self, num: int, dt: float, engine: str) -> None:
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if not (isinstance(num, int) and num >= 1):
            raise ValueError(f"num must be an integer >= 1, got {num!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        self.num = num
        self.dt = float(dt)
        self.engine = engine

    # --- read-outs ---------------------------------------------------------------------
    @property
    def x_hat(self) -> np.ndarray:
        """(N, 8) rigid-body state estimates ``u v w p q r phi theta``.

        ``u v w`` is the velocity relative to the air (the ground velocity in still air).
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
        """(2N, n) every filter's state (filter 2i: UKF1 of aircraft i)."""
        return self._x

    @property
    def covariances(self) -> np.ndarray:
        """(2N, n, n) every filter's covariance."""
        return self._P

    @property
    def repairs(self) -> int:
        """Covariance repairs so far (batched engine; filterpy raises instead)."""
        return int(self._repairs.sum())

    @property
    def repair_counts(self) -> np.ndarray:
        """(2N,) int64 each filter's covariance repairs so far (filter 2i: UKF1 of
        aircraft i; updated in place)."""
        return self._repairs



class UKFBank(FilterPairs):
    """Two UKFs per aircraft estimating the effective aileron and elevator.

    Args:
        num: number of aircraft N.
        dt: filter step (s): the simulation step.
        sensor_std: the sensors' standard deviations (13,), ``SensorParams.std()``.
        airframe: the airframe the process model flies (default: the nominal Aerosonde;
            a detector knows its aircraft only as well as its model, not as the episode's
            realised plant).
        params: tuning; :class:`BankParams` defaults when None.
        engine: ``"batched"`` or ``"filterpy"``.

    Read-outs are views of the bank's buffers, valid until the next :meth:`step`; copy
    them to keep them.

    Attributes:
        x_hat: (N, 8) state estimates ``u v w p q r phi theta`` (``u v w`` relative to the
            air; lateral from UKF1, longitudinal from UKF2).
        delta_hat: (N, 2) effective aileron and elevator estimates (rad).
        delta_std: (N, 2) their standard deviations (rad).
    """

    def __init__(self, num: int, dt: float, sensor_std: np.ndarray,
                 airframe: AerosondeParams | None = None, params: BankParams | None = None,
                 engine: str = "batched") -> None:
        FilterPairs.__init__(self, num, dt, engine)
        self.params = params or BankParams()
        self.kernel_params: KernelParams = (airframe or AerosondeParams()).kernel()
        self._kernel_record = kernel_record(self.kernel_params)
        self._order = order_key(INTEGRATORS[self.params.integrator])
        self._widths = group_widths(num)
        self._own_is_aileron = np.tile(np.array([True, False]), num)
        # Each filter's key channel: roll rate p for UKF1, pitch rate q for UKF2.
        self._key = np.tile(np.array([0, 1]), num)
        self._rows = np.arange(2 * num)
        r = measurement_noise(sensor_std, self.params.noise_floor)
        self._r_std = np.sqrt(np.diag(r))
        nb = 2 * num
        wm, wc = merwe_weights(DIM_X, self.params.alpha, self.params.beta, self.params.kappa)
        # (lambda + n), with the same arithmetic as filterpy's sigma_points.
        lambda_ = self.params.alpha**2 * (DIM_X + self.params.kappa) - DIM_X
        scale = float(lambda_ + DIM_X)
        self._adapt = np.array([self.params.q_surface_min**2, self.params.q_surface_max**2,
                                self.params.adapt_low, self.params.adapt_high,
                                self.params.q_surface_suspect**2])
        self._gust = np.array([min(1.0, self.dt / self.params.gust_time),
                               self.params.q_velocity**2])
        self._r = r[np.newaxis].copy()
        self._consts = pack_constants(self.dt, scale, self._adapt, self._gust, wm, wc)
        # Filters and read-outs in one buffer, the compiled step's one argument for them.
        self._store = np.zeros(store_size(num))
        (self._x, self._P, self._q, self._gust_state, self._delta_hat,
         self._delta_std) = store_views(self._store, num)
        self._P[:] = np.eye(DIM_X)
        self._q[:] = np.diag(self.params.process_noise())  # Q's diagonal
        self._pre = np.zeros(DIM_X, dtype=np.bool_)
        self._pre[list(PRE_STEP)] = True
        self._filters: list[UnscentedKalmanFilter] = []
        if engine == "filterpy":
            self._filters = [self._filterpy_filter(r, bool(self._own_is_aileron[b]))
                             for b in range(nb)]
        self._repairs = np.zeros(nb, dtype=np.int64)
        self._no_inputs = np.zeros((num, 4))
        # The batched engine's step: bank_parallel (threads) or bank_range (serial).
        self._parallel = num >= PARALLEL_MIN_AIRCRAFT and numba.get_num_threads() > 1
        # Where bank_range calls group_step, and bank_parallel's chunks bank_range
        # (addresses of this process, found at the first step), per the types of the
        # samples and inputs (by numba's fingerprints of them, as its dispatcher finds its
        # compiled code).
        self._addresses: dict[tuple[bytes, bytes], tuple[GroupSteps, tuple[int, int]]] = {}

    # --- models ------------------------------------------------------------------------
    def _filterpy_filter(self, r: np.ndarray, own_is_aileron: bool) -> UnscentedKalmanFilter:
        # Imported here, not with the module: filterpy's import pulls in scipy.stats.
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

        kp = self.kernel_params
        order = self._order
        def fx(x: np.ndarray, dt: float, increment: float, other: float, thrust: float,
               rho: float) -> np.ndarray:
            out = np.empty(DIM_X)
            propagate(np.ascontiguousarray(x), own_is_aileron, increment, other, thrust, rho,
                      dt, order, kp, out)
            return out

        def hx(x: np.ndarray) -> np.ndarray:
            out = np.empty(DIM_Z)
            measure(np.ascontiguousarray(x), out)
            return out

        points = MerweScaledSigmaPoints(DIM_X, alpha=self.params.alpha,
                                        beta=self.params.beta, kappa=self.params.kappa)
        f = UnscentedKalmanFilter(DIM_X, DIM_Z, self.dt, hx, fx, points)
        f.R = r.copy()
        return f

    # --- life cycle --------------------------------------------------------------------
    def reset(self, index: int, measurement: np.ndarray, surfaces: np.ndarray) -> None:
        """Start aircraft ``index``'s two filters from a sensor sample (13,).

        The air velocity starts at the measured air data's, rates and attitude at their
        measurements, each with its sensor noise as spread; the surfaces start at
        ``surfaces`` (effective aileron, elevator; rad), e.g. the commanded trim, with
        ``initial_surface_std``.
        """
        meas = np.asarray(measurement, dtype=np.float64)
        x0 = np.empty((2, DIM_X))
        x0[:, :3] = air_velocity(meas[AIRSPEED], meas[ALPHA], meas[BETA])
        x0[:, 3:8] = meas[3:8]
        x0[0, DELTA], x0[1, DELTA] = surfaces[0], surfaces[1]
        sa, sb, sc = self._r_std[-3:]  # airspeed, alpha, beta
        va = max(abs(meas[AIRSPEED]), 1.0)
        p0 = np.diag(np.r_[sa**2, (va * sc) ** 2, (va * sb) ** 2, self._r_std[:5] ** 2,
                           self.params.initial_surface_std**2])
        rows = [2 * index, 2 * index + 1]
        self._q[rows] = np.diag(self.params.process_noise())
        self._gust_state[rows] = 0.0
        self._gust_state[rows, 2:] = x0[0, 1:3]  # the measured air velocity's v, w
        if self.engine == "filterpy":
            for k, b in enumerate(rows):
                self._filters[b].x = x0[k].copy()
                self._filters[b].P = p0.copy()
        self._x[rows] = x0
        self._P[rows] = p0
        self._read_out()

    def step(self, measurement: np.ndarray, inputs: np.ndarray | None = None) -> None:
        """One predict/update of every filter with the sensor samples (N, 13).

        ``inputs`` (N, 4), from :meth:`detectors.decision.FaultDecision.healthy`: columns
        0-1, how far the effective aileron and elevator are expected to move over the step
        (rad; the healthy servos' motion under the commands): the filters' surfaces move by
        them, plus their random walk; columns 2-3, whether each surface is suspect (1.0:
        it may not follow its commands, and its random walk's floor is
        ``q_surface_suspect``). None (zeros) is the paper's model: surfaces constant over a
        sample (eq. 56) and trusted.

        Two random walks act at the start of a step, before the sigma points are drawn
        (the simulator moves servos and gusts, then flies the step), and adapt to their
        innovations (our extension; the paper uses a fixed Q):

        * the surface: steady beyond its healthy motion most of the time, then moving fast
          (a fault's onset, a hard-over at the servo's rate limit). The squared normalised
          innovation of the filter's key rate (p for UKF1, q for UKF2) sets its variance
          for the next step between ``q_surface_min``^2 and ``q_surface_max``^2;
        * the air velocity, by the gusts' change over a sample: the mean square, over
          ``gust_time``, of the measured air velocity's change over a step beyond the
          filter's predicted change, less the air data's noise
          (:func:`detectors.bank_kernel.gust_variances`), floored at ``q_velocity``^2.
          In still air it stays at the floor; in turbulence it follows the gusts'
          intensity, which the filter is not told.
        """
        meas = np.asarray(measurement, dtype=np.float64)
        if meas.shape != (self.num, 13):
            raise ValueError(f"measurement must have shape ({self.num}, 13) (N sensor "
                             f"samples), got {meas.shape}")
        if inputs is None:
            inc = self._no_inputs
        else:
            inc = np.asarray(inputs, dtype=np.float64)
            if inc.shape != (self.num, 4):
                raise ValueError(f"inputs must have shape ({self.num}, 4) (aileron and "
                                 f"elevator increments and suspect flags per aircraft), got "
                                 f"{inc.shape}")
        if self.engine == "batched":
            args = (0, self.num, meas, inc, self._order, *self._widths, self._kernel_record,
                    self._consts, self._r, self._store, self._repairs)
            steps, range_at = self._kernel_addresses(args)
            if self._parallel:
                bank_parallel(*args, steps, *range_at)
            else:
                bank_range(*args, steps)
        else:
            self._step_filterpy(meas, inc)
            self._read_out()

    def kernel_state(self) -> BankKernelState:
        """The arguments of :func:`detectors.bank_kernel.bank_range` after the samples and
        inputs and before its ``steps``, for compiled callers that step the bank among
        other work (the batched engine only). :func:`~detectors.bank_kernel.group_step`
        takes the same with one group's width in place of the three widths."""
        if self.engine != "batched":
            raise ValueError("kernel_state needs the batched engine")
        large, small, pair = self._widths
        return BankKernelState(order=self._order, large=large, small=small, pair=pair,
                               kp_record=self._kernel_record, consts=self._consts, R=self._r,
                               store=self._store, repairs=self._repairs)

    def _kernel_addresses(self, args: tuple[Any, ...]) -> tuple[GroupSteps, tuple[int, int]]:
        """For :func:`~detectors.bank_kernel.bank_range`'s arguments ``args`` (over all
        aircraft; of the step's samples and inputs): its ``steps``, and where it is compiled
        for them and the number that names their types (for
        :func:`~detectors.bank_kernel.bank_parallel`'s chunks; (0, 0) for a serial bank).
        Found once per process and types of the samples and inputs (the other arguments
        are the bank's own)."""
        kinds = (compute_fingerprint(args[2]), compute_fingerprint(args[3]))
        found = self._addresses.get(kinds)
        if found is None:
            steps = group_step_addresses(*args[2:])
            range_at = (compiled_address(bank_range, (*args, steps))
                        if self._parallel else (0, 0))
            found = self._addresses[kinds] = (steps, range_at)
        return found

    def __getstate__(self) -> dict[str, Any]:
        # The kernels' addresses are this process's: a copy finds its own.
        return {**self.__dict__, "_addresses": {}}

    def _step_filterpy(self, meas: np.ndarray, inc: np.ndarray) -> None:
        rho = [isa(h)[2] for h in meas[:, ALTITUDE]]
        z = meas[:, SAMPLE_FIRST:SAMPLE_FIRST + DIM_Z]
        # Each filter's other surface: the other filter's latest estimate (paper Fig. 1),
        # moved by its healthy increment.
        other = [self._x[b ^ 1, DELTA] + inc[b // 2, INPUT_INCREMENT + 1 - b % 2]
                 for b in range(2 * self.num)]
        noise = np.where(self._pre, 0.0, self._q)
        for b in range(2 * self.num):
            x = self._x[b]
            input_noise(b % 2 == 0, self._P[b ^ 1, DELTA, DELTA] + self._q[b ^ 1, DELTA], x[0],
                        x[1], x[2], rho[b // 2], self.dt, self.kernel_params, noise[b])
        for b, f in enumerate(self._filters):
            i = b // 2
            q = self._q[b]
            f.P = f.P + np.diag(np.where(self._pre, q, 0.0))
            f.Q = np.diag(noise[b])
            f.predict(increment=inc[i, INPUT_INCREMENT + b % 2], other=other[b],
                      thrust=meas[i, THRUST],
                      rho=rho[i])
            f.update(z[i])
            key = self._key[b]
            q[DELTA] = surface_variance(float(f.y[key] ** 2 / f.S[key, key]), self._adapt,
                                        inc[i, INPUT_SUSPECT + b % 2] != 0.0)
            gust_variances(z[i][:, np.newaxis].copy(), f.x_prior[:, np.newaxis].copy(),
                           self._x[b], 0, self._r[0], q, self._gust_state[b], self._gust[0],
                           self._gust[1])
            self._x[b] = f.x
            self._P[b] = f.P

    def _read_out(self) -> None:
        _surface_readout(self._x, self._P, self._delta_hat, self._delta_std)

    def angle_of_attack(self, samples: np.ndarray) -> np.ndarray:
        """(N,) the angle of attack the decision's calibration regresses on (rad): the
        vane's, in the sensor samples (N, 13)."""
        out: np.ndarray = samples[:, ALPHA]
        return out
