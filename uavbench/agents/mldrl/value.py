"""The value function V(s) for GAE: the policy's MLP shape with a scalar head, fitted by Adam."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from .network import Params, init_mlp, mlp, mlp_dense, prepare

__all__ = ["ValueFunction"]


class ValueFunction:
    """V(s) on encoded observations; `fit` regresses it on returns with Adam (squared error)."""

    def __init__(self, in_dim: int, hidden: int, codec_t: dict[str, Tensor], *, lr: float, epochs: int,
                 minibatch: int, gen: torch.Generator, dtype: torch.dtype, device: torch.device) -> None:
        self.codec_t = codec_t
        self.params: Params = {k: v.requires_grad_(True) for k, v in
                               init_mlp(in_dim, hidden, 1, 1.0, gen=gen, dtype=dtype, device=device).items()}
        self.opt = torch.optim.Adam(list(self.params.values()), lr=lr)
        self.epochs, self.minibatch, self.gen = epochs, minibatch, gen
        self.dtype, self.device = dtype, device

    def __call__(self, code: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """V of (n, code_dim) observation codes, as a float32 NumPy array (n,)."""
        out = np.empty(len(code), dtype=np.float32)
        with torch.no_grad():
            prep = prepare(self.params, self.codec_t)
            for a in range(0, len(code), chunk):
                x = torch.from_numpy(code[a:a + chunk]).to(self.device, self.dtype)
                out[a:a + chunk] = mlp_dense(prep, x)[:, 0].float().cpu().numpy()
        return out

    def fit(self, code: np.ndarray, returns: np.ndarray) -> float:
        """`epochs` passes of minibatch Adam on 0.5 * (V - R)^2; returns the last minibatch loss."""
        n = len(code)
        x_all = torch.from_numpy(code).to(self.device, self.dtype)
        r_all = torch.from_numpy(returns).to(self.device, self.dtype)
        loss_value = float("nan")
        for _ in range(self.epochs):
            perm = torch.randperm(n, generator=self.gen).to(self.device)
            for a in range(0, n, self.minibatch):
                idx = perm[a:a + self.minibatch]
                v = mlp(self.params, self.codec_t, x_all[idx])[:, 0]
                loss = 0.5 * ((v - r_all[idx]) ** 2).mean()
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                self.opt.step()
                loss_value = float(loss.detach())
        return loss_value

    def state(self) -> dict[str, Tensor]:
        return {k: v.detach() for k, v in self.params.items()}

    def load_state(self, state: dict[str, Tensor]) -> None:
        with torch.no_grad():
            for k, v in self.params.items():
                v.copy_(state[k])
