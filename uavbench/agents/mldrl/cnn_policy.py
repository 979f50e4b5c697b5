"""The CNN over the grid observation as pure functions of a dict of tensors (for torch.func).

The conv stack of `uavbench.agents.training.grid_conv` (3 x 3 convolutions, padding 1, tanh; strides 2, 2,
then 1), flattened, one dense tanh layer of `hidden` units and a linear head (4 logits for the policy,
1 for the value). Parameters: "conv<k>_w" (out, in, 3, 3), "conv<k>_b" for k = 1, 2, ...;
"fc_w" (hidden, features), "fc_b"; "out_w" (out, hidden), "out_b". The parameters determine the
network (the strides follow from the number of conv layers), so adapted parameters can be a
differentiable function of the meta-parameters exactly as for the MLP.

The networks take *codes*: the (6, C, C) grid flattened to 6 C^2 numbers (`GridCodec`), so that
the rollouts, the task batches and the value fit store states as they do for the MLP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor
from torch.func import vmap

from ..training.grid_conv import KERNEL, PADDING, conv_features, conv_layers, conv_strides
from .mlp_policy import Params, orthogonal

__all__ = ["GridCodec", "init_cnn", "cnn", "grouped_cnn"]


@dataclass(frozen=True)
class GridCodec:
    """Grid observations (B, 6, C, C) <-> codes (B, 6 C^2): the grid flattened, channels first."""

    shape: tuple[int, int, int]
    """(channels, C, C) of one observation."""

    @classmethod
    def of(cls, params) -> "GridCodec":
        """The codec of the single-UAV grid observation of a task with system parameters `params`."""
        from ...core.observe import GRID_CHANNELS

        c = int(params.cells_per_side)
        return cls((len(GRID_CHANNELS), c, c))

    @property
    def obs_dim(self) -> int:
        return int(np.prod(self.shape))

    @property
    def code_dim(self) -> int:
        return self.obs_dim

    def encode(self, obs: NDArray[np.float32], check: bool = True) -> NDArray[np.float32]:
        """(B, 6, C, C) grid observations -> (B, 6 C^2) codes (`check` is for ObsCodec's signature)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 4 or obs.shape[1:] != self.shape:
            raise ValueError(f"observations must have shape (B, {', '.join(map(str, self.shape))}) (the grid "
                             f"observation, obs_mode='grid'), got {obs.shape}")
        return obs.reshape(len(obs), -1).copy()

    def decode(self, code: NDArray[np.float32]) -> NDArray[np.float32]:
        """The observations back from `encode`'s codes."""
        return np.asarray(code, dtype=np.float32).reshape(len(code), *self.shape).copy()

    def tensors(self, device, dtype) -> dict[str, Any]:
        """The constants the network functions read: the kind and the grid shape (no folding)."""
        return {"net": "cnn", "grid": self.shape, "split": None, "centres": None}


def init_cnn(shape: Sequence[int], channels: Sequence[int], hidden: int, out_dim: int, out_gain: float, *,
             gen: torch.Generator, dtype: torch.dtype = torch.float32,
             device: str | torch.device = "cpu") -> Params:
    """Orthogonal initialisation (gain sqrt(2) for the conv and dense layers, `out_gain` for the head), zero biases.

    A conv kernel is initialised as an orthogonal (out, in * 3 * 3) matrix, as CleanRL's Atari agents do.
    """
    params: Params = {}
    for k, (c_in, c_out, _, _) in enumerate(conv_layers(shape, channels), start=1):
        w = orthogonal(c_out, c_in * KERNEL * KERNEL, math.sqrt(2.0), gen, dtype)
        params[f"conv{k}_w"] = w.reshape(c_out, c_in, KERNEL, KERNEL).to(device)
        params[f"conv{k}_b"] = torch.zeros(c_out, dtype=dtype, device=device)
    params["fc_w"] = orthogonal(hidden, conv_features(shape, channels), math.sqrt(2.0), gen, dtype).to(device)
    params["fc_b"] = torch.zeros(hidden, dtype=dtype, device=device)
    params["out_w"] = orthogonal(out_dim, hidden, out_gain, gen, dtype).to(device)
    params["out_b"] = torch.zeros(out_dim, dtype=dtype, device=device)
    return params


def _n_conv(params: Params) -> int:
    return sum(1 for k in params if k.startswith("conv") and k.endswith("_w"))


def cnn(params: Params, shape: Sequence[int], code: Tensor) -> Tensor:
    """Network output on (..., 6 C^2) codes -> (..., out)."""
    lead = code.shape[:-1]
    h = code.reshape(-1, *shape)
    for k, stride in enumerate(conv_strides(_n_conv(params)), start=1):
        h = torch.tanh(F.conv2d(h, params[f"conv{k}_w"], params[f"conv{k}_b"], stride=stride, padding=PADDING))
    h = torch.tanh(h.flatten(1) @ params["fc_w"].T + params["fc_b"])
    out = h @ params["out_w"].T + params["out_b"]
    return out.reshape(*lead, out.shape[-1])


def grouped_cnn(stacked: Params, shape: Sequence[int], x: Tensor) -> Tensor:
    """`cnn` with one parameter set per group: x (G, R, 6 C^2) -> (G, R, out), one vmapped call."""
    return vmap(lambda th, xx: cnn(th, shape, xx))(stacked, x)
