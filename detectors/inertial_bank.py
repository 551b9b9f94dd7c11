"""The bank on a small UAS's sensors: two UKFs per aircraft on the specific force, the pitot
through its lag, the gyros' and accelerometers' biases, every channel when it arrives.

The paper's bank (:mod:`detectors.bank`) takes the air data from vanes and a thrust gauge.
:class:`InertialBank` is the same pair of cross-coupled filters (UKF1 estimates the
effective aileron, UKF2 the effective elevator, each taking the other's estimate as an
input: the paper's Fig. 1) for a suite that measures what a small UAS does
(:mod:`uasfault_env.sensors`). Each filter's state (:attr:`InertialBank.state_names`)::

    u v w  p q r  phi theta  delta  bias_1 bias_2 bias_3  [airspeed, alpha, beta readings]

``u v w`` the body velocity relative to the air, ``delta`` the filter's surface, then the
biases of three sensors (:data:`BIASED`: UKF1 those of ``p``, ``r`` and ``accel_y``, UKF2
those of ``q``, ``accel_x`` and ``accel_z``; each takes the other's estimates of the
others as known, as it takes its surface), held but for a random walk of their data
sheet's spread; then, per channel of :data:`LAGGABLE` that the suite delivers through a
first-order lag (the pitot's, the vanes'), what the sensor reads: the channel through its
data sheet's lag, exactly discretised as the sensor is, ``y += (1 - exp(-dt / lag)) (x -
y)``. The process model is the paper bank's (:func:`detectors.process_model.
propagate` on the nominal airframe: Heun's method by default), with the thrust from the
motor's RPM through the detector's nominal propeller model (or the thrust channel, where a
suite has one) and the air density at the barometer's altitude.

Measurements, each when its sample arrives (a channel that delivered nothing this step,
NaN in ``info["measurement_substeps"]``, or a non-finite sample, is left out):

* gyros ``p q r``: the rates plus their biases; the autopilot's attitude ``phi theta``;
* the pitot: the ``pitot`` state;
* the accelerometers: the specific force plus their biases: the aerodynamic force
  (nominal aerodynamics at the state's air velocity, rates and surfaces; the alpha-dot
  terms left out) plus the thrust along body x, over the mass. It carries the gust's
  angle of attack and sideslip that vanes would have measured;
* vanes ``alpha beta``, where a suite carries them: the air data of ``u v w``.

The sensor model is the data sheet's (the suite's white noise, the attitude's slow error
as its noise, the biases' turn-on spread and random walk), never the episode's realised
biases or delays. The filters take no GNSS (the ground velocity differs from the air
velocity by the unknown wind) and leave the pitot's bias to the decision's calibration
(with the accelerometers alone it is not observable in still air).

Two random walks adapt to their innovations, as the paper bank's do: the surface's (its
key rate's normalised innovation: ``p`` for UKF1, ``q`` for UKF2;
:func:`detectors.bank_kernel.surface_variance`), and the air velocity's, the gusts' change
over a step: the running mean square, over ``gust_time``, of the specific force's
innovation less the accelerometers' noise, turned into the air velocity's (the normal
force's through the lift slope for ``w``, the side force's through the side-force slope
for ``v``), pooled over the axes and floored at ``q_velocity``^2.

Engines: ``"batched"`` (one compiled call per sample for every aircraft) and
``"filterpy"`` (one :class:`filterpy.kalman.UnscentedKalmanFilter` per filter, with the same
process and measurement functions: the reference).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import get_num_threads, njit, prange

from detectors.bank import INTEGRATORS, BankParams, FilterPairs
from detectors.bank_kernel import input_noise, surface_variance
from detectors.layout import INPUT_INCREMENT, INPUT_SUSPECT
from detectors.process_model import order_key, propagate
from detectors.ukf import (
    REPAIR_ABS_FLOOR,
    REPAIR_REL_FLOOR,
    _factor_or_repair,
    _symmetrise,
    _ut_one,
    _write_sigmas,
    merwe_weights,
    posterior,
)
from uasfault_env._numba_cache import compile_in_child
from uasfault_env.aerodynamics import aero_forces, air_data
from uasfault_env.atmosphere import isa
from uasfault_env.params import AerosondeParams, KernelParams, kernel_record
from uasfault_env.propulsion import propeller
from uasfault_env.sensors import SensorSuite, suite_name

if TYPE_CHECKING:
    from filterpy.kalman import UnscentedKalmanFilter

#: The states of every filter; then one per lagged channel (:data:`LAGGABLE`) of the suite,
#: what that sensor reads (:attr:`InertialBank.state_names`).
BASE_STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "delta", "bias_1", "bias_2",
               "bias_3")
DELTA, BIAS = BASE_STATES.index("delta"), BASE_STATES.index("bias_1")
FIRST_LAG = len(BASE_STATES)
#: The channels a filter can take, in the order of its measurement vector.
CHANNELS = ("p", "q", "r", "phi", "theta", "airspeed", "accel_x", "accel_y", "accel_z",
            "alpha", "beta")
N_Z = len(CHANNELS)
(Z_P, Z_Q, Z_R, Z_PHI, Z_THETA, Z_AIRSPEED, Z_AX, Z_AY, Z_AZ, Z_ALPHA, Z_BETA) = range(N_Z)
#: The channels whose biases each filter estimates, in the order of its bias states: UKF1
#: the lateral ones, UKF2 the longitudinal ones; each takes the other's estimates of the
#: others as known, as it takes the other's surface.
BIASED = (("p", "r", "accel_y"), ("q", "accel_x", "accel_z"))
#: Per filter and channel of :data:`CHANNELS`, the state of the filter that holds the
#: channel's bias (-1: not this filter's).
OWN_BIAS = np.array([[BIAS + b.index(c) if c in b else -1 for c in CHANNELS]
                     for b in BIASED], dtype=np.int64)
#: Channels that may come through a first-order lag (the filters model it by a state).
LAGGABLE = ("airspeed", "alpha", "beta")
#: Other channels read: the barometer (air density) and the thrust or the motor's RPM.
INPUTS = ("altitude", "thrust", "rpm")
I_ALTITUDE, I_THRUST, I_RPM = range(len(INPUTS))
#: What a suite must carry beyond what every suite does (gyros, attitude, airspeed,
#: barometer: :data:`uasfault_env.sensors.REQUIRED_GROUPS`), as alternatives.
NEEDS = {"the aerodynamic force or angles (accelerometers or vanes)":
         (("accel_x", "accel_y", "accel_z"), ("alpha", "beta")),
         "the thrust or the motor's RPM": (("thrust",), ("rpm",))}
#: States whose random walk acts at the start of a step (the gusts and servos move, then
#: the aircraft flies the step), before the sigma points are drawn.
PRE_STEP = (0, 1, 2, DELTA)
_RPM_TO_RAD_S = 2.0 * math.pi / 60.0
#: Without vanes, the filters start from the angle of attack that the accelerometers
#: imply (:meth:`InertialBank.aligned_alpha`: Newton's method from a cruise's angle, rad,
#: over a few iterations, kept within a limit, rad) and from none of sideslip, each with
#: a spread (rad) that covers the model's error.
_ALPHA0, _ALPHA0_STD = 0.05, 0.02
_ALIGN_ITERATIONS, _ALIGN_LIMIT = 6, 0.3
#: Per filter, the running powers of the gusts' change in v and w (m^2/s^2 per step),
#: and the samples of each since the reset (each a plain mean of its samples until there
#: are ``gust_time`` of them: the filters start without knowing the turbulence's power).
GUST_WIDTH = 4
#: Typical noise of a channel (its unit), of which ``BankParams.noise_floor`` is the floor.
_TYPICAL_NOISE = {"airspeed": 0.3, "accel_x": 0.15, "accel_y": 0.15, "accel_z": 0.15,
                  **{c: math.radians(0.1) for c in ("p", "q", "r", "phi", "theta", "alpha",
                                                    "beta")}}


def unsupported(suite: SensorSuite) -> list[str]:
    """Why the bank cannot fly ``suite`` (empty: it can): what it lacks, and the channels
    it reads that come late or, but for the pitot, through a lag (not modelled yet)."""
    carried = set(suite.channels)
    why = [f"it lacks {what}" for what, options in NEEDS.items()
           if not any(set(o) <= carried for o in options)]
    read = [c for c in CHANNELS + INPUTS if c in carried]
    delay, lag = suite.channel_values("delay"), suite.channel_values("lag")
    late = [c for c in read if delay[suite.channels.index(c)] > 0.0]
    lagged = [c for c in read if c not in LAGGABLE and lag[suite.channels.index(c)] > 0.0]
    if late:
        why.append(f"the channels {late} come late (the bank takes them as they arrive)")
    if lagged:
        why.append(f"the channels {lagged} come through a lag (the bank models those of "
                   f"{list(LAGGABLE)} only)")
    return why


@njit(cache=True)
def specific_force(x: np.ndarray, ail: float, ele: float, thrust: float, rho: float,
                   kp: KernelParams) -> tuple[float, float, float]:
    """The specific force (m/s^2, body axes) at state ``x`` (:data:`BASE_STATES`) with the
    effective surfaces (rad) and the thrust (N) along body x: the aerodynamic and thrust
    force over the mass (the alpha-dot terms left out)."""
    f = aero_forces(x[0], x[1], x[2], x[3], x[4], x[5], 0.0, ail, ele, rho, kp)
    inv_m = 1.0 / kp.mass
    return (f[0] + thrust) * inv_m, f[1] * inv_m, f[2] * inv_m


@njit(cache=True)
def step_state(x: np.ndarray, own_is_aileron: bool, increment: float, other: float,
               thrust: float, rho: float, dt: float, lag_state: np.ndarray,
               lag_gain: np.ndarray, order: tuple[int, ...], kp: KernelParams,
               out: np.ndarray) -> None:
    """One step of a filter's state ``x`` (:attr:`InertialBank.state_names`) into
    ``out``: the rigid body and the surface as the paper bank's
    (:func:`detectors.process_model.propagate`), the biases held, each lagged channel's
    reading (its state ``lag_state[c]``, -1: none) towards the channel's new value by
    its lag's gain per step ``lag_gain[c]`` (exactly discretised, as the sensor is)."""
    propagate(x, own_is_aileron, increment, other, thrust, rho, dt, order, kp, out)
    for j in range(BIAS, FIRST_LAG):
        out[j] = x[j]
    if x.shape[0] > FIRST_LAG:
        va, alpha, beta = air_data(out[0], out[1], out[2])
        for c, value in ((Z_AIRSPEED, va), (Z_ALPHA, alpha), (Z_BETA, beta)):
            s = lag_state[c]
            if s >= 0:
                out[s] = x[s] + lag_gain[c] * (value - x[s])


@njit(cache=True)
def measure(x: np.ndarray, own_is_aileron: bool, other: float, known: np.ndarray,
            thrust: float, rho: float, lag_state: np.ndarray, picked: np.ndarray, k: int,
            kp: KernelParams, out: np.ndarray) -> None:
    """The first ``k`` channels of ``picked`` (indices of :data:`CHANNELS`) predicted at a
    filter's state ``x`` (its own surface ``x[DELTA]``, the other surface ``other``; rad),
    into ``out``: a lagged channel's reading from its state (``lag_state``, as
    :func:`step_state`), the biases of the filter's own channels (:data:`OWN_BIAS`) from
    ``x``, of the others from ``known`` (N_Z,: the other filter's estimates, 0 where
    none)."""
    own = x[DELTA]
    ail, ele = (own, other) if own_is_aileron else (other, own)
    force = (0.0, 0.0, 0.0)
    angles = (0.0, 0.0, 0.0)
    for j in range(k):
        if Z_AX <= picked[j] <= Z_AZ:
            force = specific_force(x, ail, ele, thrust, rho, kp)
            break
    for j in range(k):
        if picked[j] == Z_AIRSPEED or picked[j] >= Z_ALPHA:
            angles = air_data(x[0], x[1], x[2])
            break
    own_bias = OWN_BIAS[0 if own_is_aileron else 1]
    for j in range(k):
        c = picked[j]
        if lag_state[c] >= 0:
            out[j] = x[lag_state[c]]
        elif c <= Z_THETA:
            out[j] = x[3 + c]
        elif c == Z_AIRSPEED:
            out[j] = angles[0]
        elif c <= Z_AZ:
            out[j] = force[c - Z_AX]
        else:
            out[j] = angles[1 + c - Z_ALPHA]
        out[j] += x[own_bias[c]] if own_bias[c] >= 0 else known[c]


@njit(cache=True)
def filter_inputs(raw: np.ndarray, inputs: np.ndarray, columns: np.ndarray,
                  sources: np.ndarray, held: np.ndarray, x: np.ndarray, P: np.ndarray,
                  q: np.ndarray, picked: np.ndarray, z: np.ndarray, known: np.ndarray,
                  kp: KernelParams) -> tuple[int, float, float, float, float, float, float]:
    """Aircraft ``i``'s inputs of a sample (its rows ``raw`` (C,), ``inputs`` (4,),
    ``held`` (C,), its filters' ``x``, ``P``, ``q`` (2, ...)): the latest samples into
    ``held``, the channels that arrived (finite) into ``picked`` and their samples into
    ``z``, each filter's known biases (the other's estimates: :func:`measure`) into
    ``known`` (2, N_Z). Returns their number, the air density (kg/m^3), the thrust (N),
    each filter's other surface over the step (the other's estimate plus its healthy
    increment; rad) and its variance (rad^2): (k, rho, thrust, other of UKF1, other of
    UKF2, variance of UKF1's other, variance of UKF2's other).
    """
    for c in range(raw.shape[0]):
        if math.isfinite(raw[c]):
            held[c] = raw[c]
    for f in range(2):
        for c in range(N_Z):
            s = OWN_BIAS[1 - f, c]
            known[f, c] = x[1 - f, s] if s >= 0 else 0.0
    rho = isa(held[sources[I_ALTITUDE]])[2]
    k = 0
    for c in range(N_Z):
        col = columns[c]
        if col >= 0 and math.isfinite(raw[col]):
            picked[k] = c
            z[k] = raw[col]
            k += 1
    if sources[I_THRUST] >= 0:
        thrust = held[sources[I_THRUST]]
    else:  # UKF2's air velocity: the elevator's filter holds the longitudinal states
        xe = x[1]
        va = math.sqrt(xe[0] * xe[0] + xe[1] * xe[1] + xe[2] * xe[2])
        thrust = propeller(va, held[sources[I_RPM]] * _RPM_TO_RAD_S, rho, kp)[0]
    other_ail = x[0, DELTA] + inputs[INPUT_INCREMENT]  # UKF2's input
    other_ele = x[1, DELTA] + inputs[INPUT_INCREMENT + 1]  # UKF1's
    return (k, rho, thrust, other_ele, other_ail, P[1, DELTA, DELTA] + q[1, DELTA],
            P[0, DELTA, DELTA] + q[0, DELTA])


@njit(cache=True)
def adapt(qb: np.ndarray, gb: np.ndarray, own_is_aileron: bool, suspect: bool,
          picked: np.ndarray, k: int, innovation: np.ndarray, s_diag: np.ndarray,
          noise: np.ndarray, va: float, rho: float, consts: np.ndarray,
          kp: KernelParams) -> None:
    """After a filter's update: its surface's random walk from its key rate's normalised
    innovation, and the air velocity's from the specific force's innovations (module
    docstring). ``qb`` (n,) and ``gb`` (GUST_WIDTH,) updated in place; ``innovation``
    and ``s_diag`` (k,) the arrived channels' innovations and their variances."""
    key = Z_P if own_is_aileron else Z_Q
    gain, floor = consts[_GAIN], consts[_FLOOR]
    qbar_s = 0.5 * rho * va * va * kp.S
    per_ms = qbar_s / (kp.mass * max(va, 1.0))  # force per mass per m/s of the air velocity
    for c in range(k):
        inn = innovation[c]
        if picked[c] == key:
            qb[DELTA] = surface_variance(inn * inn / s_diag[c], consts[_ADAPT:_ADAPT + 5],
                                         suspect)
        elif picked[c] == Z_AZ and per_ms > 0.0:
            slope = per_ms * (kp.cl_alpha + kp.cd_min)
            gb[3] += 1.0
            gb[1] += max(gain, 1.0 / gb[3]) * (
                (inn * inn - noise[Z_AZ] ** 2) / (slope * slope) - gb[1])
        elif picked[c] == Z_AY and per_ms > 0.0:
            slope = per_ms * abs(kp.cy_beta)
            gb[2] += 1.0
            gb[0] += max(gain, 1.0 / gb[2]) * (
                (inn * inn - noise[Z_AY] ** 2) / (slope * slope) - gb[0])
    pooled = max(0.5 * (gb[0] + gb[1]), floor)
    qb[0] = qb[1] = qb[2] = pooled


#: Columns of :meth:`InertialBank.constants`: the step (s), the sigma points' scale
#: (lambda + n), the gust estimate's gain per step, the air velocity's floor variance
#: (m^2/s^2), then the five numbers of ``surface_variance``.
_DT, _SCALE, _GAIN, _FLOOR, _ADAPT = range(5)


@njit(cache=True)
def _step_range(lo: int, hi: int, raw: np.ndarray, inputs: np.ndarray, columns: np.ndarray,
                  sources: np.ndarray, held: np.ndarray, noise: np.ndarray,
                  lag_state: np.ndarray, lag_gain: np.ndarray, consts: np.ndarray,
                  Wm: np.ndarray, Wc: np.ndarray, order: tuple[int, ...],
                  kp_record: np.ndarray, x: np.ndarray, P: np.ndarray, q: np.ndarray,
                  gust: np.ndarray, hat: np.ndarray, std: np.ndarray,
                  repairs: np.ndarray) -> None:
    """One sample of the two filters of aircraft ``lo..hi-1`` (module docstring).

    Args:
        raw: (N, C) the suite's samples of this sub-step (NaN: none arrived).
        inputs: (N, 4) the surfaces' healthy increments and suspect flags
            (:data:`detectors.layout.SURFACE_INPUTS`).
        columns: (N_Z,) the suite's column of each of :data:`CHANNELS` (-1: not carried).
        sources: (3,) the suite's columns of :data:`INPUTS` (-1: not carried).
        held: (N, C) each channel's latest sample, updated in place.
        noise: (N_Z,) the channels' noise (1 sigma). lag_state, lag_gain: (N_Z,) the
            lagged channels' states and gains (:func:`step_state`).
            consts: :meth:`InertialBank.constants`.
        Wm, Wc: sigma weights. order: the integrator. kp_record: the nominal airframe.
        x, P, q: (2N, n), (2N, n, n), (2N, n) the filters' states, covariances and
            process-noise variances (q's walks in :data:`PRE_STEP` act before the draw).
        gust: (2N, GUST_WIDTH) the gust estimates. hat, std: (N, 2) read-outs. repairs:
            (2N,) covariance repairs.
    """
    kp = kp_record[0]
    dt, scale = consts[_DT], consts[_SCALE]
    n = x.shape[1]
    ns = 2 * n + 1
    sig = np.empty((ns, n))
    sig_f = np.empty((ns, n))
    sig_h = np.empty((ns, N_Z))
    d = np.empty((n, ns))
    dz = np.empty((N_Z, ns))
    L = np.zeros((n, n))
    Lz = np.zeros((N_Z, N_Z))
    x_pr = np.empty(n)
    P_pr = np.empty((n, n))
    zp = np.empty(N_Z)
    S = np.empty((N_Z, N_Z))
    R = np.zeros((N_Z, N_Z))
    pxz = np.empty((N_Z, n))
    W = np.empty((N_Z, n))
    u = np.empty(N_Z)
    innovation = np.empty(N_Z)
    s_diag = np.empty(N_Z)
    qnoise = np.zeros((n, n))
    diag = np.empty(n)
    dd = np.empty(n)
    picked = np.empty(N_Z, dtype=np.int64)
    z = np.empty(N_Z)
    known = np.empty((2, N_Z))
    for i in range(lo, hi):
        pair = slice(2 * i, 2 * i + 2)
        k, rho, thrust, other0, other1, var0, var1 = filter_inputs(
            raw[i], inputs[i], columns, sources, held[i], x[pair], P[pair], q[pair],
            picked, z, known, kp)
        for f in range(2):
            b = 2 * i + f
            xb, Pb, qb = x[b], P[b], q[b]
            own_is_aileron = f == 0
            other, other_var = (other0, var0) if own_is_aileron else (other1, var1)
            increment = inputs[i, INPUT_INCREMENT + f]
            va0 = math.sqrt(xb[0] * xb[0] + xb[1] * xb[1] + xb[2] * xb[2])
            for j in PRE_STEP:
                Pb[j, j] += qb[j]
            _symmetrise(Pb)
            repairs[b] += _factor_or_repair(Pb, scale, L, REPAIR_REL_FLOOR, REPAIR_ABS_FLOOR)
            _write_sigmas(xb, L, sig)
            for s in range(ns):
                step_state(sig[s], own_is_aileron, increment, other, thrust, rho, dt,
                           lag_state, lag_gain, order, kp, sig_f[s])
            for j in range(n):
                diag[j] = qb[j]
            for j in PRE_STEP:
                diag[j] = 0.0
            input_noise(own_is_aileron, other_var, xb[0], xb[1], xb[2], rho, dt, kp, diag)
            for j in range(n):
                qnoise[j, j] = diag[j]
            _ut_one(sig_f, Wm, Wc, qnoise, True, d, x_pr, P_pr)
            repairs[b] += _factor_or_repair(P_pr, scale, L, REPAIR_REL_FLOOR,
                                            REPAIR_ABS_FLOOR)
            _write_sigmas(x_pr, L, sig)  # redrawn from the prior (filterpy 2.0 does)
            for s in range(ns):
                measure(sig[s], own_is_aileron, other, known[f], thrust, rho, lag_state,
                        picked, k, kp, sig_h[s])
            for a in range(k):
                R[a, a] = noise[picked[a]] ** 2
            _ut_one(sig_h[:, :k], Wm, Wc, R[:k, :k], True, dz[:k], zp[:k], S[:k, :k])
            # The points are x_pr +- L[:, j] (Merwe's weights: Wc equal but for the mean):
            # the cross-covariance pairs the channels' differences across each pair with
            # L's lower triangle.
            w = Wc[1]
            for c in range(k):
                innovation[c] = z[c] - zp[c]
                s_diag[c] = S[c, c]
                for j in range(n):
                    dd[j] = w * (dz[c, j + 1] - dz[c, n + j + 1])
                for a in range(n):
                    t = 0.0
                    for j in range(a + 1):
                        t += dd[j] * L[a, j]
                    pxz[c, a] = t
            repairs[b] += _factor_or_repair(S[:k, :k], 1.0, Lz[:k, :k], REPAIR_REL_FLOOR,
                                            REPAIR_ABS_FLOOR)
            posterior(x_pr, P_pr, pxz[:k], innovation[:k], Lz[:k, :k], W[:k], u[:k], xb, Pb)
            adapt(qb, gust[b], own_is_aileron, inputs[i, INPUT_SUSPECT + f] != 0.0, picked,
                  k, innovation, s_diag, noise, va0, rho, consts, kp)
        for f in range(2):
            hat[i, f] = x[2 * i + f, DELTA]
            std[i, f] = math.sqrt(max(P[2 * i + f, DELTA, DELTA], 0.0))


#: Aircraft per work item of :func:`inertial_step_parallel`, and from how many aircraft on
#: (two work items) the bank runs in parallel threads.
_CHUNK = 32
PARALLEL_MIN_AIRCRAFT = _CHUNK + 1


@njit(cache=True)
def inertial_step(raw: np.ndarray, inputs: np.ndarray, columns: np.ndarray,
                  sources: np.ndarray, held: np.ndarray, noise: np.ndarray,
                  lag_state: np.ndarray, lag_gain: np.ndarray, consts: np.ndarray,
                  Wm: np.ndarray, Wc: np.ndarray, order: tuple[int, ...],
                  kp_record: np.ndarray, x: np.ndarray, P: np.ndarray, q: np.ndarray,
                  gust: np.ndarray, hat: np.ndarray, std: np.ndarray,
                  repairs: np.ndarray) -> None:
    """One sample of every aircraft's two filters (:func:`_step_range`'s arguments)."""
    _step_range(0, raw.shape[0], raw, inputs, columns, sources, held, noise, lag_state,
                lag_gain, consts, Wm, Wc, order, kp_record, x, P, q, gust, hat, std, repairs)


@njit(cache=True, parallel=True)
def inertial_step_parallel(raw: np.ndarray, inputs: np.ndarray, columns: np.ndarray,
                           sources: np.ndarray, held: np.ndarray, noise: np.ndarray,
                           lag_state: np.ndarray, lag_gain: np.ndarray, consts: np.ndarray,
                           Wm: np.ndarray, Wc: np.ndarray, order: tuple[int, ...],
                           kp_record: np.ndarray, x: np.ndarray, P: np.ndarray,
                           q: np.ndarray, gust: np.ndarray, hat: np.ndarray,
                           std: np.ndarray, repairs: np.ndarray) -> None:
    """:func:`inertial_step` with chunks of :data:`_CHUNK` aircraft in parallel threads
    (the same results: each aircraft's filters are their own)."""
    num = raw.shape[0]
    for c in prange((num + _CHUNK - 1) // _CHUNK):
        _step_range(c * _CHUNK, min(num, (c + 1) * _CHUNK), raw, inputs, columns, sources,
                    held, noise, lag_state, lag_gain, consts, Wm, Wc, order, kp_record, x, P,
                    q, gust, hat, std, repairs)


class InertialBank(FilterPairs):
    """Two UKFs per aircraft on a small UAS's sensors (module docstring).

    Args:
        num: aircraft N. dt: the filter step, the simulation step (s).
        suite: the sensor suite flown (its data sheet: channels, noise, biases, the pitot's
            lag); ``ValueError`` naming what it lacks (:func:`unsupported`).
        airframe: the detector's airframe model (default the nominal Aerosonde).
        params: tuning (:class:`detectors.bank.BankParams`: the integrator, the sigma
            spread, the random walks and their adaptation).
        engine: ``"batched"`` (compiled) or ``"filterpy"`` (reference).

    Read-outs as :class:`detectors.bank.UKFBank`'s (:class:`detectors.bank.FilterPairs`;
    ``x_hat``'s rates are without the gyros' biases), and :meth:`angle_of_attack`.
    """

    def __init__(self, num: int, dt: float, suite: SensorSuite,
                 airframe: AerosondeParams | None = None,
                 params: BankParams | None = None, engine: str = "batched") -> None:
        why = unsupported(suite)
        if why:
            raise ValueError(f"the detector cannot use the sensor suite "
                             f"{suite_name(suite)!r}: {'; '.join(why)}")
        FilterPairs.__init__(self, num, dt, engine)
        self.params = p = params or BankParams()
        self.suite = suite
        self.kernel_params: KernelParams = (airframe or AerosondeParams()).kernel()
        self._kp_record = kernel_record(self.kernel_params)
        self._order = order_key(INTEGRATORS[p.integrator])
        channels = suite.channels
        self.columns = np.array([channels.index(c) if c in channels else -1
                                 for c in CHANNELS], dtype=np.int64)
        self.sources = np.array([channels.index(c) if c in channels else -1
                                 for c in INPUTS], dtype=np.int64)
        self.noise = self.channel_noise()
        lag = suite.channel_values("lag")
        lagged = [c for c in LAGGABLE if c in channels and lag[channels.index(c)] > 0.0]
        #: Each filter's states: :data:`BASE_STATES`, then the lagged channels' readings.
        self.state_names = BASE_STATES + tuple(f"{c}_reading" for c in lagged)
        self.n_x = n = len(self.state_names)
        self.lag_state = np.array([FIRST_LAG + lagged.index(c) if c in lagged else -1
                                   for c in CHANNELS], dtype=np.int64)
        self.lag_gain = np.array([-math.expm1(-self.dt / lag[channels.index(c)])
                                  if c in lagged else 0.0 for c in CHANNELS])
        self._wm, self._wc = merwe_weights(n, p.alpha, p.beta, p.kappa)
        self._consts = self.constants()
        nb = 2 * num
        self._x = np.zeros((nb, n))
        self._P = np.tile(np.eye(n), (nb, 1, 1))
        self._q = np.tile(self.process_noise(), (num, 1))
        self._gust = np.zeros((nb, GUST_WIDTH))
        self._held = np.zeros((num, len(channels)))
        self._delta_hat = np.zeros((num, 2))
        self._delta_std = np.zeros((num, 2))
        self._repairs = np.zeros(nb, dtype=np.int64)
        self._filters = ([self._filterpy_filter(f == 0) for _ in range(num) for f in range(2)]
                         if engine == "filterpy" else [])
        # From an empty cache, the step kernel (the largest) compiles in a child process
        # while the caller's other kernels compile (uasfault_env._numba_cache); the first
        # step waits for it.
        self._child = (compile_in_child([(self._kernel(), self._kernel_args(
            np.zeros((num, len(channels))), np.zeros((num, 4))))])
            if engine == "batched" else None)

    def _kernel(self) -> Any:
        """The compiled step: threaded from :data:`PARALLEL_MIN_AIRCRAFT` aircraft on."""
        return (inertial_step_parallel if self.num >= PARALLEL_MIN_AIRCRAFT
                and get_num_threads() > 1 else inertial_step)

    def _kernel_args(self, raw: np.ndarray, inputs: np.ndarray) -> tuple[Any, ...]:
        """The compiled step's arguments for the samples ``raw`` (N, C) and the surfaces'
        inputs (N, 4)."""
        return (np.ascontiguousarray(raw, dtype=np.float64),
                np.ascontiguousarray(inputs, dtype=np.float64), self.columns, self.sources,
                self._held, self.noise, self.lag_state, self.lag_gain, self._consts,
                self._wm, self._wc, self._order, self._kp_record, self._x, self._P, self._q,
                self._gust, self._delta_hat, self._delta_std, self._repairs)

    def constants(self) -> np.ndarray:
        """The kernel's constants (:data:`_DT` ..): the step, the sigma scale, the gust
        estimate's gain, the air velocity's floor, the surface walk's adaptation."""
        p, n = self.params, self.n_x
        lambda_ = p.alpha**2 * (n + p.kappa) - n
        return np.array([self.dt, float(lambda_ + n),
                         min(1.0, self.dt / p.gust_time), p.q_velocity**2,
                         p.q_surface_min**2, p.q_surface_max**2, p.adapt_low, p.adapt_high,
                         p.q_surface_suspect**2])

    def channel_noise(self) -> np.ndarray:
        """(N_Z,) each channel's noise by the data sheet: its white noise, else its slow
        error's spread (the attitude estimate's), floored at ``noise_floor`` times a
        typical level (so that a noise-free suite still has a positive R)."""
        suite, channels = self.suite, self.suite.channels
        white, markov = suite.channel_values("noise"), suite.channel_values("markov")
        sigma = np.where(white > 0.0, white, markov)
        return np.array([max(sigma[channels.index(c)] if c in channels else 0.0,
                             self.params.noise_floor * _TYPICAL_NOISE[c]) for c in CHANNELS])

    def bias_spread(self) -> tuple[np.ndarray, np.ndarray]:
        """The biases of :data:`BIASED` by the data sheet (2 filters, 3): their spread at
        power-up (turn-on, 1 sigma) and their random walk's per step (1 sigma), floored at
        ``noise_floor`` times the channel's noise (a positive spread on a suite without
        biases)."""
        suite, channels = self.suite, self.suite.channels
        turn_on, walk = suite.channel_values("turn_on"), suite.channel_values("random_walk")
        index = [[channels.index(c) for c in b] for b in BIASED]
        floor = self.params.noise_floor * self.noise[[[CHANNELS.index(c) for c in b]
                                                      for b in BIASED]]
        return (np.maximum(turn_on[index], floor),
                np.maximum(walk[index] * math.sqrt(self.dt), self.params.noise_floor * floor))

    def process_noise(self) -> np.ndarray:
        """(2, n) each filter's random walks' variances per step in still air, the
        surface steady (a lagged reading's: a thousandth of its channel's noise)."""
        p = self.params
        common = np.array([p.q_velocity] * 3 + [p.q_rate] * 3 + [p.q_angle] * 2
                          + [p.q_surface_min]) ** 2
        readings = (1e-3 * self.noise[self.lag_state >= 0]) ** 2
        return np.hstack([np.tile(common, (2, 1)), self.bias_spread()[1] ** 2,
                          np.tile(readings, (2, 1))])

    def _filterpy_filter(self, own_is_aileron: bool) -> UnscentedKalmanFilter:
        # Imported here, not with the module: filterpy's import pulls in scipy.stats.
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

        kp, order, n = self.kernel_params, self._order, self.n_x
        lag_state, lag_gain = self.lag_state, self.lag_gain

        def fx(x: np.ndarray, dt: float, increment: float, other: float, thrust: float,
               rho: float) -> np.ndarray:
            out = np.empty(n)
            step_state(np.ascontiguousarray(x), own_is_aileron, increment, other, thrust, rho,
                       dt, lag_state, lag_gain, order, kp, out)
            return out

        def hx(x: np.ndarray, other: float, known: np.ndarray, thrust: float, rho: float,
               picked: np.ndarray) -> np.ndarray:
            out = np.empty(len(picked))
            measure(np.ascontiguousarray(x), own_is_aileron, other, known, thrust, rho,
                    lag_state, picked, len(picked), kp, out)
            return out

        p = self.params
        points = MerweScaledSigmaPoints(n, alpha=p.alpha, beta=p.beta, kappa=p.kappa)
        return UnscentedKalmanFilter(n, N_Z, self.dt, hx, fx, points)

    # --- life cycle --------------------------------------------------------------------
    def reset(self, index: int, sample: np.ndarray, surfaces: np.ndarray) -> None:
        """Start aircraft ``index``'s filters from the suite's reset sample (C,; every
        channel delivered) and the surfaces (effective aileron, elevator; rad): the air
        velocity along the airspeed (at the vanes' angles, where the suite has them, else at
        :meth:`aligned_alpha` without sideslip), the rates and attitude measured, the biases 0,
        the lagged readings the samples; each with its data sheet's spread."""
        raw = np.asarray(sample, dtype=np.float64)
        self._held[index] = raw
        col = dict(zip(CHANNELS, self.columns.tolist(), strict=True))
        va = raw[col["airspeed"]]
        if col["alpha"] >= 0:
            alpha, beta = raw[col["alpha"]], raw[col["beta"]]
        else:
            alpha, beta = self.aligned_alpha(raw, surfaces), 0.0
        x0 = np.zeros(self.n_x)
        x0[:3] = va * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                                math.sin(alpha) * math.cos(beta)])
        x0[3:8] = [raw[col[c]] for c in ("p", "q", "r", "phi", "theta")]
        lagged = self.lag_state >= 0
        x0[self.lag_state[lagged]] = raw[self.columns[lagged]]
        n = self.noise
        angle_std = n[Z_ALPHA] if col["alpha"] >= 0 else _ALPHA0_STD
        common = np.r_[n[Z_AIRSPEED] ** 2, (va * angle_std) ** 2, (va * angle_std) ** 2,
                       n[:Z_THETA + 1] ** 2, self.params.initial_surface_std ** 2]
        prior, q = self.bias_spread()[0], self.process_noise()
        for f in range(2):
            b = 2 * index + f
            p0 = np.diag(np.r_[common, prior[f] ** 2, n[lagged] ** 2])
            self._x[b] = x0
            self._x[b, DELTA] = surfaces[f]
            self._P[b] = p0
            self._q[b] = q[f]
            self._gust[b] = 0.0
            if self.engine == "filterpy":
                self._filters[b].x = self._x[b].copy()
                self._filters[b].P = p0.copy()
        self._delta_hat[index] = surfaces[:2]
        self._delta_std[index] = self.params.initial_surface_std

    def aligned_alpha(self, sample: np.ndarray, surfaces: np.ndarray) -> float:
        """The angle of attack (rad) at which the nominal model's normal specific force
        at the sample's airspeed, pitch rate, surfaces (effective aileron, elevator; rad)
        and thrust (from the RPM or the thrust channel) is the accelerometer's (Newton's
        method from a cruise's angle): the filters' start without vanes, consistent with
        what they measure (a start the accelerometer contradicts would be taken up by its
        bias state, which then unlearns it only slowly)."""
        col = dict(zip(CHANNELS + INPUTS, (*self.columns.tolist(), *self.sources.tolist()),
                       strict=True))
        if col["accel_z"] < 0:
            return _ALPHA0
        kp = self.kernel_params
        va, q_rate, az = (sample[col[c]] for c in ("airspeed", "q", "accel_z"))
        rho = isa(sample[col["altitude"]])[2]
        thrust = (sample[col["thrust"]] if col["thrust"] >= 0 else
                  propeller(va, sample[col["rpm"]] * _RPM_TO_RAD_S, rho, kp)[0])
        x = np.zeros(FIRST_LAG)
        x[4] = q_rate

        def normal(alpha: float) -> float:
            x[0], x[2] = va * math.cos(alpha), va * math.sin(alpha)
            return specific_force(x, surfaces[0], surfaces[1], thrust, rho, kp)[2] - az

        alpha, step = _ALPHA0, 1e-4
        for _ in range(_ALIGN_ITERATIONS):
            f = normal(alpha)
            slope = (normal(alpha + step) - f) / step
            if slope == 0.0 or not math.isfinite(f):
                return _ALPHA0
            alpha -= f / slope
        return alpha if abs(alpha) < _ALIGN_LIMIT else _ALPHA0

    def step(self, raw: np.ndarray, inputs: np.ndarray) -> None:
        """One sample: the suite's samples (N, C; NaN where none arrived) and the
        surfaces' inputs (N, 4: :data:`detectors.layout.SURFACE_INPUTS`)."""
        if self.engine == "filterpy":
            self._step_filterpy(np.asarray(raw, dtype=np.float64), inputs)
            return
        if self._child is not None:
            self._child.wait()
            self._child = None
        self._kernel()(*self._kernel_args(raw, inputs))

    def _step_filterpy(self, raw: np.ndarray, inputs: np.ndarray) -> None:
        kp, consts = self.kernel_params, self._consts
        picked_all = np.empty(N_Z, dtype=np.int64)
        z_all = np.empty(N_Z)
        known = np.empty((2, N_Z))
        pre = np.isin(np.arange(self.n_x), PRE_STEP)
        for i in range(self.num):
            pair = slice(2 * i, 2 * i + 2)
            k, rho, thrust, *others = filter_inputs(
                raw[i], inputs[i], self.columns, self.sources, self._held[i], self._x[pair],
                self._P[pair], self._q[pair], picked_all, z_all, known, kp)
            picked, z = picked_all[:k].copy(), z_all[:k].copy()
            for f in range(2):
                b = 2 * i + f
                flt, q = self._filters[b], self._q[b]
                other, other_var = others[f], others[2 + f]
                va0 = float(np.linalg.norm(self._x[b, :3]))
                flt.P = flt.P + np.diag(np.where(pre, q, 0.0))
                noise = np.where(pre, 0.0, q)
                u, v, w = self._x[b, :3]
                input_noise(f == 0, other_var, u, v, w, rho, self.dt, kp, noise)
                flt.Q = np.diag(noise)
                flt.predict(increment=inputs[i, INPUT_INCREMENT + f], other=other,
                            thrust=thrust, rho=rho)
                innovation, s_diag = np.zeros(0), np.zeros(0)
                if k:
                    flt.update(z, R=np.diag(self.noise[picked] ** 2), other=other,
                               known=known[f].copy(), thrust=thrust, rho=rho, picked=picked)
                    innovation = np.asarray(flt.y, dtype=np.float64)
                    s_diag = np.diag(flt.S).copy()
                adapt(q, self._gust[b], f == 0, inputs[i, INPUT_SUSPECT + f] != 0.0, picked,
                      k, innovation, s_diag, self.noise, va0, rho, consts, kp)
                self._x[b] = flt.x
                self._P[b] = flt.P
            for f in range(2):
                self._delta_hat[i, f] = self._x[2 * i + f, DELTA]
                self._delta_std[i, f] = math.sqrt(max(self._P[2 * i + f, DELTA, DELTA], 0.0))

    # --- read-outs (the others: FilterPairs') ---------------------------------------
    def angle_of_attack(self, samples: np.ndarray) -> np.ndarray:
        """(N,) the angle of attack the decision's calibration regresses on (rad): UKF2's
        estimate (the ``samples`` carry none without vanes)."""
        x = self._x[1::2]
        out: np.ndarray = np.arctan2(x[:, 2], x[:, 0])
        return out
