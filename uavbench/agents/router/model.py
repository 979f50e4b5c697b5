"""The router's network: an attention encoder over the cells to visit and a pointer decoder of the sweep.

The encoder (Kool et al. 2019) embeds every cell from its normalised (col, row) and runs a few
self-attention layers; the decoder builds a closed sweep one cell at a time, its query made of the
sweep's first cell, the last cell visited and the graph mean, attending over the cells not yet
visited (a multi-head glimpse, then one-head logits clipped by `tanh`). POMO (Kwon et al. 2020)
decodes one sweep from every start cell at once; training compares the starts' lengths.
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["RouterNet"]


class _EncoderLayer(nn.Module):
    """Multi-head self-attention and a feed-forward block, each with a skip and an instance norm."""

    def __init__(self, dim: int, heads: int, hidden: int) -> None:
        super().__init__()
        self.attn = nn.MultiheadAttention(dim, heads, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, dim))
        self.norm1 = nn.InstanceNorm1d(dim, affine=True)
        self.norm2 = nn.InstanceNorm1d(dim, affine=True)

    @staticmethod
    def _norm(norm: nn.InstanceNorm1d, x: torch.Tensor) -> torch.Tensor:
        return norm(x.transpose(1, 2)).transpose(1, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self._norm(self.norm1, x + self.attn(x, x, x, need_weights=False)[0])
        return self._norm(self.norm2, x + self.ff(x))


class RouterNet(nn.Module):
    """Encoder-decoder over G cells; `rollout` decodes one closed sweep per start cell.

    Args:
      dim: embedding width; heads: attention heads; layers: encoder layers; clip: logit clipping C.
      distance_bias: subtract beta x (Manhattan distance from the last cell) from the logits, beta
        learned (from 20 per unit of the normalised grid): a nearest-neighbour prior the network
        corrects, as distance-aware attention does for learned TSP solvers (docs/router.md).
    """

    def __init__(self, dim: int = 128, heads: int = 8, layers: int = 3, clip: float = 10.0,
                 distance_bias: bool = False) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"dim ({dim}) must be a multiple of heads ({heads})")
        self.dim, self.heads, self.clip = dim, heads, clip
        self.embed = nn.Linear(2, dim)
        self.encoder = nn.ModuleList(_EncoderLayer(dim, heads, 4 * dim) for _ in range(layers))
        self.project_nodes = nn.Linear(dim, 3 * dim, bias=False)   # glimpse keys, values, logit keys
        self.project_graph = nn.Linear(dim, dim, bias=False)
        self.project_first = nn.Linear(dim, dim, bias=False)
        self.project_last = nn.Linear(dim, dim, bias=False)
        self.project_out = nn.Linear(dim, dim, bias=False)
        self.distance_bias = bool(distance_bias)
        if self.distance_bias:
            self.log_beta = nn.Parameter(torch.tensor(math.log(20.0)))

    def encode(self, coords: torch.Tensor) -> torch.Tensor:
        """(B, G, 2) normalised coordinates -> (B, G, dim) cell embeddings."""
        x = self.embed(coords)
        for layer in self.encoder:
            x = layer(x)
        return x

    def _heads(self, x: torch.Tensor) -> torch.Tensor:
        b, n, _ = x.shape
        return x.view(b, n, self.heads, self.dim // self.heads).transpose(1, 2)   # (B, H, n, d)

    def rollout(self, coords: torch.Tensor, starts: torch.Tensor, *, greedy: bool,
                generator: torch.Generator | None = None,
                forced: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Decode one sweep per (instance, start): (B, P) start indices -> tours (B, P, G), log-probs (B, P).

        `greedy`: the most likely cell at every step, else a sample (from `generator`). `forced`
        (B, P, G), sweeps starting at `starts`: follow them instead (teacher forcing) and return
        their log-probabilities, for imitation.
        """
        b, g, _ = coords.shape
        p = starts.shape[1]
        if forced is not None and not torch.equal(forced[..., 0], starts):
            raise ValueError("forced sweeps must begin at their start cells")
        emb = self.encode(coords)
        glimpse_k, glimpse_v, logit_k = self.project_nodes(emb).chunk(3, dim=-1)
        gk, gv = self._heads(glimpse_k), self._heads(glimpse_v)                         # (B, H, G, d)
        graph = self.project_graph(emb.mean(dim=1, keepdim=True))                       # (B, 1, dim)
        rows = torch.arange(b).unsqueeze(1).expand(b, p)
        first = self.project_first(emb[rows, starts])                                   # (B, P, dim)
        visited = torch.zeros(b, p, g, dtype=torch.bool)
        visited[rows, torch.arange(p).unsqueeze(0).expand(b, p), starts] = True
        tour = [starts]
        logp = torch.zeros(b, p)
        last = starts
        scale = 1.0 / math.sqrt(self.dim // self.heads)
        if self.distance_bias:
            dist = (coords.unsqueeze(2) - coords.unsqueeze(1)).abs().sum(-1) * self.log_beta.exp()   # (B, G, G)
        for step in range(1, g):
            query = graph + first + self.project_last(emb[rows, last])                   # (B, P, dim)
            q = self._heads(query)                                                       # (B, H, P, d)
            compat = torch.matmul(q, gk.transpose(-1, -2)) * scale                       # (B, H, P, G)
            compat = compat.masked_fill(visited.unsqueeze(1), float("-inf"))
            glimpse = torch.matmul(torch.softmax(compat, dim=-1), gv)                   # (B, H, P, d)
            glimpse = self.project_out(glimpse.transpose(1, 2).reshape(b, p, self.dim))
            logits = torch.matmul(glimpse, logit_k.transpose(-1, -2)) / math.sqrt(self.dim)
            logits = self.clip * torch.tanh(logits)
            if self.distance_bias:
                logits = logits - dist[rows, last]
            logits = logits.masked_fill(visited, float("-inf"))
            log_probs = torch.log_softmax(logits, dim=-1)
            if forced is not None:
                nxt = forced[..., step]
            elif greedy:
                nxt = log_probs.argmax(dim=-1)
            else:
                nxt = torch.multinomial(log_probs.exp().view(b * p, g), 1, generator=generator).view(b, p)
            logp = logp + log_probs.gather(-1, nxt.unsqueeze(-1)).squeeze(-1)
            visited = visited.clone()
            visited.scatter_(-1, nxt.unsqueeze(-1), True)
            tour.append(nxt)
            last = nxt
        return torch.stack(tour, dim=-1), logp
