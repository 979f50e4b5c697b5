"""Training the router and decoding its sweeps: imitation, POMO, multi-start decoding, active search.

Imitation (`imitate_router`): teacher forcing on OR-Tools tours of the training maps, on their
eight symmetric images and many rotations of each tour. POMO (`train_router`, Kwon et al. 2020):
per map, P sweeps are sampled from P distinct start cells; each sweep's advantage is the mean
length of the map's P sweeps minus its own (a shared baseline, no critic), and REINFORCE raises
the log-probability of the sweeps shorter than their siblings'. Inference (`decode_sweep`): greedy
decoding from every start cell on each of the eight symmetric images of the map, the shortest
sweep kept; `search_sweep` adds an active search on the map. All read only the maps' occupied
cells, never the simulator: a sweep's length is the move count of its legs, which is how long the
simulator takes to fly it (tests/agents/test_router.py checks it against a flown lap).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import torch
from numpy.typing import NDArray

from .model import RouterNet
from .sweeps import TrainingMaps, cell_coords, sweep_lengths, symmetries

__all__ = ["RouterTrainConfig", "train_router", "teacher_sweeps", "tour_teacher", "imitate_router", "decode_sweep",
           "search_sweep"]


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
    teacher_s: float = 0.0
    """Seconds spent computing the teacher's tours (imitation only; included in `wall_s`)."""

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"updates": self.updates, "wall_s": self.wall_s, "check_moves": self.check_moves,
                               "train_moves": self.train_moves}
        if self.teacher_s:
            out["teacher_s"] = self.teacher_s
        return out


def _curve_point(history: TrainHistory, update: int, t0: float, net: RouterNet, checks: list[NDArray[np.int64]],
                 cells_per_side: int, recent: list[float], on_check: Callable[[int], None] | None) -> float:
    """Append one point of the learning curve; returns the clock origin moved past `on_check`'s time."""
    history.updates.append(update)
    history.wall_s.append(round(time.perf_counter() - t0, 2))
    history.check_moves.append(float(np.mean([decode_sweep(net, cs, cells_per_side, augment=False)[1]
                                              for cs in checks])))
    history.train_moves.append(float(np.mean(recent)))
    if on_check is not None:
        paused = time.perf_counter()
        on_check(update)
        t0 += time.perf_counter() - paused
    return t0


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
            t0 = _curve_point(history, update, t0, net, checks, cells_per_side, recent, on_check)
            recent = []
        if on_update is not None:
            on_update(update, config.updates)
    return history


def teacher_sweeps(cell_sets: list[NDArray[np.int64]], cells_per_side: int, *, solution_limit: int = 20,
                   polish_kicks: int = 100) -> list[NDArray[np.int64]]:
    """A short tour of each sorted cell set (tasks.tsp.solve_tour), as indices into it: the imitation's teacher
    (`tour_teacher(cells_per_side)` is the same, one map at a time).

    By default a cheaper search than the `tour` reference's (20 OR-Tools solutions, 100 polish
    kicks: about 0.3 s a map instead of 3 s on paper-v0, its tours within 1 % of the reference's).
    """
    from ...tasks.tsp import solve_tour

    out = []
    for cells in cell_sets:
        cells = np.asarray(cells, dtype=np.int64)
        index = {int(v): k for k, v in enumerate(cells)}
        tour = solve_tour(cells, cells_per_side, solution_limit=solution_limit, polish_kicks=polish_kicks)
        out.append(np.array([index[int(v)] for v in tour.cells], dtype=np.int64))
    return out


def tour_teacher(cells_per_side: int, **solver) -> Callable[[NDArray[np.int64]], NDArray[np.int64]]:
    """The teacher of `teacher_sweeps` as a function of one sorted cell set (imitate_router asks it lazily)."""
    return lambda cells: teacher_sweeps([cells], cells_per_side, **solver)[0]


def imitate_router(net: RouterNet, cell_sets: list[NDArray[np.int64]],
                   teacher: "list[NDArray[np.int64]] | Callable[[NDArray[np.int64]], NDArray[np.int64]]",
                   cells_per_side: int, *, updates: int, rotations: int = 32, lr: float = 3e-4, grad_clip: float = 1.0,
                   eval_every: int = 50, seed: int = 0, check_sets: list[NDArray[np.int64]] | None = None,
                   on_update: Callable[[int, int], None] | None = None,
                   on_check: Callable[[int], None] | None = None) -> TrainHistory:
    """Teacher forcing on a teacher's sweeps: `teacher[i]` (or `teacher(cell_sets[i])`, asked only for the
    maps drawn) is an order of indices into `cell_sets[i]`.

    Each update takes one training map on its eight symmetric images and `rotations` of its
    teacher sweep (random start cells, half of them flown backwards: the same closed sweep), and
    raises the log-probability of every next cell; the learning rate falls linearly to 0. The
    history's `train_moves` is the mean negative log-likelihood per step, `teacher_s` the time
    spent asking the teacher.
    """
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    sets = [np.asarray(cs, dtype=np.int64) for cs in cell_sets]
    picks = rng.integers(len(sets), size=updates)
    orders: dict[int, NDArray[np.int64]] = {}
    history = TrainHistory()

    def order_of(i: int) -> NDArray[np.int64]:
        if i not in orders:
            t = time.perf_counter()
            order = np.asarray(teacher(sets[i]) if callable(teacher) else teacher[i], dtype=np.int64)
            history.teacher_s += time.perf_counter() - t
            if sorted(order.tolist()) != list(range(sets[i].size)):
                raise ValueError(f"training map {i}: its teacher sweep must visit each of its cells once")
            orders[i] = order
        return orders[i]

    if not callable(teacher) and len(teacher) != len(sets):
        raise ValueError(f"{len(sets)} training maps but {len(teacher)} teacher sweeps")
    checks = list(check_sets if check_sets is not None else sets[:4])
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(opt, lambda k: 1.0 - k / max(updates, 1))
    norm = float(cells_per_side - 1)
    t0 = time.perf_counter()
    recent: list[float] = []
    for update, i in enumerate(picks.tolist(), start=1):
        order = order_of(i)
        g = sets[i].size
        p = min(rotations, g)
        shifts = rng.choice(g, size=p, replace=False)
        backwards = rng.random(p) < 0.5
        rows = [np.roll(order[::-1] if back else order, -int(k)) for k, back in zip(shifts, backwards)]
        images = symmetries(torch.as_tensor(cell_coords(sets[i], cells_per_side)), cells_per_side)   # (8, G, 2)
        forced = torch.as_tensor(np.stack(rows)).unsqueeze(0).expand(images.shape[0], p, g)
        net.train()
        _, logp = net.rollout(images.float() / norm, forced[..., 0], greedy=False, forced=forced)
        loss = -(logp / max(g - 1, 1)).mean()
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), grad_clip)
        opt.step()
        schedule.step()
        recent.append(float(loss.detach()))
        if update % eval_every == 0 or update == updates:
            t0 = _curve_point(history, update, t0, net, checks, cells_per_side, recent, on_check)
            recent = []
        if on_update is not None:
            on_update(update, updates)
    history.teacher_s = round(history.teacher_s, 1)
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
    sample, the tuned copy's greedy sweep and `net`'s own greedy sweep from every start (decode_sweep),
    so it is never longer than decode_sweep. `net` itself is left as it was; only the map is read,
    never the simulator. `updates=0` is decode_sweep. `max_starts` bounds the starts per image of
    the sampled sweeps.
    """
    cells = np.asarray(cells, dtype=np.int64)
    best_order, best_len = decode_sweep(net, cells, cells_per_side)      # every start: search can only shorten it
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
    order, length = decode_sweep(tuned, cells, cells_per_side)
    if length < best_len:
        best_order, best_len = order, length
    return best_order, best_len
