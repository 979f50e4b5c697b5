"""Short closed tours over grid cells: OR-Tools' routing solver, then a deterministic polish.

`solve_tour(cells, cells_per_side)` returns a cyclic order of the cells whose length in moves
(the sum of the Manhattan distances of its legs) is short:

1. OR-Tools' routing solver (`pywrapcp`, one vehicle) on the Manhattan matrix: first solution
   by `first_solution` (Christofides by default), then guided local search, stopped after
   `solution_limit` solutions (deterministic) or `time_limit_s` (a safety cap; if it is the
   one that stops the search, the result depends on the machine's speed and load, and a
   `RuntimeWarning` says so). The cap is 600 s: the 30 x 30 grid's 232 occupied cells take
   about 25 s for 100 solutions on one loaded core, so the old cap of 30 s was hit under load
   and made the tour's J differ between two runs of the same cell.
2. A polish that can only shorten the tour and is deterministic for a given seed: 2-opt and
   Or-opt (moving a segment of 1-3 cells, either way round) to a local optimum, then
   `polish_kicks` iterated-local-search rounds (a double-bridge kick inside a window of 30
   consecutive cells, local search again, kept if no longer).

Results are cached per (cells, grid, settings) in the process.
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.grid import distance_matrix

__all__ = ["TourSolution", "solve_tour", "tour_length", "local_search"]

_FIRST_SOLUTIONS = ("CHRISTOFIDES", "PATH_CHEAPEST_ARC", "SAVINGS")


@dataclass(frozen=True)
class TourSolution:
    """A closed tour: `order` visits `cells[order[0]], cells[order[1]], ...` and returns."""

    cells: tuple[int, ...]
    """The flat cells the tour visits, in tour order."""
    moves: int
    """Length of the closed tour in moves (sum of the legs' Manhattan distances)."""
    ortools_moves: int
    """Length of OR-Tools' tour before the polish."""


def tour_length(dist: NDArray[np.int64], order: NDArray[np.int64]) -> int:
    """Length of the closed tour `order` under `dist`."""
    return int(dist[order, np.roll(order, -1)].sum())


def _two_opt_move(d: NDArray[np.int64], t: NDArray[np.int64]) -> tuple[NDArray[np.int64], int]:
    """Apply the best improving 2-opt move (reverse t[i+1..j]); return (tour, gain < 0 or 0)."""
    n = t.size
    nxt = np.roll(t, -1)
    edge = d[t, nxt]
    delta = d[t[:, None], t[None, :]] + d[nxt[:, None], nxt[None, :]] - edge[:, None] - edge[None, :]
    delta = np.triu(delta, 2)
    delta[0, n - 1] = 0
    i, j = np.unravel_index(int(np.argmin(delta)), delta.shape)
    if delta[i, j] >= 0:
        return t, 0
    t = t.copy()
    t[i + 1 : j + 1] = t[i + 1 : j + 1][::-1]
    return t, int(delta[i, j])


def _or_opt_move(d: NDArray[np.int64], t: NDArray[np.int64], max_segment: int = 3) -> tuple[NDArray[np.int64], int]:
    """Apply the best improving Or-opt move (a segment of 1..3 cells moved, maybe reversed)."""
    n = t.size
    best_gain, best = 0, None
    u, v = t, np.roll(t, -1)
    edge_uv = d[u, v]
    starts = np.arange(n)
    for length in range(1, max_segment + 1):
        if length >= n - 2:
            break
        first = t[starts]
        last = t[(starts + length - 1) % n]
        before = t[(starts - 1) % n]
        after = t[(starts + length) % n]
        removed = d[before, first] + d[last, after] - d[before, after]
        fwd = d[u[None, :], first[:, None]] + d[last[:, None], v[None, :]] - edge_uv[None, :]
        rev = d[u[None, :], last[:, None]] + d[first[:, None], v[None, :]] - edge_uv[None, :]
        added = np.minimum(fwd, rev)
        offset = (starts[None, :] - (starts[:, None] - 1)) % n      # insertion edge j after s-1
        delta = np.where(offset <= length, np.iinfo(np.int64).max // 4, added - removed[:, None])
        k = int(np.argmin(delta))
        s, j = divmod(k, n)
        if delta[s, j] < best_gain:
            best_gain, best = int(delta[s, j]), (length, s, j, bool(rev[s, j] < fwd[s, j]))
    if best is None:
        return t, 0
    length, s, j, reverse = best
    idx = (s + np.arange(length)) % n
    segment = t[idx][::-1] if reverse else t[idx]
    anchor = t[j]
    rest = np.delete(t, idx)
    pos = int(np.flatnonzero(rest == anchor)[0])
    return np.concatenate([rest[: pos + 1], segment, rest[pos + 1 :]]), best_gain


def local_search(d: NDArray[np.int64], order: ArrayLike) -> NDArray[np.int64]:
    """2-opt and Or-opt (best improvement) until neither improves the closed tour."""
    t = np.asarray(order, dtype=np.int64)
    if t.size < 4:
        return t
    while True:
        t, gain = _two_opt_move(d, t)
        if gain < 0:
            continue
        t, gain = _or_opt_move(d, t)
        if gain < 0:
            continue
        return t


def _polish(d: NDArray[np.int64], order: NDArray[np.int64], kicks: int, seed: int,
            window: int = 30) -> NDArray[np.int64]:
    best = local_search(d, order)
    n = best.size
    if n < 8:
        return best
    best_len = tour_length(d, best)
    rng = np.random.default_rng(seed)
    w = min(window, n - 1)
    for _ in range(kicks):
        rolled = np.roll(best, -int(rng.integers(n)))
        a, b, c = np.sort(rng.choice(np.arange(1, w + 1), 3, replace=False))
        cand = local_search(d, np.concatenate([rolled[:a], rolled[b:c], rolled[a:b], rolled[c:]]))
        cand_len = tour_length(d, cand)
        if cand_len <= best_len:
            best, best_len = cand, cand_len
    return best


def _ortools_order(d: NDArray[np.int64], first_solution: str, solution_limit: int,
                   time_limit_s: float) -> NDArray[np.int64]:
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = d.shape[0]
    manager = pywrapcp.RoutingIndexManager(n, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitMatrix(d.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = getattr(routing_enums_pb2.FirstSolutionStrategy, first_solution)
    search.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    search.solution_limit = int(solution_limit)
    search.time_limit.FromMilliseconds(max(1, int(round(time_limit_s * 1000))))
    started = time.monotonic()
    solution = routing.SolveWithParameters(search)
    if time.monotonic() - started >= 0.98 * time_limit_s:
        warnings.warn(f"OR-Tools stopped at its time cap ({time_limit_s:g} s) before {solution_limit} solutions on "
                      f"{n} cells: this tour depends on the machine's speed (raise time_limit_s)", RuntimeWarning,
                      stacklevel=2)
    if solution is None:
        raise RuntimeError("OR-Tools found no tour (this should not happen for a complete graph)")
    index, order = routing.Start(0), []
    while not routing.IsEnd(index):
        order.append(manager.IndexToNode(index))
        index = solution.Value(routing.NextVar(index))
    return np.asarray(order, dtype=np.int64)


@functools.lru_cache(maxsize=512)
def _solve_cached(cells: tuple[int, ...], cells_per_side: int, first_solution: str, solution_limit: int,
                  time_limit_s: float, polish_kicks: int, seed: int) -> TourSolution:
    arr = np.asarray(cells, dtype=np.int64)
    n = arr.size
    if n <= 3:
        d = distance_matrix(arr, cells_per_side)
        order = np.arange(n)
        moves = tour_length(d, order) if n > 1 else 0
        return TourSolution(tuple(int(c) for c in arr), moves, moves)
    d = distance_matrix(arr, cells_per_side)
    order = _ortools_order(d, first_solution, solution_limit, time_limit_s)
    ortools_moves = tour_length(d, order)
    order = _polish(d, order, polish_kicks, seed)
    if sorted(order.tolist()) != list(range(n)):
        raise AssertionError("tour polish lost a cell: please report this bug")
    return TourSolution(tuple(int(c) for c in arr[order]), tour_length(d, order), ortools_moves)


def solve_tour(
    cells: ArrayLike,
    cells_per_side: int,
    *,
    first_solution: str = "CHRISTOFIDES",
    solution_limit: int = 100,
    time_limit_s: float = 600.0,
    polish_kicks: int = 1000,
    seed: int = 0,
) -> TourSolution:
    """A short closed tour through the distinct flat `cells` of a C x C grid (see module doc)."""
    arr = np.unique(np.asarray(cells, dtype=np.int64))
    if arr.size == 0:
        raise ValueError("a tour needs at least one cell")
    if first_solution not in _FIRST_SOLUTIONS:
        raise ValueError(f"first_solution must be one of {_FIRST_SOLUTIONS}, got {first_solution!r}")
    if solution_limit < 1 or time_limit_s <= 0 or polish_kicks < 0:
        raise ValueError("solution_limit must be >= 1, time_limit_s > 0 and polish_kicks >= 0")
    return _solve_cached(tuple(int(c) for c in arr), int(cells_per_side), first_solution, int(solution_limit),
                         float(time_limit_s), int(polish_kicks), int(seed))
