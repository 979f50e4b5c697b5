"""Policy-value networks of the native trainer: each maps a controller's inputs to (logits, value).

* `MovePolicy`: the paper's network, an MLP (two hidden layers of 512 tanh units, Table I) over
  the paper observation, four move logits; a separate MLP of the same shape for the value.
* `CellScorer`: the project's own design for the `CellController`. Every candidate cell is
  embedded by a shared MLP of its features; the embeddings are pooled (masked mean and max)
  into a context; each cell's logit is an MLP of its embedding and the context (a Deep-Sets
  pointer: permutation-equivariant, any number of cells, any grid); the value reads the context.

Logits of invalid choices are set to a large negative number, so they are never sampled.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ...core.grid import N_MOVES

__all__ = ["MovePolicy", "CellScorer", "masked_logits", "NEG_INF"]

NEG_INF = -1e9


def masked_logits(logits: Tensor, valid: Tensor) -> Tensor:
    """`logits` with the entries of invalid choices replaced by `NEG_INF`."""
    return logits.masked_fill(~valid, NEG_INF)


def _mlp(sizes: list[int], act: type[nn.Module], out_gain: float) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        lin = nn.Linear(a, b)
        last = i == len(sizes) - 2
        nn.init.orthogonal_(lin.weight, gain=out_gain if last else 2**0.5)
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if not last:
            layers.append(act())
    return nn.Sequential(*layers)


class MovePolicy(nn.Module):
    """The paper's MLP policy (and value) over the paper observation; input {"obs": (n, D), "valid": (n, 4)}."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (512, 512)) -> None:
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.hidden = tuple(int(h) for h in hidden)
        self.pi = _mlp([self.obs_dim, *self.hidden, N_MOVES], nn.Tanh, 0.01)
        self.v = _mlp([self.obs_dim, *self.hidden, 1], nn.Tanh, 1.0)

    def forward(self, inputs: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        x = inputs["obs"]
        return masked_logits(self.pi(x), inputs["valid"]), self.v(x).squeeze(-1)


class CellScorer(nn.Module):
    """Deep-Sets pointer over candidate cells; input {"cells": (n, P, F), "valid": (n, P)} (see module doc)."""

    def __init__(self, n_features: int, width: int = 64, attention: bool = False, heads: int = 4) -> None:
        super().__init__()
        self.n_features = int(n_features)
        self.width = int(width)
        self.attention = bool(attention)
        w = self.width
        self.embed = _mlp([self.n_features, w, w], nn.ReLU, 2**0.5)
        if self.attention:  # one transformer-encoder layer over the candidates (Kool et al.'s encoder, small)
            self.mix = nn.MultiheadAttention(w, heads, batch_first=True)
            self.mix_ff = _mlp([w, 2 * w, w], nn.ReLU, 1.0)
            self.mix_norm1 = nn.LayerNorm(w)
            self.mix_norm2 = nn.LayerNorm(w)
        # the score MLP of [embedding, context]; its first layer split in two, so that the
        # context's share is computed once per decision, not once per cell
        self.score_cell = nn.Linear(w, w)
        self.score_context = nn.Linear(2 * w, w, bias=False)
        self.score_out = nn.Linear(w, 1)
        for lin, gain in ((self.score_cell, 2**0.5), (self.score_context, 2**0.5), (self.score_out, 0.01)):
            nn.init.orthogonal_(lin.weight, gain=gain)
            if lin.bias is not None:
                nn.init.zeros_(lin.bias)
        self.v = _mlp([2 * w + 1, w, 1], nn.ReLU, 1.0)

    def forward(self, inputs: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        cells, valid = inputs["cells"], inputs["valid"]
        h = torch.relu(self.embed(cells))                                   # (n, P, w)
        if self.attention:
            pad = ~valid
            pad = pad & ~pad.all(dim=1, keepdim=True)                        # a row with no valid cell: attend to all
            mixed, _ = self.mix(h, h, h, key_padding_mask=pad, need_weights=False)
            h = self.mix_norm1(h + mixed)
            h = self.mix_norm2(h + self.mix_ff(h))
        mask = valid.unsqueeze(-1).to(h.dtype)
        count = mask.sum(dim=1).clamp_min(1.0)
        mean = (h * mask).sum(dim=1) / count                                # (n, w)
        mx = h.masked_fill(~valid.unsqueeze(-1), -1e4).amax(dim=1)          # (n, w)
        mx = torch.where(valid.any(dim=1, keepdim=True), mx, torch.zeros_like(mx))
        context = torch.cat([mean, mx], dim=-1)                             # (n, 2w)
        hidden = torch.relu(self.score_cell(h) + self.score_context(context).unsqueeze(1))
        logits = self.score_out(hidden).squeeze(-1)                         # (n, P)
        remaining = cells[..., -1].amax(dim=1, keepdim=True)                # remaining time (0 on padding)
        value = self.v(torch.cat([context, remaining], dim=-1)).squeeze(-1)
        return masked_logits(logits, valid), value
