"""The network kinds of MLDRL ("mlp", "cnn") behind one set of pure functions: codec, init, forward.

Everything that learns (meta.py, value.py, trainer.py) calls `forward(params, codec_t, code)`;
`codec_t` (the codec's `tensors`) says which network it is: the paper's MLP with its folded first
layer (mlp_policy.py, `ObsCodec`) or the CNN over the grid observation (cnn_policy.py, `GridCodec`). For the
MLP every function here is exactly the call it replaces (same operations, same numbers).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import torch
from torch import Tensor
from torch.func import vmap

from ..training.grid_conv import check_network
from .cnn_policy import GridCodec, cnn, grouped_cnn, init_cnn
from .mlp_policy import ObsCodec, Params, grouped_mlp, grouped_weights, init_mlp, mlp_dense, prepare

__all__ = ["Codec", "make_codec", "obs_mode_of", "init_net", "forward", "forward_prepared", "forward_obs",
           "grouped_policy"]

Codec = ObsCodec | GridCodec


def make_codec(network: str, obs_dim: int, params) -> Codec:
    """The codec of the single-UAV observation `network` acts on ("mlp": paper, "cnn": grid)."""
    if check_network(network, "network") == "mlp":
        return ObsCodec.paper(obs_dim, params)
    codec = GridCodec.of(params)
    if int(obs_dim) != codec.obs_dim:
        raise ValueError(f"the CNN acts on the {codec.shape} grid observation ({codec.obs_dim} numbers), got "
                         f"observations of {obs_dim} numbers")
    return codec


def obs_mode_of(network: str) -> str:
    """The observation mode (`uavbench.core.observe`) a network kind acts on."""
    return "grid" if check_network(network, "network") == "cnn" else "paper"


def _is_cnn(codec_t: dict[str, Any]) -> bool:
    return codec_t.get("net") == "cnn"


def init_net(codec: Codec, hidden: int, conv_channels: Sequence[int], out_dim: int, out_gain: float, *,
             gen: torch.Generator, dtype: torch.dtype, device: torch.device | str) -> Params:
    """Initial parameters of the codec's network with `out_dim` outputs (orthogonal, head gain `out_gain`)."""
    if isinstance(codec, GridCodec):
        return init_cnn(codec.shape, conv_channels, hidden, out_dim, out_gain, gen=gen, dtype=dtype, device=device)
    return init_mlp(codec.obs_dim, hidden, out_dim, out_gain, gen=gen, dtype=dtype, device=device)


def forward_prepared(prepared: Params, codec_t: dict[str, Any], code: Tensor) -> Tensor:
    """Network output on codes from parameters already `prepare`d (folded) for the codec."""
    if _is_cnn(codec_t):
        return cnn(prepared, codec_t["grid"], code)
    return mlp_dense(prepared, code)


def forward(params: Params, codec_t: dict[str, Any], code: Tensor) -> Tensor:
    """Network output on codes (for the MLP: `network.mlp`, the folded first layer)."""
    return forward_prepared(prepare(params, codec_t), codec_t, code)


def forward_obs(params: Params, codec: Codec, obs: Tensor) -> Tensor:
    """Network output on raw single-UAV observations (B, *obs_shape), unfolded parameters (what `act` uses)."""
    if isinstance(codec, GridCodec):
        return cnn(params, codec.shape, obs.reshape(obs.shape[0], -1))
    return mlp_dense(params, obs)


def grouped_policy(stacked: Params, codec_t: dict[str, Any], n_groups: int) -> Callable[[Tensor], Tensor]:
    """codes (B, code_dim) -> logits, parameters (G, ...) per group of B / G consecutive copies, one batched
    forward per call (batched matmuls for the MLP, a vmapped CNN)."""
    if _is_cnn(codec_t):
        shape = codec_t["grid"]

        def policy(x: Tensor) -> Tensor:
            out = grouped_cnn(stacked, shape, x.reshape(n_groups, -1, x.shape[-1]))
            return out.reshape(-1, out.shape[-1])

        return policy
    gw = grouped_weights(vmap(lambda th: prepare(th, codec_t))(stacked))

    def policy(x: Tensor) -> Tensor:
        out = grouped_mlp(gw, x.reshape(n_groups, -1, x.shape[-1]))
        return out.reshape(-1, out.shape[-1])

    return policy
