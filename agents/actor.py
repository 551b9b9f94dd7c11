"""The deterministic actor of a Stable-Baselines3 MLP policy in NumPy, batch-invariant.

torch picks its matrix kernels by batch size, so an observation's action from a batch of
N differs in the last bits from its action alone (measured: up to 3e-7 between N = 1 and
N = 105), and a suite flown on the vector environment would drift from the same suite
flown one environment at a time. :class:`MLPActor` computes the same network with an
accumulation order fixed per output: every layer is ``b + x[:, 0] W[:, 0] + x[:, 1]
W[:, 1] + ...`` in float32 (torch's dtype), in that order for every row (a compiled
loop, :func:`_linear`). Row i of a batch is therefore, bit for bit, the action of
observation i alone, for any N; it differs from torch's by float32 rounding
(``tests/test_batch.py`` holds it to SB3's ``predict`` within 1e-5).

Supported (``ValueError`` otherwise): PPO's ``ActorCriticPolicy`` with a flattening
feature extractor, with or without state-dependent exploration but unsquashed
(deterministic action: the mean, clipped to the action space as ``predict`` clips it; the
exploration noise does not enter it), and SAC's ``SACPolicy`` (the
squashed mean ``tanh(mu)``, rescaled to the action space as ``predict`` does); hidden
layers ``Linear`` with ``Tanh`` or ``ReLU``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from numba import njit

__all__ = ["MLPActor"]

_Layer = tuple[str, np.ndarray | None, np.ndarray | None]


def _layers(modules: Any, who: str) -> list[_Layer]:
    """(kind, weight (K, M) float32, bias (M,) float32) of a torch Sequential or Linear."""
    import torch.nn as nn

    out: list[_Layer] = []
    for module in (modules if isinstance(modules, nn.Sequential) else [modules]):
        if isinstance(module, nn.Linear):
            weight = module.weight.detach().cpu().numpy().astype(np.float32).T.copy()
            bias = (module.bias.detach().cpu().numpy().astype(np.float32)
                    if module.bias is not None else np.zeros(weight.shape[1], np.float32))
            out.append(("linear", weight, bias))
        elif isinstance(module, nn.Tanh):
            out.append(("tanh", None, None))
        elif isinstance(module, nn.ReLU):
            out.append(("relu", None, None))
        else:
            raise ValueError(f"{who}: layer {type(module).__name__} is not supported (Linear, "
                             f"Tanh and ReLU are)")
    return out


class MLPActor:
    """The deterministic action of an SB3 PPO or SAC MLP policy (module docstring).

    Args:
        policy: ``model.policy`` of a loaded SB3 model.
        action_space: the model's ``Box`` action space.
    """

    def __init__(self, policy: Any, action_space: spaces.Space[Any]) -> None:
        from stable_baselines3.common.policies import ActorCriticPolicy
        from stable_baselines3.common.torch_layers import FlattenExtractor
        from stable_baselines3.sac.policies import SACPolicy

        who = type(policy).__name__
        if not (isinstance(action_space, spaces.Box) and len(action_space.shape) == 1):
            raise ValueError(f"{who}: the action space must be a 1-D Box, got {action_space}")
        self.low = action_space.low.astype(np.float32)
        self.high = action_space.high.astype(np.float32)
        if isinstance(policy, SACPolicy):
            extractor = policy.actor.features_extractor
            self.layers = (_layers(policy.actor.latent_pi, who)
                           + _layers(policy.actor.mu, who))
            self.squash = True
        elif isinstance(policy, ActorCriticPolicy):
            if policy.squash_output:
                raise ValueError(f"{who}: a squashed PPO output (use_sde with "
                                 f"squash_output=True) is not supported")
            extractor = policy.pi_features_extractor
            self.layers = (_layers(policy.mlp_extractor.policy_net, who)
                           + _layers(policy.action_net, who))
            self.squash = False
        else:
            raise ValueError(f"policy {who} is not supported (PPO's ActorCriticPolicy and "
                             f"SAC's SACPolicy are)")
        if not isinstance(extractor, FlattenExtractor):
            raise ValueError(f"{who}: feature extractor {type(extractor).__name__} is not "
                             f"supported (FlattenExtractor is)")

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Deterministic actions (N, A) float32 for normalised observations (N, D)."""
        h = np.ascontiguousarray(observations, dtype=np.float32)
        if h.ndim != 2:
            raise ValueError(f"observations must have shape (N, D), got {h.shape}")
        for kind, weight, bias in self.layers:
            if kind == "linear":
                assert weight is not None and bias is not None
                out = np.empty((h.shape[0], weight.shape[1]), dtype=np.float32)
                _linear(h, weight, bias, out)
                h = out
            elif kind == "tanh":
                h = np.tanh(h)
            else:
                h = np.maximum(h, np.float32(0.0))
        if self.squash:  # SAC: tanh, then predict's unscale_action to the space
            h = np.tanh(h)
            h = self.low + (np.float32(0.5) * (h + np.float32(1.0))) * (self.high - self.low)
            return h.astype(np.float32)
        return np.clip(h, self.low, self.high).astype(np.float32)


@njit(cache=True)
def _linear(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = bias + x[i, 0] weight[0] + x[i, 1] weight[1] + ...`` in float32, summed
    in that order for every row (so row i does not depend on the other rows)."""
    n, k_in = x.shape
    m = weight.shape[1]
    for i in range(n):
        for j in range(m):
            out[i, j] = bias[j]
        for k in range(k_in):
            xik = x[i, k]
            for j in range(m):
                out[i, j] += xik * weight[k, j]
