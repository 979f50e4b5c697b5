"""The value function V(s) for GAE: the policy's network (MLP or CNN) with a scalar head, fitted by Adam."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from .policy_kinds import forward, forward_prepared
from .mlp_policy import Params, init_mlp, prepare

__all__ = ["ValueFunction"]


class ValueFunction:
    """V(s) on encoded observations; `fit` regresses it on returns with Adam (squared error)."""

    def __init__(self, in_dim: int, hidden: int, codec_t: dict[str, Tensor], *, lr: float, epochs: int,
                 minibatch: int, gen: torch.Generator, dtype: torch.dtype, device: torch.device,
                 initial: Params | None = None) -> None:
        """`initial`: the initial parameters (the trainer's `nets.init_net`); default the MLP of `in_dim` inputs."""
        self.codec_t = codec_t
        if initial is None:
            initial = init_mlp(in_dim, hidden, 1, 1.0, gen=gen, dtype=dtype, device=device)
        self.params: Params = {k: v.requires_grad_(True) for k, v in initial.items()}
        self.opt = torch.optim.Adam(list(self.params.values()), lr=lr)
        self.epochs, self.minibatch, self.gen = epochs, minibatch, gen
        self.dtype, self.device = dtype, device

    def __call__(self, code: np.ndarray, chunk: int | None = None) -> np.ndarray:
        """V of (n, code_dim) observation codes, as a float32 NumPy array (n,), `chunk` states at a time
        (default 65,536; 4,096 for the CNN, whose activations are 16 C^2 numbers per state)."""
        if chunk is None:
            chunk = 4096 if self.codec_t.get("net") == "cnn" else 65536
        out = np.empty(len(code), dtype=np.float32)
        with torch.no_grad():
            prep = prepare(self.params, self.codec_t)
            for a in range(0, len(code), chunk):
                x = torch.from_numpy(code[a:a + chunk]).to(self.device, self.dtype)
                out[a:a + chunk] = forward_prepared(prep, self.codec_t, x)[:, 0].float().cpu().numpy()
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
                v = forward(self.params, self.codec_t, x_all[idx])[:, 0]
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
