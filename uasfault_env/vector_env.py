"""``UASFault-v0`` as a native Gymnasium vector environment: N aircraft, one compiled step.

``gym.make_vec("UASFault-v0", num_envs=N)`` builds :class:`UASFaultVectorEnv` (the
registration's ``vector_entry_point``). It composes the same :class:`~uasfault_env.env.
FlightBatch` as the single environment, with N rows: one :class:`~uasfault_env.simulator.
Simulator` call and one call of each task kernel step all N aircraft. Python work per
environment happens only when an environment resets (fault sampling, generator spawning).

Example:
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import uasfault_env
    >>> envs = gym.make_vec("UASFault-v0", num_envs=4, faults="none")
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape, info["time"].shape, info["measurement_substeps"].shape
    ((4, 18), (4,), (4, 1, 13))
    >>> obs, reward, terminated, truncated, info = envs.step(obs[:, 15:])
    >>> reward.shape, bool(info["_time"].all()), envs.metadata["autoreset_mode"].name
    ((4,), True, 'NEXT_STEP')
    >>> envs.close()
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uasfault_env.actuators import CHANNELS
from uasfault_env.config import EnvConfig, FaultSpec, check_faults, per_env_specs
from uasfault_env.env import (
    FlightBatch,
    FlightEnv,
    info_row,
    render_snapshot,
    with_default_sensors,
)
from uasfault_env.faults import Fault
from uasfault_env.references import ReferenceSchedule
from uasfault_env.sensor_faults import SensorFault
from uasfault_env.uncertainty import RealisedPlant
from uasfault_env.validation import check_actions, check_int

#: ``reset`` options the vector environment accepts.
RESET_OPTIONS = ("faults", "reset_mask")


def with_masks(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """Gymnasium's vector-info layout: each key followed by ``_key``, a copy of ``mask``.

    Nested dicts get masks at every level, as :meth:`gymnasium.vector.VectorEnv._add_info`
    builds them.
    """
    out: dict[str, Any] = {}
    for key, value in info.items():
        out[key] = with_masks(value, mask) if isinstance(value, dict) else value
        out[f"_{key}"] = mask.copy()
    return out


class UASFaultVectorEnv(FlightEnv, VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """N independent ``UASFault-v0`` environments stepped as one batch.

    Every keyword of :class:`~uasfault_env.env.UASFaultEnv` is accepted with the same
    meaning and validation, and so is ``config`` (an :class:`~uasfault_env.config.
    EnvConfig`, the keywords replacing its fields); ``faults`` (and ``reset(options=
    {"faults": ...})``) and ``wind`` may also be lists of N specs, one per environment. Spaces:
    ``single_observation_space`` and ``single_action_space`` are the single env's;
    ``observation_space`` (N, 15 + A) and ``action_space`` (N, A) their batches.

    **Time limit**: as the single env, this env truncates an episode itself once it has
    lasted ``duration`` seconds (:attr:`episode_steps` control steps of :attr:`dt`, 10,000
    at the defaults), whatever the step; ``max_episode_steps`` (an integer, or None for
    none) can shorten it, and :attr:`max_episode_steps` is the limit in force, the smaller
    of the two. As with ``TimeLimit``, a step can be both terminated and truncated.

    **Autoreset** (``autoreset_mode``, also in ``metadata["autoreset_mode"]``):

    * ``NEXT_STEP`` (default, as gymnasium's ``SyncVectorEnv``): the step after an
      environment's episode ended ignores its action and returns its reset observation,
      reward 0, ``terminated = truncated = False`` and the reset info (with
      ``scheduled_faults``).
    * ``SAME_STEP``: an ended environment resets in the same step; ``info["final_obs"]``
      (object array) and ``info["final_info"]`` (masked) hold the last step's.
    * ``DISABLED``: reset ended environments with ``reset(options={"reset_mask": m})``.

    **Info**: the single env's keys as arrays, row i = environment i, each followed by a
    ``_key`` boolean mask (Gymnasium's vector layout): scalars become (N,) arrays (names
    are object arrays of str), ``measurement``, ``measurement_stamp`` and
    ``measurement_time`` are (N, C), ``measurement_substeps`` (N, substeps, C);
    ``true_state``, ``actuators``, ``faults``, ``reward_terms``, ``references`` and
    ``sensor_faults`` are dicts of (N,) arrays. ``scheduled_faults`` and
    ``scheduled_sensor_faults`` (object arrays of fault tuples) and ``plant`` (``airframe``
    an object array; ``actuators`` with ``tau`` and ``rate`` (N, 5); ``sensor_scale``,
    ``sensor_bias`` and ``sensor_delay`` (N, C)) are present, and masked, for the
    environments that reset in that call (rows of the others are None or 0, as
    Gymnasium's ``SyncVectorEnv`` fills them).

    **Sensors**: one suite for all, or (``sensors=[...]``) one per environment, whose
    channels must be equal (``ValueError`` otherwise).

    **Seeding**: ``reset(seed=s)`` gives environment i the generator ``seeding.np_random(s
    + i)`` (a list of N seeds also works), exactly as a single env reset with seed
    ``s + i``; every later (auto)reset of environment i spawns its episode from that
    generator, as the single env's ``reset()`` does. Environment i therefore flies, bit for
    bit, the trajectory of a single env seeded ``s + i``, across autoresets.

    Args:
        num_envs: N, at least 1.
        render_mode: None or ``"rgb_array"`` (``render()`` returns one frame per env).
        autoreset_mode: an :class:`~gymnasium.vector.AutoresetMode` or its value.
        max_episode_steps: steps before truncation if fewer than ``duration`` lasts, or
            None (the episode lasts ``duration``).
        config: an :class:`~uasfault_env.config.EnvConfig`, or None (the defaults).
        **kwargs: the fields of :class:`~uasfault_env.config.EnvConfig` (the keywords of
            :class:`~uasfault_env.env.UASFaultEnv`): action_mode, faults, noise, sensors,
            wind, airframe, actuators, task, sampler, plant_uncertainty, manoeuvres, dt,
            substeps, duration.

    Attributes:
        plants: each environment's plant of its current episode.
        reference_schedules: each environment's reference changes (None without
            manoeuvres).
        wind_params: the ``wind`` as given: one WindParams, or a tuple of N.
    """

    # Gymnasium declares metadata as a plain attribute, so it cannot be a ClassVar here.
    #: ``render_fps`` and ``autoreset_mode`` are each instance's (``1 / dt``, its mode).
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"],  # noqa: RUF012
                                "render_fps": 100, "autoreset_mode": AutoresetMode.NEXT_STEP}
    #: The suite flown when ``sensors`` is None (``UASFault-v1``: ``"small-uas"``).
    default_sensors: ClassVar[str] = "paper"

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_episode_steps: int | None = None,
        config: EnvConfig | None = None,
        **kwargs: Any,
    ) -> None:
        num_envs = check_int(num_envs, "num_envs")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of "
                             f"{[m.value for m in AutoresetMode]}, got {autoreset_mode!r}"
                             ) from None
        if max_episode_steps is not None:
            max_episode_steps = check_int(max_episode_steps, "max_episode_steps")
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.autoreset_mode = mode
        config = with_default_sensors(EnvConfig.build(config, **kwargs), self.default_sensors)
        self.flight = fl = FlightBatch(num_envs, config)
        # One frame per control step, as the single env (real-time videos).
        self.metadata = {**self.metadata, "autoreset_mode": mode,
                         "render_fps": round(1.0 / fl.control_dt)}
        self.config = fl.config
        self._faults = self._per_env_faults(fl.config.faults, "faults")
        self.max_episode_steps = (fl.episode_steps if max_episode_steps is None
                                  else min(max_episode_steps, fl.episode_steps))
        n_act = fl.n_actions
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf,
                                                   shape=(len(fl.observation_names),),
                                                   dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._generators: list[np.random.Generator | None] = [None] * num_envs
        self._seeds: list[int | None] = [None] * num_envs
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._ended = np.zeros(num_envs, dtype=np.bool_)  # episode over, not reset yet
        self._scheduled: list[tuple[Fault, ...]] = [()] * num_envs
        self._scheduled_sensors: list[tuple[SensorFault, ...]] = [()] * num_envs
        self._reset_once = False
        self._renderer: Any = None
        self._last_info: dict[str, Any] = {}

    # --- fault specifications ---------------------------------------------------------
    def _per_env_faults(self, spec: object, field: str) -> list[FaultSpec]:
        """One validated fault spec per environment from a shared spec or a list of N."""
        if per_env_specs(spec):
            if len(spec) != self.num_envs:
                raise ValueError(f"{field}: a per-environment list needs num_envs="
                                 f"{self.num_envs} specs, got {len(spec)}")
            for k, s in enumerate(spec):
                check_faults(s, f"{field}[{k}]", self.sensor_channels, self.duration)
            return list(spec)
        check_faults(spec, field, self.sensor_channels, self.duration)
        return [spec] * self.num_envs  # type: ignore[list-item]

    @property
    def scheduled_faults(self) -> tuple[tuple[Fault, ...], ...]:
        """Each environment's faults of its current episode."""
        return tuple(self._scheduled)

    @property
    def plants(self) -> tuple[RealisedPlant, ...]:
        """Each environment's plant of its current episode."""
        return self.flight.plants

    @property
    def reference_schedules(self) -> tuple[ReferenceSchedule | None, ...]:
        """Each environment's reference changes of its current episode."""
        return tuple(self.flight.schedules)

    @property
    def seeds(self) -> tuple[int | None, ...]:
        """The seed each environment's generator was last created from (None: unseeded)."""
        return tuple(self._seeds)

    # --- Gymnasium VectorEnv API --------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all environments, or those in ``options["reset_mask"]``.

        Args:
            seed: None (continue each env's generator; fresh entropy the first time), an
                int ``s`` (env i gets ``s + i``) or a list of N seeds (None entries continue).
            options: ``faults`` (a spec or a list of N, for this reset only) and
                ``reset_mask`` ((N,) bool array: reset only these environments).
        """
        n = self.num_envs
        options = dict(options or {})
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"reset options: unknown keys {sorted(unknown)}; "
                             f"allowed: {list(RESET_OPTIONS)}")
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: a list must have num_envs={n} entries, "
                                 f"got {len(seeds)}")
        mask = options.get("reset_mask")
        if mask is None:
            mask = np.ones(n, dtype=np.bool_)
        elif not (isinstance(mask, np.ndarray) and mask.shape == (n,)
                  and mask.dtype == np.bool_ and mask.any()):
            raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},) "
                             f"with at least one True, got {mask!r}")
        elif not self._reset_once:
            raise ValueError("options['reset_mask'] needs a full reset() first")
        specs = (self._per_env_faults(options["faults"], "options['faults']")
                 if "faults" in options else self._faults)
        rows = np.flatnonzero(mask)
        for i in rows.tolist():
            s = seeds[i]
            if s is not None or self._generators[i] is None:
                self._generators[i], self._seeds[i] = seeding.np_random(s)
        self._reset_rows(rows, specs)
        self._reset_once = True
        self.flight.observe()
        batch = self.flight.info()
        self._last_info = batch
        info = with_masks(batch, mask)
        info.update(self._reset_info(rows))
        return self.flight.obs.copy(), info

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray, dict[str, Any]]:
        """Step every environment (see the class docstring for autoreset)."""
        if not self._reset_once:
            raise RuntimeError("step() before reset(): call reset() first")
        a = check_actions(actions, (self.num_envs, self.flight.n_actions), self.action_mode)
        fl = self.flight
        mode = self.autoreset_mode
        if mode is AutoresetMode.DISABLED and self._ended.any():
            raise RuntimeError(
                f"autoreset_mode is DISABLED and environments "
                f"{np.flatnonzero(self._ended).tolist()} ended their episode: reset them "
                f"with reset(options={{'reset_mask': mask}}) before stepping")
        fl.apply(a)
        fl.advance()
        self._elapsed += 1
        extra: dict[str, Any] = {}
        if mode is AutoresetMode.NEXT_STEP and self._ended.any():
            rows = np.flatnonzero(self._ended)
            self._reset_rows(rows, self._faults)
            fl.observe()
            extra = self._reset_info(rows)
        terminated = fl.reason != 0
        truncated = self._truncated()
        rewards = fl.rewards()
        ended = terminated | truncated
        if mode is AutoresetMode.SAME_STEP and ended.any():
            rows = np.flatnonzero(ended)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in rows.tolist():
                final_obs[i] = fl.obs[i].copy()
            final_info = with_masks(fl.info(), ended)
            self._reset_rows(rows, self._faults)
            fl.observe()
            extra = {"final_obs": final_obs, "_final_obs": ended.copy(),
                     "final_info": final_info, "_final_info": ended.copy(),
                     **self._reset_info(rows)}
            self._ended[:] = False
        else:
            self._ended = ended
        batch = fl.info()
        self._last_info = batch
        info = with_masks(batch, np.ones(self.num_envs, dtype=np.bool_))
        info.update(extra)
        return fl.obs.copy(), rewards, terminated, truncated, info

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``rgb_array`` frame per environment, of the last reset or step."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from uasfault_env.render import Renderer

            self._renderer = Renderer()
        return tuple(self._renderer.frame(render_snapshot(info_row(self._last_info, i),
                                                          self.actuator_params))
                     for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- helpers ----------------------------------------------------------------------
    def _reset_rows(self, rows: np.ndarray, specs: Sequence[FaultSpec]) -> None:
        """Start a new episode for each environment in ``rows`` (per-env Python work)."""
        for i in rows.tolist():
            gen = self._generators[i]
            assert gen is not None
            self._scheduled[i], self._scheduled_sensors[i] = self.flight.reset_aircraft(
                i, specs[i], gen)
        self._elapsed[rows] = 0
        self._ended[rows] = False

    def _truncated(self) -> np.ndarray:
        out: np.ndarray = self._elapsed >= self.max_episode_steps
        return out

    def _reset_info(self, rows: np.ndarray) -> dict[str, Any]:
        """``scheduled_faults``, ``scheduled_sensor_faults`` and ``plant`` of the
        environments in ``rows``, masked."""
        n, c = self.num_envs, len(self.sensor_channels)
        scheduled = np.full(n, None, dtype=object)
        scheduled_sensors = np.full(n, None, dtype=object)
        airframe = np.full(n, None, dtype=object)
        tau, rate = np.zeros((n, len(CHANNELS))), np.zeros((n, len(CHANNELS)))
        scale, bias, delay = np.zeros((n, c)), np.zeros((n, c)), np.zeros((n, c))
        plants = self.flight.sim.plants
        for i in rows.tolist():
            scheduled[i] = self._scheduled[i]
            scheduled_sensors[i] = self._scheduled_sensors[i]
            p = plants[i]
            airframe[i] = p.airframe
            tau[i], rate[i], scale[i], bias[i] = p.tau, p.rate, p.sensor_scale, p.sensor_bias
            delay[i] = p.sensor_delay
        mask = np.zeros(n, dtype=np.bool_)
        mask[rows] = True
        plant = {"airframe": airframe, "actuators": {"tau": tau, "rate": rate},
                 "sensor_scale": scale, "sensor_bias": bias, "sensor_delay": delay}
        return with_masks({"scheduled_faults": scheduled,
                           "scheduled_sensor_faults": scheduled_sensors, "plant": plant},
                          mask)


class UASFaultV1VectorEnv(UASFaultVectorEnv):
    """``UASFault-v1`` as a vector environment: :class:`UASFaultVectorEnv` flying the
    ``"small-uas"`` suite by default."""

    default_sensors: ClassVar[str] = "small-uas"
