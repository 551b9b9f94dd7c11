"""Steady wind and Dryden turbulence (MIL-F-8785C, low altitude), batched over N aircraft.

The wind seen by each aircraft is a steady part, given in NED axes and rotated into body
axes by :func:`steady_wind_body`, plus a Dryden gust ``(u_g, v_g, w_g)`` in body axes from
:class:`DrydenTurbulence`. Turbulence is off by default (``turbulence="none"``).

Sources
-------
* MIL-F-8785C (1980), section 3.7.2.3 (low-altitude disturbance model, h < 1000 ft):
  spectra, scale lengths and the intensity ratio ``sigma_u / sigma_w``.
* MIL-HDBK-1797 (1997), section 4.9.1 / appendix A, figure of low-altitude intensities
  (MIL-F-8785C figure 11): wind speed at 20 ft ``W20`` = 15 kt (light), 30 kt (moderate),
  45 kt (severe), and ``sigma_w = 0.1 W20``.
* Beard & McLain, *Small Unmanned Aircraft* (2012), section 4.4: the transfer-function
  forms used here and the practice of applying the gust along body axes.

Model
-----
With ``h`` the height above ground in feet, clamped into ``[10, 1000]`` ft (the range over
which the MIL-F-8785C low-altitude model is defined; below 10 ft the model is undefined
and above 1000 ft the spec blends into the medium/high-altitude model, which is not
implemented: above 1000 ft this module simply keeps the 1000 ft values)::

    sigma_w = 0.1 W20
    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h) ** 0.4
    L_w = h
    L_u = L_v = h / (0.177 + 0.000823 h) ** 1.2          (ft, converted to m)

and, with ``V`` the airspeed (m/s) and ``T = L / V`` (s)::

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s) ** 2
    H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) T_w s) / (1 + T_w s) ** 2

Normalisation: the MIL spectra ``Phi(omega) = |H(j omega)|^2`` are *one-sided*, that is
``integral_0^inf Phi d omega = sigma^2``. Driving ``H`` by continuous white noise of
two-sided intensity ``q`` (``E[n(t) n(t + tau)] = q delta(tau)``) gives an output variance
``q sigma^2 / pi``; the spec's "unit white noise" therefore means ``q = pi``, and a
standard Wiener increment (``q = 1``) would give ``sigma^2 / pi``, a common pitfall.
The autocorrelations (inverse Fourier transforms of the spectra) are::

    R_u(tau) = sigma_u^2 exp(-tau / T_u)
    R_v(tau) = sigma_v^2 (1 - tau / (2 T_v)) exp(-tau / T_v)        (same for w)

Discretisation (exact)
----------------------
Each filter is realised in *normalised* coordinates whose stationary covariance is the
identity, in the dimensionless time ``t / T``. With ``beta = V dt / L`` (one step in units
of ``T``):

* u, one state ``x``: ``x+ = exp(-beta) x + sqrt(1 - exp(-2 beta)) n``, ``u_g = sigma_u x``.
* v and w, two states ``xi``: ``d xi = A xi dt' + [0, 2]^T dW`` with
  ``A = [[0, 1], [-1, -2]]`` (double pole at ``-1/T``); the stationary covariance is the
  identity and ``v_g = sigma_v (xi_1 + sqrt(3) xi_2) / 2``, which has exactly the transfer
  function ``H_v`` above (with ``q = pi``). The transition matrix is the closed-form matrix
  exponential ``Phi = exp(-beta) [[1 + beta, beta], [-beta, 1 - beta]]`` and the exact
  discrete process-noise covariance is ``Q = I - Phi Phi^T`` (because the stationary
  covariance is ``I``), computed in closed form with a series at small ``beta`` to avoid
  cancellation; ``xi+ = Phi xi + chol(Q) n``.

The coefficients depend on ``V`` and ``h`` and are recomputed inside the numba kernel for
every aircraft at every step (a few ``exp`` and ``sqrt``), so slowly varying airspeed and
altitude need no bookkeeping. Because the states are normalised, a change of ``h`` rescales
the gust through ``sigma`` at once; the Dryden model is stationary, so how a non-stationary
extension should behave is a modelling choice, and this one keeps the state's distribution
stationary (``N(0, I)``) at all times.

Random numbers
--------------
The caller owns the :class:`numpy.random.Generator` and passes standard normals:

* :meth:`DrydenTurbulence.initial_state`: ``init_noise_dim`` = 5 normals per aircraft
  (the state is drawn from its stationary distribution ``N(0, I)``).
* :meth:`DrydenTurbulence.step`: ``noise_dim`` = 5 normals per aircraft per step, columns
  ``[u, v1, v2, w1, w2]``.
* With ``turbulence="none"`` both dimensions are 0: draw ``rng.standard_normal((N, 0))``
  (which does not advance the generator) or pass ``None``; the gust is exactly zero.

Simplifications (documented, deliberate): MIL-F-8785C defines the low-altitude components
along the mean-wind axes; like Beard & McLain this module applies them along body axes.
The rotational gust components ``p_g, q_g, r_g`` are not modelled. MIL-HDBK-1797's
alternative form (scale lengths ``L/2`` for v and w with the ``1 + 12 (L Omega)^2`` spectra)
is not used.

Example:
    >>> import numpy as np
    >>> turb = DrydenTurbulence(WindParams(turbulence="moderate"), dt=0.01)
    >>> rng = np.random.default_rng(0)
    >>> n = 2
    >>> state = turb.initial_state(rng.standard_normal((n, turb.init_noise_dim)))
    >>> v, h = np.full(n, 27.5), np.full(n, 100.0)
    >>> gust = turb.step(state, rng.standard_normal((n, turb.noise_dim)), v, h)
    >>> gust.shape
    (2, 3)
    >>> off = DrydenTurbulence(WindParams(), dt=0.01)
    >>> off.noise_dim, float(np.abs(off.step(off.initial_state(None, n=2), None, v, h)).max())
    (0, 0.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = [
    "FOOT",
    "KNOT",
    "STATE_DIM",
    "TURBULENCE_LEVELS",
    "W20_KNOTS",
    "DrydenScales",
    "DrydenTurbulence",
    "WindParams",
    "dryden_discrete_model",
    "dryden_scales",
    "dryden_step_kernel",
    "dryden_step_one",
    "steady_wind_body",
    "vertical_intensity",
]

FloatArray = npt.NDArray[np.float64]

#: International foot (m).
FOOT = 0.3048
#: International knot (m/s), 1852 m per hour.
KNOT = 1852.0 / 3600.0

#: Allowed values of :attr:`WindParams.turbulence`.
TURBULENCE_LEVELS: tuple[str, ...] = ("none", "light", "moderate", "severe")
#: Wind speed at 20 ft, W20 (kt), per level. MIL-HDBK-1797 / MIL-F-8785C fig. 11.
W20_KNOTS: dict[str, float] = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}

#: Altitude range (ft) of the MIL-F-8785C low-altitude model; h is clamped into it.
H_MIN_FT = 10.0
H_MAX_FT = 1000.0

#: Turbulence states per aircraft: 1 for u, 2 for v, 2 for w.
STATE_DIM = 5

_SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True)
class WindParams:
    """Steady wind and turbulence level.

    Attributes:
        steady_ned: Steady wind velocity (m/s) in NED axes, ``(north, east, down)``; the
            velocity *of the air*, so ``(5, 0, 0)`` is air moving north (a south wind).
        turbulence: Dryden turbulence level, one of ``"none"``, ``"light"``,
            ``"moderate"``, ``"severe"`` (MIL-F-8785C low-altitude intensities, W20 =
            0, 15, 30, 45 kt). ``"none"`` disables turbulence and consumes no noise.
    """

    steady_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = "none"

    def __post_init__(self) -> None:
        try:
            values = tuple(float(x) for x in self.steady_ned)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"steady_ned must be 3 finite floats (north, east, down) in m/s, "
                f"got {self.steady_ned!r}"
            ) from exc
        if len(values) != 3 or not all(math.isfinite(x) for x in values):
            raise ValueError(
                f"steady_ned must be 3 finite floats (north, east, down) in m/s, "
                f"got {self.steady_ned!r}"
            )
        object.__setattr__(self, "steady_ned", values)
        if self.turbulence not in TURBULENCE_LEVELS:
            raise ValueError(
                f"turbulence must be one of {TURBULENCE_LEVELS}, got {self.turbulence!r}"
            )

    @property
    def turbulence_enabled(self) -> bool:
        """Whether Dryden turbulence is on (level other than ``"none"``)."""
        return self.turbulence != "none"


class DrydenScales(NamedTuple):
    """Dryden intensities (m/s) and scale lengths (m), each an array of shape (N,)."""

    sigma_u: FloatArray
    sigma_v: FloatArray
    sigma_w: FloatArray
    length_u: FloatArray
    length_v: FloatArray
    length_w: FloatArray


def _sigma_w(turbulence: str) -> float:
    """Vertical intensity sigma_w = 0.1 W20 (m/s), MIL-HDBK-1797 low altitude."""
    if turbulence not in TURBULENCE_LEVELS:
        raise ValueError(f"turbulence must be one of {TURBULENCE_LEVELS}, got {turbulence!r}")
    return 0.1 * W20_KNOTS[turbulence] * KNOT


def dryden_scales(altitude: npt.ArrayLike, turbulence: str) -> DrydenScales:
    """MIL-F-8785C low-altitude intensities and scale lengths, vectorised.

    Args:
        altitude: Height above ground (m), scalar or shape (N,). Clamped into
            [10, 1000] ft (3.048 m to 304.8 m), the range of the low-altitude model.
        turbulence: One of :data:`TURBULENCE_LEVELS`.

    Returns:
        :class:`DrydenScales` with arrays of shape (N,) (N = 1 for a scalar altitude).

    Example:
        >>> s = dryden_scales(100.0, "moderate")
        >>> round(float(s.sigma_w[0]), 4), round(float(s.length_w[0]), 1)
        (1.5433, 100.0)
    """
    h_ft = np.clip(np.atleast_1d(np.asarray(altitude, dtype=np.float64)) / FOOT, H_MIN_FT, H_MAX_FT)
    den = 0.177 + 0.000823 * h_ft  # MIL-F-8785C 3.7.2.3
    sigma_w = np.full_like(h_ft, _sigma_w(turbulence))
    sigma_uv = sigma_w / den**0.4
    length_uv = h_ft / den**1.2 * FOOT
    return DrydenScales(
        sigma_u=sigma_uv,
        sigma_v=sigma_uv.copy(),
        sigma_w=sigma_w,
        length_u=length_uv,
        length_v=length_uv.copy(),
        length_w=h_ft * FOOT,
    )


# --------------------------------------------------------------------------- numba kernels


@njit(cache=True)
def _first_order_coeffs(beta: float) -> tuple[float, float]:
    """Exact discrete coefficients (a, b) of the normalised first-order filter."""
    return math.exp(-beta), math.sqrt(-math.expm1(-2.0 * beta))


@njit(cache=True)
def _second_order_coeffs(
    beta: float,
) -> tuple[float, float, float, float, float, float, float]:
    """Exact transition matrix and Cholesky factor of the normalised 2nd-order filter.

    Returns ``(p11, p12, p21, p22, l11, l21, l22)`` with ``Phi = [[p11, p12], [p21, p22]]``
    and lower-triangular ``L = [[l11, 0], [l21, l22]]``, ``L L^T = I - Phi Phi^T``.
    """
    e = math.exp(-beta)
    e2 = e * e
    x = 2.0 * beta
    # q11 = 1 - e^{-x} (1 + x + x^2/2) = e^{-x} sum_{k>=3} x^k / k!
    if x < 0.5:
        term = x * x * x / 6.0
        r3 = term
        k = 3.0
        while term > 1e-18 * r3:
            k += 1.0
            term *= x / k
            r3 += term
    else:
        r3 = math.expm1(x) - x - 0.5 * x * x
    q11 = e2 * r3
    q12 = 2.0 * beta * beta * e2
    q22 = -math.expm1(-x) + x * e2 * (1.0 - beta)
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return e * (1.0 + beta), e * beta, -e * beta, e * (1.0 - beta), l11, l21, l22


@njit(cache=True)
def dryden_step_one(
    state: FloatArray,
    noise: FloatArray,
    airspeed: float,
    altitude: float,
    sigma_w: float,
    dt: float,
    out: FloatArray,
) -> None:
    """One aircraft's step: advance its normalised state (5,) in place with the 5
    normals ``noise`` and write its gust (3,) (m/s) into ``out``.

    ``airspeed`` (m/s) and ``altitude`` (m) as in :meth:`DrydenTurbulence.step`;
    ``sigma_w`` from :func:`vertical_intensity`. Callable from other ``@njit`` code.
    """
    h_ft = min(max(altitude / FOOT, H_MIN_FT), H_MAX_FT)
    den04 = (0.177 + 0.000823 * h_ft) ** 0.4
    sigma_uv = sigma_w / den04
    length_uv = h_ft / (den04 * den04 * den04) * FOOT
    length_w = h_ft * FOOT
    v_dt = max(airspeed, 0.0) * dt
    beta_uv = v_dt / length_uv
    beta_w = v_dt / length_w

    a, b = _first_order_coeffs(beta_uv)
    x0 = a * state[0] + b * noise[0]

    p11, p12, p21, p22, l11, l21, l22 = _second_order_coeffs(beta_uv)
    s1, s2 = state[1], state[2]
    n1, n2 = noise[1], noise[2]
    x1 = p11 * s1 + p12 * s2 + l11 * n1
    x2 = p21 * s1 + p22 * s2 + l21 * n1 + l22 * n2

    p11, p12, p21, p22, l11, l21, l22 = _second_order_coeffs(beta_w)
    s3, s4 = state[3], state[4]
    n3, n4 = noise[3], noise[4]
    x3 = p11 * s3 + p12 * s4 + l11 * n3
    x4 = p21 * s3 + p22 * s4 + l21 * n3 + l22 * n4

    state[0] = x0
    state[1] = x1
    state[2] = x2
    state[3] = x3
    state[4] = x4
    out[0] = sigma_uv * x0
    out[1] = sigma_uv * 0.5 * (x1 + _SQRT3 * x2)
    out[2] = sigma_w * 0.5 * (x3 + _SQRT3 * x4)


@njit(cache=True)
def _dryden_step_kernel(
    state: FloatArray,
    noise: FloatArray,
    airspeed: FloatArray,
    altitude: FloatArray,
    sigma_w: float,
    dt: float,
    out: FloatArray,
) -> None:
    """Advance the normalised states in place and write the gust (m/s) into ``out``."""
    for i in range(state.shape[0]):
        dryden_step_one(state[i], noise[i], airspeed[i], altitude[i], sigma_w, dt, out[i])


#: Public name of the compiled step kernel, callable from other ``@njit`` code:
#: ``dryden_step_kernel(state (N, 5), noise (N, 5), airspeed (N,), altitude (N,),
#: sigma_w, dt, out (N, 3))`` advances ``state`` in place and writes the gust (m/s) into
#: ``out``. It always consumes the 5 normals per aircraft; callers must skip it when
#: turbulence is off. ``sigma_w`` comes from :func:`vertical_intensity`.
dryden_step_kernel = _dryden_step_kernel


def vertical_intensity(turbulence: str) -> float:
    """Vertical gust intensity sigma_w = 0.1 W20 (m/s) of a level (MIL-HDBK-1797).

    Example:
        >>> round(vertical_intensity("severe"), 4)
        2.315
    """
    return _sigma_w(turbulence)


def dryden_discrete_model(beta: float) -> tuple[float, float, FloatArray, FloatArray]:
    """Exact discrete coefficients of the normalised Dryden filters for one step.

    Args:
        beta: Step length in units of the filter time constant, ``V dt / L`` (-), >= 0.

    Returns:
        ``(a, b, phi, chol)``: first-order (u) update ``x+ = a x + b n``; second-order
        (v, w) update ``xi+ = phi @ xi + chol @ n`` with ``phi`` (2, 2) the matrix
        exponential of ``A beta``, ``A = [[0, 1], [-1, -2]]``, and ``chol`` (2, 2) lower
        triangular with ``chol @ chol.T = I - phi @ phi.T``.
    """
    if not beta >= 0.0:
        raise ValueError(f"beta must be >= 0, got {beta!r}")
    a, b = _first_order_coeffs(float(beta))
    p11, p12, p21, p22, l11, l21, l22 = _second_order_coeffs(float(beta))
    phi = np.array([[p11, p12], [p21, p22]])
    chol = np.array([[l11, 0.0], [l21, l22]])
    return a, b, phi, chol


# --------------------------------------------------------------------------- public class


def _as_vector(x: npt.ArrayLike, n: int, name: str) -> FloatArray:
    """Return ``x`` as a float64 array of shape (n,), broadcasting a scalar."""
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == (n,):
        return x
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    return np.ascontiguousarray(arr)


class DrydenTurbulence:
    """Batched Dryden gust generator (MIL-F-8785C low altitude), exactly discretised.

    The object holds only parameters; the caller owns the state array (N, 5) and the
    random generator. See the module docstring for the model and the noise budget.

    Args:
        params: Wind parameters; only ``params.turbulence`` is used here.
        dt: Simulation step (s), > 0.

    Attributes:
        params: The :class:`WindParams`.
        dt: Step (s).
        state_dim: Turbulence states per aircraft, 5 (also when turbulence is off).
        noise_dim: Standard normals consumed per aircraft per :meth:`step`: 5, or 0 off.
        init_noise_dim: Standard normals per aircraft for :meth:`initial_state`: 5, or 0.
    """

    state_dim: int = STATE_DIM

    def __init__(self, params: WindParams, dt: float) -> None:
        if not isinstance(params, WindParams):
            raise TypeError(f"params must be a WindParams, got {type(params).__name__}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite float > 0 (s), got {dt!r}")
        self.params = params
        self.dt = float(dt)
        self._enabled = params.turbulence_enabled
        self._sigma_w = _sigma_w(params.turbulence)
        self.noise_dim = STATE_DIM if self._enabled else 0
        self.init_noise_dim = STATE_DIM if self._enabled else 0

    @property
    def enabled(self) -> bool:
        """Whether turbulence is on."""
        return self._enabled

    def scales(self, altitude: npt.ArrayLike) -> DrydenScales:
        """Intensities (m/s) and scale lengths (m) at the given height(s) above ground (m)."""
        return dryden_scales(altitude, self.params.turbulence)

    def initial_state(self, noise: npt.ArrayLike | None, n: int | None = None) -> FloatArray:
        """Draw the turbulence state from its stationary distribution.

        The normalised states are stationary ``N(0, I)`` for every airspeed and altitude,
        so the initial state is the noise itself and needs neither.

        Args:
            noise: Standard normals, shape (N, ``init_noise_dim``): (N, 5) when enabled;
                (N, 0) or ``None`` when turbulence is off.
            n: Number of aircraft; needed only when ``noise`` is ``None``.

        Returns:
            A new state array (N, 5), float64 (all zeros when turbulence is off).
        """
        if noise is None:
            if self._enabled:
                raise ValueError(f"noise of shape (N, {STATE_DIM}) is required when enabled")
            if n is None:
                raise ValueError("n is required when noise is None")
            return np.zeros((n, STATE_DIM))
        arr = np.asarray(noise, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.init_noise_dim:
            raise ValueError(f"noise must have shape (N, {self.init_noise_dim}), got {arr.shape}")
        if n is not None and arr.shape[0] != n:
            raise ValueError(f"noise has {arr.shape[0]} rows but n={n}")
        if not self._enabled:
            return np.zeros((arr.shape[0], STATE_DIM))
        return np.array(arr, dtype=np.float64, order="C", copy=True)

    def gust(self, state: FloatArray, altitude: npt.ArrayLike) -> FloatArray:
        """Read out the gust (u_g, v_g, w_g) (m/s, body axes) of a state without advancing.

        Args:
            state: Turbulence state (N, 5).
            altitude: Height above ground (m), scalar or (N,).

        Returns:
            Gust velocities, shape (N, 3).
        """
        state = np.asarray(state, dtype=np.float64)
        if state.ndim != 2 or state.shape[1] != STATE_DIM:
            raise ValueError(f"state must have shape (N, {STATE_DIM}), got {state.shape}")
        if not self._enabled:
            return np.zeros((state.shape[0], 3))
        s = self.scales(_as_vector(altitude, state.shape[0], "altitude"))
        out = np.empty((state.shape[0], 3))
        out[:, 0] = s.sigma_u * state[:, 0]
        out[:, 1] = s.sigma_v * 0.5 * (state[:, 1] + _SQRT3 * state[:, 2])
        out[:, 2] = s.sigma_w * 0.5 * (state[:, 3] + _SQRT3 * state[:, 4])
        return out

    def step(
        self,
        state: FloatArray,
        noise: npt.ArrayLike | None,
        airspeed: npt.ArrayLike,
        altitude: npt.ArrayLike,
        out: FloatArray | None = None,
    ) -> FloatArray:
        """Advance the turbulence one step ``dt`` in place and return the new gust.

        Args:
            state: Turbulence state (N, 5), float64, C-contiguous; updated in place.
            noise: Standard normals (N, ``noise_dim``), columns ``[u, v1, v2, w1, w2]``;
                (N, 0) or ``None`` when turbulence is off.
            airspeed: Airspeed V (m/s), scalar or (N,); negative values are taken as 0
                (frozen turbulence).
            altitude: Height above ground h (m), scalar or (N,); clamped into
                [10, 1000] ft.
            out: Optional (N, 3) float64 array to write the gust into.

        Returns:
            Gust velocity ``(u_g, v_g, w_g)`` (m/s) along body axes at the end of the step,
            shape (N, 3) (``out`` if given). Exactly zero when turbulence is off.
        """
        if not (
            isinstance(state, np.ndarray)
            and state.dtype == np.float64
            and state.ndim == 2
            and state.shape[1] == STATE_DIM
            and state.flags.c_contiguous
            and state.flags.writeable
        ):
            raise ValueError(
                f"state must be a writeable C-contiguous float64 array of shape "
                f"(N, {STATE_DIM}), as returned by initial_state"
            )
        n = state.shape[0]
        if out is None:
            out = np.empty((n, 3)) if self._enabled else np.zeros((n, 3))
        elif out.shape != (n, 3) or out.dtype != np.float64:
            raise ValueError(f"out must be a float64 array of shape ({n}, 3)")
        if not self._enabled:
            if noise is not None and np.shape(noise) != (n, 0):
                raise ValueError(f"noise must be None or of shape ({n}, 0) when off")
            out[...] = 0.0
            return out
        if not (isinstance(noise, np.ndarray) and noise.dtype == np.float64):
            noise = np.asarray(noise, dtype=np.float64)
        if noise.shape != (n, STATE_DIM):
            raise ValueError(f"noise must have shape ({n}, {STATE_DIM}), got {noise.shape}")
        _dryden_step_kernel(
            state,
            noise,
            _as_vector(airspeed, n, "airspeed"),
            _as_vector(altitude, n, "altitude"),
            self._sigma_w,
            self.dt,
            out,
        )
        return out


# --------------------------------------------------------------------------- steady wind


def steady_wind_body(
    steady_ned: npt.ArrayLike,
    phi: npt.ArrayLike,
    theta: npt.ArrayLike,
    psi: npt.ArrayLike,
) -> FloatArray:
    """Rotate a steady NED wind into body axes (3-2-1 Euler angles).

    ``w_body = R(phi, theta, psi) w_ned`` with ``R = R_x(phi) R_y(theta) R_z(psi)`` the
    NED-to-body rotation (Beard & McLain section 2.2, vehicle to body frame).

    Args:
        steady_ned: Wind velocity (m/s) in NED, shape (3,) or (N, 3).
        phi: Roll angle (rad), scalar or (N,).
        theta: Pitch angle (rad), scalar or (N,).
        psi: Yaw (heading) angle (rad), scalar or (N,).

    Returns:
        Wind velocity in body axes (m/s), shape (N, 3) (N = 1 if all inputs are single).

    Example:
        >>> w = steady_wind_body((5.0, 0.0, 0.0), 0.0, 0.0, np.pi / 2)  # heading east
        >>> np.round(w, 12) + 0.0
        array([[ 0., -5.,  0.]])
    """
    ph = np.atleast_1d(np.asarray(phi, dtype=np.float64))
    th = np.atleast_1d(np.asarray(theta, dtype=np.float64))
    ps = np.atleast_1d(np.asarray(psi, dtype=np.float64))
    w = np.asarray(steady_ned, dtype=np.float64)
    if w.shape[-1:] != (3,) or w.ndim > 2:
        raise ValueError(f"steady_ned must have shape (3,) or (N, 3), got {w.shape}")
    w2 = np.atleast_2d(w)
    ph, th, ps = np.broadcast_arrays(ph, th, ps)
    if ph.ndim != 1:
        raise ValueError("phi, theta, psi must be scalars or 1-D arrays of length N")
    n = np.broadcast_shapes(ph.shape, (w2.shape[0],))[0]
    cf, sf = np.cos(ph), np.sin(ph)
    ct, st = np.cos(th), np.sin(th)
    cp, sp = np.cos(ps), np.sin(ps)
    wn, we, wd = (np.broadcast_to(w2[:, k], (n,)) for k in range(3))
    out = np.empty((n, 3))
    out[:, 0] = ct * cp * wn + ct * sp * we - st * wd
    out[:, 1] = (sf * st * cp - cf * sp) * wn + (sf * st * sp + cf * cp) * we + sf * ct * wd
    out[:, 2] = (cf * st * cp + sf * sp) * wn + (cf * st * sp - sf * cp) * we + cf * ct * wd
    return out
