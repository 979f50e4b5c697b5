"""The policy and value networks as pure functions of a dict of tensors (for torch.func).

Both are the paper's MLP: two hidden layers of `hidden` tanh units over the paper observation,
a categorical head over the 4 actions (policy) or a scalar head (value). Parameters are a plain
`dict[str, Tensor]` ("w1", "b1", "w2", "b2", "w3", "b3"; `w` of shape (out, in)), so adapted
parameters can be a differentiable function of the meta-parameters.

An exact shortcut for the first layer. The paper observation is
`[AoI_i / T (N), (c_j - p) / L (2J), (T - t) / T (1)]`: its 2J offsets are an affine function of
the UAV's position p alone, `offsets = k - (p_x, p_y, p_x, p_y, ...) / L` with `k` the cell centres
over L. So `W1 @ obs + b1 = W1' @ z + b1'` with the code `z = [AoI / T, (T - t) / T, p_x / L, p_y / L]`
(N + 3 numbers instead of N + 2J + 1), `W1' = [W1[:, AoI], W1[:, T - t], -sum_j W1[:, x_j],
-sum_j W1[:, y_j]]` and `b1' = b1 + W1[:, offsets] @ k`. The network keeps the paper's parameters
(W1 over the full observation, what checkpoints hold and `mlp_dense` uses); `ObsCodec` turns
observations into codes and the trainer works on codes: 7x fewer first-layer inputs and 7x less
memory per stored state.
`ObsCodec.identity(obs_dim)` is the plain MLP over any observation (the code is the observation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from ...core.grid import N_MOVES

__all__ = ["ObsCodec", "Params", "orthogonal", "init_mlp", "prepare", "mlp", "mlp_dense", "grouped_weights",
           "grouped_mlp",
           "log_probs", "categorical_kl", "n_params"]

Params = dict[str, Tensor]
N_ACTIONS = N_MOVES


@dataclass(frozen=True)
class ObsCodec:
    """Observation <-> code for observations laid out `[head (n_head) | 2J offsets (x, y per cell) | tail]`.

    The code is `[head, tail, p_x / L, p_y / L]`; with no offsets (J = 0) it is the observation.
    """

    obs_dim: int
    """Length of the observation vector."""
    n_head: int
    """Entries before the offsets block (the N AoI values of the paper observation)."""
    pos_const: NDArray[np.float32]
    """(2, J): x_j / L and y_j / L of the J cell centres, offset_j = const_j - p / L ((2, 0): identity)."""

    @classmethod
    def identity(cls, obs_dim: int) -> "ObsCodec":
        """No factorisation: the code is the observation."""
        return cls(int(obs_dim), int(obs_dim), np.zeros((2, 0), dtype=np.float32))

    @classmethod
    def paper(cls, obs_dim: int, params) -> "ObsCodec":
        """The codec of the single-UAV paper observation of a task with system parameters `params`.

        The layout is the observation spec's (docs/model.md, "State"); `encode` checks the
        observations against it, so a change of the layout fails loudly instead of silently.
        """
        from ...core.grid import cell_centres

        j = params.n_cells
        n = obs_dim - 2 * j - 1
        if n < 1:
            raise ValueError(f"an observation of length {obs_dim} is not the single-UAV paper observation of a "
                             f"{params.cells_per_side} x {params.cells_per_side} grid (N + 2J + 1 with J = {j})")
        const = (cell_centres(params) / params.area_side_m).T.astype(np.float32)  # (2, J)
        return cls(int(obs_dim), n, const)

    @property
    def n_cells(self) -> int:
        return self.pos_const.shape[1]

    @property
    def factored(self) -> bool:
        return self.n_cells > 0

    @property
    def code_dim(self) -> int:
        return self.obs_dim - 2 * self.n_cells + (2 if self.factored else 0)

    def encode(self, obs: NDArray[np.float32], check: bool = True) -> NDArray[np.float32]:
        """(B, obs_dim) observations -> (B, code_dim) codes; `check` verifies the offsets' layout (the
        rollouts check the first observation of every batch of episodes, the layout being static)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"observations must have shape (B, {self.obs_dim}), got {obs.shape}")
        if not self.factored:
            return obs.copy()
        n, j = self.n_head, self.n_cells
        off_x, off_y = obs[:, n:n + 2 * j:2], obs[:, n + 1:n + 2 * j:2]
        # offset_j = const_j - p / L for every cell j: read p / L off cell 0, check all the others.
        px = self.pos_const[0, 0] - off_x[:, 0]
        py = self.pos_const[1, 0] - off_y[:, 0]
        if check and not max(float(np.abs(off_x - (self.pos_const[0] - px[:, None])).max()),
                             float(np.abs(off_y - (self.pos_const[1] - py[:, None])).max())) <= 1e-6:
            raise ValueError("observation offsets do not match the paper observation layout (N AoI, 2J offsets, "
                             "remaining time); use ObsCodec.identity for another observation")
        return np.concatenate([obs[:, :n], obs[:, n + 2 * j:], px[:, None], py[:, None]], axis=1)

    def decode(self, code: NDArray[np.float32]) -> NDArray[np.float32]:
        """The observations back from `encode`'s codes (up to float rounding of the offsets)."""
        code = np.asarray(code, dtype=np.float32)
        if not self.factored:
            return code.copy()
        n, j = self.n_head, self.n_cells
        tail = self.obs_dim - n - 2 * j
        out = np.empty((len(code), self.obs_dim), dtype=np.float32)
        out[:, :n] = code[:, :n]
        out[:, n + 2 * j:] = code[:, n:n + tail]
        out[:, n:n + 2 * j:2] = self.pos_const[0] - code[:, -2:-1]
        out[:, n + 1:n + 2 * j:2] = self.pos_const[1] - code[:, -1:]
        return out

    def tensors(self, device, dtype) -> dict[str, Any]:
        """The codec's constants for `prepare`: the block sizes and the interleaved cell centres (2J,)."""
        if not self.factored:
            return {"split": None, "centres": None}
        n, j = self.n_head, self.n_cells
        centres = np.stack([self.pos_const[0], self.pos_const[1]], axis=1).reshape(-1)  # x0, y0, x1, y1, ...
        return {"split": (n, 2 * j, self.obs_dim - n - 2 * j),
                "centres": torch.as_tensor(centres, device=device, dtype=dtype)}


def orthogonal(rows: int, cols: int, gain: float, gen: torch.Generator, dtype: torch.dtype) -> Tensor:
    """A (rows, cols) orthogonal matrix times `gain`, drawn from `gen` in float64 (MLP and CNN initialisations)."""
    a = torch.randn(max(rows, cols), min(rows, cols), generator=gen, dtype=torch.float64)
    q, r = torch.linalg.qr(a)
    q = q * torch.sign(torch.diagonal(r))
    q = q if rows >= cols else q.T
    return (gain * q[:rows, :cols]).to(dtype)


def init_mlp(in_dim: int, hidden: int, out_dim: int, out_gain: float, *, gen: torch.Generator,
             dtype: torch.dtype = torch.float32, device: str | torch.device = "cpu") -> Params:
    """Orthogonal initialisation (gain sqrt(2) for the hidden layers, `out_gain` for the head), zero biases."""
    shapes = [(hidden, in_dim, math.sqrt(2.0)), (hidden, hidden, math.sqrt(2.0)), (out_dim, hidden, out_gain)]
    params: Params = {}
    for k, (rows, cols, gain) in enumerate(shapes, start=1):
        params[f"w{k}"] = orthogonal(rows, cols, gain, gen, dtype).to(device)
        params[f"b{k}"] = torch.zeros(rows, dtype=dtype, device=device)
    return params


def prepare(params: Params, codec_t: dict[str, Any]) -> Params:
    """The parameters acting on codes: the first layer folded as in the module docstring.

    Written with one `split` of W1 (whose backward is one `cat`) and a reshape-sum over the cells,
    so that differentiating it never materialises more than one W1-sized gradient.
    """
    if codec_t["split"] is None:
        return params
    w1 = params["w1"]
    head, off, tail = torch.split(w1, codec_t["split"], dim=1)
    pos = off.reshape(w1.shape[0], -1, 2).sum(1)  # (H, 2): sum_j W1[:, x_j], sum_j W1[:, y_j]
    return {"w1": torch.cat([head, tail, -pos], 1), "b1": params["b1"] + off @ codec_t["centres"],
            "w2": params["w2"], "b2": params["b2"], "w3": params["w3"], "b3": params["b3"]}


def mlp(params: Params, codec_t: dict[str, Any], code: Tensor) -> Tensor:
    """Network output on codes (the same numbers as `mlp_dense` on the observations)."""
    return mlp_dense(prepare(params, codec_t), code)


def mlp_dense(params: Params, obs: Tensor) -> Tensor:
    """Network output on (..., in) inputs: the plain MLP (on full observations for the paper's parameters)."""
    h = torch.tanh(obs @ params["w1"].T + params["b1"])
    h = torch.tanh(h @ params["w2"].T + params["b2"])
    return h @ params["w3"].T + params["b3"]


def grouped_weights(stacked: Params) -> Params:
    """Stacked (G, ...) parameters laid out for `grouped_mlp`: weights transposed, biases (G, 1, out)."""
    out = {k: stacked[k].transpose(1, 2).contiguous() for k in ("w1", "w2", "w3")}
    out.update({k: stacked[k].unsqueeze(1) for k in ("b1", "b2", "b3")})
    return out


def grouped_mlp(gw: Params, x: Tensor) -> Tensor:
    """`mlp_dense` with one parameter set per group: x (G, R, in) -> (G, R, out), by batched matmuls."""
    h = torch.tanh(torch.baddbmm(gw["b1"], x, gw["w1"]))
    h = torch.tanh(torch.baddbmm(gw["b2"], h, gw["w2"]))
    return torch.baddbmm(gw["b3"], h, gw["w3"])


def log_probs(logits: Tensor, actions: Tensor) -> Tensor:
    """log pi(a | s) of the categorical policy with `logits` (..., A) at integer `actions` (...)."""
    return torch.log_softmax(logits, dim=-1).gather(-1, actions.unsqueeze(-1)).squeeze(-1)


def categorical_kl(logits_p: Tensor, logits_q: Tensor) -> Tensor:
    """KL(p || q) per state of two categorical policies given by logits (..., A)."""
    lp = torch.log_softmax(logits_p, dim=-1)
    lq = torch.log_softmax(logits_q, dim=-1)
    return (lp.exp() * (lp - lq)).sum(-1)


def n_params(params: Params) -> int:
    return sum(p.numel() for p in params.values())
