"""POMO training of the router and its inference: multi-start decoding over the eight grid symmetries.

Training (Kwon et al. 2020): per map, P sweeps are sampled from P distinct start cells; each
sweep's advantage is the mean length of the map's P sweeps minus its own (a shared baseline, no
critic), and REINFORCE raises the log-probability of the sweeps shorter than their siblings'.
Inference: greedy decoding from every start cell on each of the eight symmetric images of the
map, the shortest sweep kept. Both read only the map's occupied cells (the map the agent is given),
never the simulator: a sweep's length is the move count of its legs, which is how long the
simulator takes to fly it (tests/agents/test_router.py checks it against a flown lap).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch
from numpy.typing import NDArray

from .model import RouterNet
from .sweeps import TrainingMaps, cell_coords, sweep_lengths, symmetries

__all__ = ["RouterTrainConfig", "train_router", "decode_sweep", "search_sweep"]


@dataclass(frozen=True)
class RouterTrainConfig:
    """What one training run does (the agent's presets per tier set these)."""

    updates: int = 400
    """Gradient steps."""
    maps_per_update: int = 16
    """Maps per batch."""
    starts: int = 32
    """POMO starts per map (at most its cell count)."""
    lr: float = 3e-4
    jitter: float = 0.1
    grad_clip: float = 1.0
    eval_every: int = 50
    """Updates between two greedy checks on the held-out check maps (the learning curve's points)."""


@dataclass
class TrainHistory:
    """The learning curve: updates, wall seconds and mean greedy sweep length on the check maps."""

    updates: list[int] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)
    check_moves: list[float] = field(default_factory=list)
    train_moves: list[float] = field(default_factory=list)

    def as_dict(self) -> dict[str, list]:
        return {"updates": self.updates, "wall_s": self.wall_s, "check_moves": self.check_moves,
                "train_moves": self.train_moves}


def _starts(n_maps: int, g: int, p: int, gen: torch.Generator) -> torch.Tensor:
    return torch.stack([torch.randperm(g, generator=gen)[:p] for _ in range(n_maps)])


def train_router(net: RouterNet, cell_sets: list[NDArray[np.int64]], cells_per_side: int, config: RouterTrainConfig,
                 *, seed: int = 0, check_sets: list[NDArray[np.int64]] | None = None,
                 on_update: Callable[[int, int], None] | None = None,
                 on_check: Callable[[int], None] | None = None) -> TrainHistory:
    """Train `net` in place on maps drawn from `cell_sets`; `check_sets` (default: the first 4 of them) give the curve.

    `on_update(update, total)` is called after every update (a progress bar), `on_check(update)` at every
    curve point (an experiment's own scoring; its time is not counted in `wall_s`).
    """
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    maps = TrainingMaps(cell_sets, cells_per_side, jitter=config.jitter, seed=seed)
    checks = list(check_sets if check_sets is not None else cell_sets[:4])
    opt = torch.optim.Adam(net.parameters(), lr=config.lr)
    history = TrainHistory()
    norm = float(cells_per_side - 1)
    t0 = time.perf_counter()
    recent: list[float] = []
    for update in range(1, config.updates + 1):
        xy = maps.batch(config.maps_per_update)
        g = xy.shape[1]
        p = min(config.starts, g)
        net.train()
        tours, logp = net.rollout(xy.float() / norm, _starts(xy.shape[0], g, p, gen), greedy=False, generator=gen)
        lengths = sweep_lengths(xy, tours).float()
        advantage = lengths.mean(dim=1, keepdim=True) - lengths
        loss = -(advantage / g * logp).mean()
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), config.grad_clip)
        opt.step()
        recent.append(float(lengths.mean()))
        if update % config.eval_every == 0 or update == config.updates:
            history.updates.append(update)
            history.wall_s.append(round(time.perf_counter() - t0, 2))
            history.check_moves.append(float(np.mean([decode_sweep(net, s, cells_per_side, augment=False)[1]
                                                      for s in checks])))
            history.train_moves.append(float(np.mean(recent)))
            recent = []
            if on_check is not None:
                paused = time.perf_counter()
                on_check(update)
                t0 += time.perf_counter() - paused
        if on_update is not None:
            on_update(update, config.updates)
    return history


@torch.no_grad()
def decode_sweep(net: RouterNet, cells: NDArray[np.int64], cells_per_side: int, *, augment: bool = True,
                 max_starts: int | None = None) -> tuple[NDArray[np.int64], int]:
    """The router's sweep of `cells` (greedy from every start cell, on all 8 images when `augment`): (order, moves)."""
    cells = np.asarray(cells, dtype=np.int64)
    g = cells.size
    if g == 0:
        raise ValueError("the router has no cell to sweep: the map has no occupied cell")
    net.eval()
    xy = torch.as_tensor(cell_coords(cells, cells_per_side))
    images = symmetries(xy, cells_per_side) if augment else xy.unsqueeze(0)        # (A, G, 2)
    p = g if max_starts is None else min(g, max_starts)
    starts = torch.arange(p).unsqueeze(0).expand(images.shape[0], p)
    tours, _ = net.rollout(images.float() / float(cells_per_side - 1), starts, greedy=True)
    lengths = sweep_lengths(xy.unsqueeze(0).expand_as(images), tours)              # lengths on the true map
    best = int(torch.argmin(lengths.flatten()))
    order = tours.flatten(0, 1)[best].numpy()
    return cells[order], int(lengths.flatten()[best])


def search_sweep(net: RouterNet, cells: NDArray[np.int64], cells_per_side: int, *, updates: int,
                 lr: float = 1e-4, seed: int = 0, max_starts: int | None = None) -> tuple[NDArray[np.int64], int]:
    """Active search (Bello et al. 2016, with POMO's baseline): tune a copy of `net` on this one map.

    Every update samples one sweep per (symmetric image, start cell) of the map, keeps the shortest
    sweep seen so far and takes a POMO step on a copy of the network (per image, each sweep's
    advantage is its siblings' mean length minus its own). The result is the shorter of that best
    sample and the tuned copy's greedy sweep (decode_sweep). `net` itself is left as it was; only the
    map is read, never the simulator. `updates=0` is decode_sweep.
    """
    cells = np.asarray(cells, dtype=np.int64)
    best_order, best_len = decode_sweep(net, cells, cells_per_side, max_starts=max_starts)
    if updates <= 0 or cells.size < 4:
        return best_order, best_len
    tuned = copy.deepcopy(net)
    tuned.train()
    opt = torch.optim.Adam(tuned.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    xy = torch.as_tensor(cell_coords(cells, cells_per_side))
    images = symmetries(xy, cells_per_side)                                         # (8, G, 2)
    g = cells.size
    p = g if max_starts is None else min(g, max_starts)
    norm = float(cells_per_side - 1)
    true_xy = xy.unsqueeze(0).expand_as(images)
    for _ in range(updates):
        starts = _starts(images.shape[0], g, p, gen)
        tours, logp = tuned.rollout(images.float() / norm, starts, greedy=False, generator=gen)
        lengths = sweep_lengths(true_xy, tours).float()
        k = int(torch.argmin(lengths.flatten()))
        if int(lengths.flatten()[k]) < best_len:
            best_len, best_order = int(lengths.flatten()[k]), cells[tours.flatten(0, 1)[k].numpy()]
        advantage = lengths.mean(dim=1, keepdim=True) - lengths
        loss = -(advantage / g * logp).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    order, length = decode_sweep(tuned, cells, cells_per_side, max_starts=max_starts)
    if length < best_len:
        best_order, best_len = order, length
    return best_order, best_len
