"""`GridCNN`: the SB3 features extractor of the `network = "cnn"` baselines, over the grid observation.

The conv stack of `uavbench.agents.training.grid_conv`, the one MLDRL's CNN uses: 3 x 3 convolutions with
padding 1 and tanh, strides 2, 2, then 1, flattened (800 features on a 20 x 20 grid). The policy's
`net_arch` layers and heads sit on top of it, as they sit on the observation for the MLP.
"""

from __future__ import annotations

from typing import Sequence

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from ..training.grid_conv import CONV_CHANNELS, KERNEL, PADDING, conv_features, conv_layers

__all__ = ["GridCNN"]


class GridCNN(BaseFeaturesExtractor):
    """Features = the flattened output of the shared conv stack over a (6, C, C) grid observation."""

    def __init__(self, observation_space: spaces.Box, channels: Sequence[int] = CONV_CHANNELS) -> None:
        shape = tuple(observation_space.shape)
        if len(shape) != 3:
            raise ValueError(f"GridCNN acts on the (6, C, C) grid observation (obs_mode='grid'), got an observation "
                             f"space of shape {shape}")
        super().__init__(observation_space, conv_features(shape, channels))
        layers: list[th.nn.Module] = []
        for c_in, c_out, stride, _ in conv_layers(shape, channels):
            layers += [th.nn.Conv2d(c_in, c_out, KERNEL, stride=stride, padding=PADDING), th.nn.Tanh()]
        self.cnn = th.nn.Sequential(*layers, th.nn.Flatten())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.cnn(observations)
