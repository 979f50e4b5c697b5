"""A pointer-style MaskablePPO policy over the per-cell feature table (obs_mode "cells").

One small MLP, shared by every cell, embeds each row of the (J, F) table; a linear head turns
each embedding into that cell's logit (so the action distribution is over cells, whatever C, and
the network is the same for every cell: what a target chosen among J cells asks for), and the
value is an MLP of the mean- and max-pooled embeddings. sb3-contrib's mask sets the logits of
forbidden cells to -1e8.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch as th
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["CellEncoder", "PointerHeads", "CellPointerPolicy"]


class CellEncoder(BaseFeaturesExtractor):
    """(B, J, F) -> (B, J * H): the shared per-cell MLP's embedding of every cell, flattened."""

    def __init__(self, observation_space: gym.spaces.Box, hidden: int = 64) -> None:
        n_cells, n_features = observation_space.shape
        super().__init__(observation_space, n_cells * hidden)
        self.n_cells, self.hidden = int(n_cells), int(hidden)
        self.net = nn.Sequential(nn.Linear(n_features, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return self.net(obs).flatten(1)


class PointerHeads(nn.Module):
    """SB3's mlp_extractor slot: per-cell logits for the actor, pooled embeddings through an MLP for the critic."""

    def __init__(self, n_cells: int, hidden: int, value_hidden: int = 64) -> None:
        super().__init__()
        self.n_cells, self.hidden = n_cells, hidden
        self.logit = nn.Linear(hidden, 1)
        self.value = nn.Sequential(nn.Linear(2 * hidden, value_hidden), nn.ReLU())
        self.latent_dim_pi = n_cells
        self.latent_dim_vf = value_hidden

    def _cells(self, features: th.Tensor) -> th.Tensor:
        return features.view(features.shape[0], self.n_cells, self.hidden)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.logit(self._cells(features)).squeeze(-1)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        h = self._cells(features)
        return self.value(th.cat([h.mean(dim=1), h.amax(dim=1)], dim=1))

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)


class CellPointerPolicy(MaskableActorCriticPolicy):
    """MaskableActorCriticPolicy whose logits are `PointerHeads`' per-cell scores (no dense action layer)."""

    def __init__(self, observation_space: gym.spaces.Box, action_space: gym.spaces.Discrete, lr_schedule: Any,
                 hidden: int = 64, value_hidden: int = 64, **kwargs: Any) -> None:
        self._hidden, self._value_hidden = int(hidden), int(value_hidden)
        kwargs.setdefault("features_extractor_class", CellEncoder)
        kwargs.setdefault("features_extractor_kwargs", {"hidden": self._hidden})
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = PointerHeads(int(self.observation_space.shape[0]), self._hidden, self._value_hidden)

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = nn.Identity()              # the logits are the heads' per-cell scores
        nn.init.orthogonal_(self.mlp_extractor.logit.weight, gain=0.01)
        nn.init.zeros_(self.mlp_extractor.logit.bias)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)
