"""Stable-Baselines3 on a native Gymnasium vector environment.

SB3 (2.x) trains on its own :class:`~stable_baselines3.common.vec_env.VecEnv` interface and
wraps anything else in a ``DummyVecEnv`` of single environments; it cannot take a
:class:`gymnasium.vector.VectorEnv`. :class:`SB3VecEnv` is the thin adapter: SB3's
conventions on top of one batched environment such as ``gym.make_vec("UASFault-v0")``.

Example:
    >>> import gymnasium as gym
    >>> import uasfault_env
    >>> from agents.sb3_vec import SB3VecEnv
    >>> venv = SB3VecEnv(gym.make_vec("UASFault-v0", num_envs=2, faults="none"))
    >>> venv.seed(0)
    [0, 1]
    >>> venv.reset().shape
    (2, 18)
"""

from __future__ import annotations

from collections.abc import ItemsView, Iterator, KeysView, Sequence, ValuesView
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)


def _unbatch(info: dict[str, Any], index: int) -> dict[str, Any]:
    """Environment ``index``'s entries of a Gymnasium vector info (masks dropped)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}")
        if mask is not None and not mask[index]:
            continue
        out[key] = _unbatch(value, index) if isinstance(value, dict) else value[index]
    return out


#: Entries of the vector info that a row of SB3's infos leaves out (SB3 has its own).
_DROPPED = ("final_obs", "final_info")


class InfoRow(dict[str, Any]):
    """Environment ``index``'s info as a dict that unbatches the vector ``info`` lazily.

    SB3 asks every row, every step, for a few keys (``"terminal_observation"``,
    ``"episode"``, ``"is_success"``) and usually finds none; unbatching the whole nested
    info of 16 environments cost 40 % of a training step. So the row holds only the keys
    set on it (``"TimeLimit.truncated"``, ``"terminal_observation"``, a monitor's
    ``"episode"``) and answers ``in`` and ``get`` from the vector info's keys and masks;
    anything else (indexing a vector key, iteration, ``len``, ``copy``, pickling,
    comparison) first copies in :func:`_unbatch`'s entries, those set on the row taking
    precedence. The vector env returns fresh arrays every step, so a row read later
    still holds its own step's values.
    """

    __slots__ = ("_index", "_source")

    def __init__(self, source: dict[str, Any], index: int) -> None:
        super().__init__()
        self._source: dict[str, Any] | None = source
        self._index = index

    def _pending(self, key: object) -> bool:
        """Whether ``key`` is in the not yet unbatched vector info for this row."""
        src = self._source
        if src is None or not isinstance(key, str) or key.startswith("_") or key in _DROPPED \
                or key not in src:
            return False
        mask = src.get(f"_{key}")
        return mask is None or bool(mask[self._index])

    def _load(self) -> None:
        src, self._source = self._source, None
        if src is not None:
            for key, value in _unbatch(src, self._index).items():
                if key not in _DROPPED:
                    super().setdefault(key, value)

    def __contains__(self, key: object) -> bool:
        return super().__contains__(key) or self._pending(key)

    def __getitem__(self, key: str) -> Any:
        if not super().__contains__(key):
            self._load()
        return super().__getitem__(key)

    def get(self, key: str, default: Any = None) -> Any:
        if super().__contains__(key):
            return super().__getitem__(key)
        if self._pending(key):
            self._load()
            return super().__getitem__(key)
        return default

    def pop(self, key: str, *default: Any) -> Any:
        self._load()
        return super().pop(key, *default)

    def setdefault(self, key: str, default: Any = None) -> Any:
        self._load()
        return super().setdefault(key, default)

    def copy(self) -> dict[str, Any]:
        """A plain dict of every entry."""
        self._load()
        return dict(self)

    def __reduce__(self) -> tuple[Any, ...]:
        return (dict, (self.copy(),))

    def __iter__(self) -> Iterator[str]:
        self._load()
        return super().__iter__()

    def __len__(self) -> int:
        self._load()
        return super().__len__()

    def __eq__(self, other: object) -> bool:
        self._load()
        return super().__eq__(other)

    __hash__ = None

    def __repr__(self) -> str:
        self._load()
        return super().__repr__()

    def keys(self) -> KeysView[str]:  # type: ignore[override]
        self._load()
        return super().keys()

    def values(self) -> ValuesView[Any]:  # type: ignore[override]
        self._load()
        return super().values()

    def items(self) -> ItemsView[str, Any]:  # type: ignore[override]
        self._load()
        return super().items()

    def __delitem__(self, key: str) -> None:
        self._load()
        super().__delitem__(key)

    def update(self, *args: Any, **kwargs: Any) -> None:
        self._load()
        super().update(*args, **kwargs)


class SB3VecEnv(VecEnv):
    """SB3's ``VecEnv`` interface over a Gymnasium vector environment.

    SB3's conventions: ``reset()`` takes no arguments (seeds from :meth:`seed` and options
    from :meth:`set_options` apply to the next reset); ``step_wait`` returns
    ``(obs, rewards, dones, infos)`` with ``dones = terminated | truncated``, ``infos`` a
    list of N dicts: environment i's entries of the vector env's info (masks dropped,
    :func:`_unbatch`: what a single env's step would return in its info, as SB3's own
    VecEnvs pass it on; unbatched on first need, :class:`InfoRow`), plus
    ``"TimeLimit.truncated"`` (truncated and not terminated);
    an environment that is done has already been reset: its row of ``obs`` is the new
    episode's first observation, ``infos[i]["terminal_observation"]`` the last one of the
    old episode and ``infos[i]`` that last step's info (the reset's is in
    ``reset_infos[i]``).

    With the vector env in ``NEXT_STEP`` or ``DISABLED`` autoreset mode, done environments
    are reset at once with ``reset(options={"reset_mask": dones})`` (which continues each
    one's generator, exactly as its autoreset would); in ``SAME_STEP`` mode the terminal
    observation comes from ``info["final_obs"]``. Per-environment Python work is limited to
    building SB3's list of info dicts.

    ``get_attr``, ``set_attr`` and ``env_method`` address the one vector environment:
    ``get_attr`` repeats its value for every index, ``env_method`` calls it once and repeats
    the result, and ``set_attr`` only accepts all indices.

    Args:
        env: a Gymnasium vector environment with a Box observation space (possibly wrapped,
            e.g. by :class:`detectors.UKFBankVectorObservation`).
    """

    def __init__(self, env: VectorEnv[Any, Any, Any]) -> None:
        if not isinstance(env, VectorEnv):
            raise ValueError(f"SB3VecEnv needs a gymnasium.vector.VectorEnv, got "
                             f"{type(env).__name__}")
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.autoreset_mode = AutoresetMode(mode)
        self.env = env
        self._actions: np.ndarray | None = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    # --- VecEnv API ----------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        seeds: list[int | None] | None = None
        if any(s is not None for s in self._seeds):
            seeds = list(self._seeds)
        options = self._shared_options()
        obs, info = self.env.reset(seed=seeds, options=options)  # type: ignore[arg-type]
        self.reset_infos = [_unbatch(info, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return np.asarray(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rewards, terminated, truncated, info = self.env.step(self._actions)
        self._actions = None
        obs = np.array(obs)
        dones = np.logical_or(terminated, truncated)
        time_limit = np.logical_and(truncated, np.logical_not(terminated)).tolist()
        same_step = self.autoreset_mode is AutoresetMode.SAME_STEP
        final_info = info.get("final_info") if same_step else None
        infos: list[dict[str, Any]] = []
        for i, t in enumerate(time_limit):
            # SAME_STEP: a done env's row of info is its new episode's; the last step's
            # is in final_info.
            row = InfoRow(final_info if final_info is not None and dones[i] else info, i)
            row["TimeLimit.truncated"] = t
            infos.append(row)
        if dones.any():
            rows = np.flatnonzero(dones).tolist()
            if same_step:
                for i in rows:
                    infos[i]["terminal_observation"] = info["final_obs"][i]
            else:
                for i in rows:
                    infos[i]["terminal_observation"] = obs[i].copy()
                new_obs, reset_info = self.env.reset(options={"reset_mask": dones})
                obs[dones] = np.asarray(new_obs)[dones]
                for i in rows:
                    self.reset_infos[i] = _unbatch(reset_info, i)
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.env, attr_name) if hasattr(self.env, attr_name) \
            else getattr(self.env.unwrapped, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise NotImplementedError("SB3VecEnv.set_attr applies to all environments at once")
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper[Any, Any, Any, Any]],
                       indices: VecEnvIndices = None) -> list[bool]:
        # A vector env has no single-env wrappers (gymnasium.Wrapper) around it.
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.env.render()
        if frames is None:
            return [None for _ in range(self.num_envs)]
        return [np.asarray(f) for f in frames]

    # --- helpers ----------------------------------------------------------------------
    def _shared_options(self) -> dict[str, Any] | None:
        """The one options dict of the vector reset (SB3 keeps one per environment)."""
        first = self._options[0]
        if any(o != first for o in self._options[1:]):
            raise ValueError("SB3VecEnv: a vector environment takes one options dict for all "
                             "environments; set_options() got different ones per env")
        return dict(first) if first else None
