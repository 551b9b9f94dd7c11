"""``UASFault-v0``: hold the seed paper's cruise while actuators fail.

The environment composes the simulator (plant, actuators, faults, wind, sensors) and the
task (references, reward, termination); it owns no physics of its own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uasfault_env.actuators import CHANNELS, ActuatorParams
from uasfault_env.dynamics import STATE_NAMES
from uasfault_env.faults import (
    FAULT_KINDS,
    PHYSICAL_SURFACES,
    PRESETS,
    Fault,
    FaultSampler,
    compile_faults,
    preset,
)
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import MEASUREMENT_NAMES, SensorParams
from uasfault_env.simulator import FAULT_CAPACITY, Simulator
from uasfault_env.task import REWARD_TERMS, TERMINATION_REASONS, TaskParams, evaluate, observe
from uasfault_env.trim import TrimPoint, trim
from uasfault_env.wind import TURBULENCE_LEVELS, WindParams

ACTION_MODES = ("effective", "surfaces")
OBSERVATION_NAMES = (*MEASUREMENT_NAMES, "airspeed_error", "altitude_error", "roll_error")
_KIND_NAMES = ("none", *FAULT_KINDS)

FaultSpec = str | Sequence[Fault]


def action_matrix(mode: str, actuators: ActuatorParams) -> tuple[np.ndarray, np.ndarray]:
    """Affine map ``cmd = M @ action + b`` from normalised actions to the 5 channels."""
    ail, ele = actuators.aileron_limit, actuators.elevator_limit
    lo, hi = actuators.throttle_min, actuators.throttle_max
    if mode == "effective":
        m = np.array([[ail, 0, 0], [-ail, 0, 0], [0, ele, 0], [0, ele, 0],
                      [0, 0, 0.5 * (hi - lo)]], dtype=np.float64)
    elif mode == "surfaces":
        m = np.diag([ail, ail, ele, ele, 0.5 * (hi - lo)]).astype(np.float64)
    else:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {mode!r}")
    offset = np.array([0.0, 0.0, 0.0, 0.0, 0.5 * (hi + lo)])
    return m, offset


class UASFaultEnv(gym.Env[np.ndarray, np.ndarray]):
    """Fly the Aerosonde at the paper's cruise while its ailerons and elevators fail.

    The aircraft starts trimmed at the reference cruise (27.5 m/s, 200 m, wings level). Each
    step advances ``substeps`` simulation steps of ``dt`` (default one step of 0.01 s, the
    paper's sampling time). The registered ``max_episode_steps`` (10,000 steps) makes an
    episode 100 s at the defaults (``10,000 * dt * substeps`` otherwise); ``duration``
    (default 100 s) is the horizon within which sampled faults start.

    **Actions** (``Box(-1, 1)``, float32). Values outside [-1, 1] are clipped: they command
    a surface past its travel, which saturates as a real servo does. NaN, inf or a wrong
    shape raise ``ValueError``.

    ====================  =================================================================
    ``action_mode``       components
    ====================  =================================================================
    ``"effective"``       0 aileron (x 15 deg; left = +a, right = -a), 1 elevator
                          (x 25 deg, both sides), 2 throttle (-1 -> 0, +1 -> 1)
    ``"surfaces"``        0 aileron_left, 1 aileron_right (x 15 deg), 2 elevator_left,
                          3 elevator_right (x 25 deg), 4 throttle (-1 -> 0, +1 -> 1)
    ====================  =================================================================

    Positive effective aileron ``(left - right)/2`` rolls right; positive effective elevator
    ``(left + right)/2`` (trailing edge down) pitches the nose down.

    **Observation** (``Box(-inf, inf)``, float32, shape ``(15 + A,)``, A actions):

    =====  ===================  ====================================================
    index  name                 meaning (unit)
    =====  ===================  ====================================================
    0-2    u, v, w              body velocity, measured (m/s)
    3-5    p, q, r              body rates, measured (rad/s)
    6-7    phi, theta           roll, pitch, measured (rad)
    8-11   airspeed, alpha,     air data (m/s, rad, rad) and thrust (N), measured
           beta, thrust
    12     airspeed_error       measured airspeed - reference (m/s)
    13     altitude_error       barometric altitude - reference (m)
    14     roll_error           measured roll - reference (rad)
    15-    previous action      the last normalised action applied (after reset: the
                                trim action, so a controller can take over at trim)
    =====  ===================  ====================================================

    **Reward**: the terms of :mod:`uasfault_env.task` (alive bonus minus saturated squared
    tracking errors and an action-rate penalty), each in ``info["reward_terms"]``; they sum
    to the reward.

    **Termination** (``terminated``) only for physical failure: ground contact, leaving the
    airframe's validity box (airspeed 15-50 m/s, alpha -0.1..0.3 rad, beta +/-0.5 rad), roll
    beyond 90 deg or pitch beyond 60 deg, or a non-finite state; ``info["termination"]``
    names the reason ("" while flying). The time limit is the registered wrapper's.

    **Faults** (``faults=`` or ``reset(options={"faults": ...})``): ``"random"`` (drawn by
    ``sampler`` each reset), ``"none"``, a preset name (``"paper-floating"``,
    ``"paper-lock-in-place"``) or a sequence of :class:`~uasfault_env.faults.Fault` (at most
    8 physical-surface rows: an effective-surface fault takes two).

    **Sensors**: ``noise=False`` switches the paper's noise off; an explicit ``sensors``
    (:class:`~uasfault_env.sensors.SensorParams`) takes precedence over ``noise``.

    **Info**, every step: ``true_state`` (dict: north, east, down, u, v, w, phi, theta,
    psi, p, q, r, airspeed, alpha, beta; SI, rad), ``measurement`` (float64 array,
    ``MEASUREMENT_NAMES`` order), ``measurement_substeps`` (float64 (substeps, 13): every
    sub-step's measurement, then barometric altitude in m, for detectors), ``actuators``
    (dict, rad: aileron, elevator, aileron_cmd, elevator_cmd, each physical surface and
    its ``*_cmd``; throttle, throttle_cmd as fractions), ``faults`` (dict per physical
    surface: active kind or "none"), ``reward_terms`` (zeros after reset),
    ``references``, ``time`` (s), ``termination``; after reset also ``scheduled_faults``.

    **Seeding**: ``reset(seed=...)`` seeds one generator; references, faults, turbulence,
    floating faults and sensor noise come from children spawned from it. Same seed and
    actions give bit-identical trajectories.

    Version history: v0 (0.1.0) first release.
    """

    # Gymnasium declares metadata as a plain attribute, so it cannot be a ClassVar here.
    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"],  # noqa: RUF012
                                "render_fps": 25}

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        action_mode: str = "effective",
        faults: FaultSpec = "random",
        noise: bool = True,
        sensors: SensorParams | None = None,
        wind: WindParams | str | None = None,
        airframe: AerosondeParams | None = None,
        actuators: ActuatorParams | None = None,
        task: TaskParams | None = None,
        sampler: FaultSampler | None = None,
        dt: float = 0.01,
        substeps: int = 1,
        duration: float = 100.0,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0.0 < dt <= 0.1):
            raise ValueError(f"dt must be in (0, 0.1] s, got {dt!r}")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if not (isinstance(duration, (int, float)) and math.isfinite(duration)
                and duration > 0.0):
            raise ValueError(f"duration must be a finite number of seconds > 0, got {duration!r}")
        self.render_mode = render_mode
        self.action_mode = action_mode
        self.airframe = airframe or AerosondeParams()
        self.actuator_params = actuators or ActuatorParams()
        self.sensor_params = sensors or (SensorParams() if noise else SensorParams.noiseless())
        if isinstance(wind, str):
            if wind not in TURBULENCE_LEVELS:
                raise ValueError(f"wind must be a WindParams or one of {TURBULENCE_LEVELS}, "
                                 f"got {wind!r}")
            self.wind_params = WindParams(turbulence=wind)
        else:
            self.wind_params = wind or WindParams()
        self.task = task or TaskParams()
        self.sampler = sampler or FaultSampler()
        self.duration = float(duration)
        self._faults = faults
        self._check_faults(faults, "faults")
        self._map, self._offset = action_matrix(action_mode, self.actuator_params)
        n_act = self._map.shape[1]
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(15 + n_act,),
                                            dtype=np.float32)
        self.sim = Simulator(1, self.airframe, self.actuator_params, self.sensor_params,
                             self.wind_params, dt, substeps)
        self.trim_point: TrimPoint = trim(self.task.airspeed, self.task.altitude,
                                          params=self.airframe)
        self._weights = self.task.weights()
        self._envelope = self.task.envelope(self.airframe.airspeed_range,
                                            self.airframe.alpha_range,
                                            self.airframe.beta_range)
        self._refs = np.zeros((1, 3))
        self._action = np.zeros((1, n_act))
        self._prev_action = np.zeros((1, n_act))
        self._terms = np.zeros((1, len(REWARD_TERMS)))
        self._reason = np.zeros(1, dtype=np.int64)
        self._obs = np.zeros((1, 15 + n_act), dtype=np.float32)
        self._scheduled: tuple[Fault, ...] = ()
        self._renderer: Any = None
        self._last_info: dict[str, Any] = {}

    # --- fault specification ---------------------------------------------------------
    @staticmethod
    def _check_faults(spec: object, field: str) -> None:
        if isinstance(spec, str):
            if spec not in ("random", "none", *PRESETS):
                raise ValueError(f"{field}: unknown preset {spec!r}; known presets: "
                                 f"{sorted(PRESETS)}, or 'random', 'none', a sequence of Fault")
            return
        if not (isinstance(spec, Sequence) and all(isinstance(f, Fault) for f in spec)):
            raise ValueError(f"{field} must be 'random', 'none', a preset name or a sequence "
                             f"of Fault, got {spec!r}")
        try:
            compile_faults(spec, FAULT_CAPACITY)
        except ValueError as err:
            raise ValueError(f"{field}: {err}") from None

    def _resolve_faults(self, spec: FaultSpec, rng: np.random.Generator) -> tuple[Fault, ...]:
        if spec == "random":
            return self.sampler.sample(rng, self.duration)
        if spec == "none":
            return ()
        if isinstance(spec, str):
            return preset(spec)
        return tuple(spec)

    # --- Gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"faults"}
        if unknown:
            raise ValueError(f"reset options: unknown keys {sorted(unknown)}; allowed: ['faults']")
        spec = options.get("faults", self._faults)
        self._check_faults(spec, "options['faults']")
        ref_rng, fault_rng, sim_rng = self.np_random.spawn(3)
        self._refs[0] = self.task.sample_references(ref_rng)
        self._scheduled = self._resolve_faults(spec, fault_rng)
        tp = self.trim_point
        surfaces = np.array([tp.aileron, -tp.aileron, tp.elevator, tp.elevator, tp.throttle])
        self.sim.reset_aircraft(0, tp.state, surfaces, self._scheduled, sim_rng)
        trim_action = np.linalg.lstsq(self._map, surfaces - self._offset, rcond=None)[0]
        self._action[0] = trim_action
        self._prev_action[0] = trim_action
        self._terms[:] = 0.0
        self._reason[:] = 0
        observe(self.sim.meas, self._refs, self._action, self._obs)
        info = self._info()
        info["scheduled_faults"] = self._scheduled
        return self._obs[0].copy(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool,
                                                  dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} "
                             f"({self.action_mode} mode), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a}")
        self._prev_action[0] = self._action[0]
        np.clip(a, -1.0, 1.0, out=self._action[0])
        sim = self.sim
        sim.cmd[0] = self._map @ self._action[0] + self._offset
        sim.step()
        evaluate(sim.x, sim.air, self._refs, self._action, self._prev_action, self._weights,
                 self._envelope, self._terms, self._reason)
        observe(sim.meas, self._refs, self._action, self._obs)
        info = self._info()
        if self.render_mode == "human":
            self.render()
        return (self._obs[0].copy(), float(self._terms[0].sum()), bool(self._reason[0]),
                False, info)

    def _info(self) -> dict[str, Any]:
        sim = self.sim
        x = sim.x[0]
        air = sim.air[0]
        true_state = dict(zip(STATE_NAMES, x[:12].tolist(), strict=True))
        true_state["airspeed"], true_state["alpha"], true_state["beta"] = air[:3].tolist()
        pos = sim.pos[0].tolist()
        cmd = sim.cmd[0].tolist()
        actuators = dict(zip(CHANNELS, pos, strict=True))
        actuators.update({f"{name}_cmd": c for name, c in zip(CHANNELS, cmd, strict=True)})
        actuators["aileron"] = 0.5 * (pos[0] - pos[1])
        actuators["elevator"] = 0.5 * (pos[2] + pos[3])
        actuators["aileron_cmd"] = 0.5 * (cmd[0] - cmd[1])
        actuators["elevator_cmd"] = 0.5 * (cmd[2] + cmd[3])
        kinds = sim.kinds[0].tolist()
        info = {
            "time": float(sim.t[0]),
            "true_state": true_state,
            "measurement": sim.meas[0, :len(MEASUREMENT_NAMES)].copy(),
            "measurement_substeps": sim.meas_sub[0].copy(),
            "actuators": actuators,
            "faults": {s: _KIND_NAMES[k] for s, k in zip(PHYSICAL_SURFACES, kinds,
                                                          strict=True)},
            "reward_terms": dict(zip(REWARD_TERMS, self._terms[0].tolist(), strict=True)),
            "references": dict(zip(("airspeed", "altitude", "roll"), self._refs[0].tolist(),
                                   strict=True)),
            "termination": TERMINATION_REASONS[int(self._reason[0])],
        }
        self._last_info = info
        return info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make")
            return None
        from uasfault_env.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer()
        info = self._last_info
        snapshot = {
            "time": info.get("time", 0.0),
            "true_state": info.get("true_state", {}),
            "actuators": info.get("actuators", {}),
            "faults": info.get("faults", {}),
            "limits": {"aileron": self.actuator_params.aileron_limit,
                       "elevator": self.actuator_params.elevator_limit},
            "reference": info.get("references", {}),
        }
        if self.render_mode == "rgb_array":
            frame: np.ndarray = self._renderer.frame(snapshot)
            return frame
        self._renderer.show(snapshot)
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
