"""Certified lower bounds on what any policy can reach on a task (derivations: docs/bounds.md).

Everything here is a *lower bound that holds for every policy*, never a heuristic value:

* `one_tree_bound`: the Held-Karp (1-tree, Lagrangian) bound on the optimal closed tour of a
  symmetric integer distance matrix, by subgradient optimisation. Every iterate is a valid
  bound; the best one is kept and rounded up (tours of integer lengths have integer length).
* `tour_dp`: the exact optimal tour by Held-Karp dynamic programming (tiny instances, tests).
* `objective_lower_bound`: bounds on the paper objective J (eq. 9) and on the time-averaged
  average and maximum AoI of one layout, for K >= 1 UAVs, built from three facts:
  - every move lasts at least `tau = phi + l/v`, so the z-th decision epoch is at
    `t_z >= tau * ceil(z / K)`;
  - at any time, the cell visited k-th most recently (by one UAV) was left at least
    `tau * L_k` ago, where `L_k` bounds the moves of any path through k distinct occupied cells;
  - once every sensor has been read, the maximum AoI is at least the time one UAV needs to
    read all of them (a Hamiltonian path), or with K UAVs 1/K of the time K paths need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.grid import HANGAR_CELL
from ..core.layout import Layout, compile_layout
from ..core.params import SystemParams
from ._grid import distance_matrix

__all__ = [
    "BoundResult",
    "objective_lower_bound",
    "one_tree_bound",
    "tour_dp",
    "path_lower_bound",
    "path_from_lower_bound",
    "mst_edges",
]

_EPS = 1e-9


# ----------------------------------------------------------------------------- exact tours
def tour_dp(dist: ArrayLike) -> tuple[int, list[int]]:
    """Exact optimal closed tour through all nodes by Held-Karp DP: (length, order from node 0).

    O(2^n n^2); meant for n <= 13 (tests and tiny instances).
    """
    d = np.asarray(dist, dtype=np.float64)
    n = d.shape[0]
    if n > 16:
        raise ValueError(f"tour_dp is exponential: n = {n} nodes is too many (at most 16)")
    if n == 1:
        return 0, [0]
    if n == 2:
        return int(round(2 * d[0, 1])), [0, 1]
    m = n - 1  # nodes 1..n-1 are bits 0..m-1
    full = 1 << m
    dp = np.full((full, m), np.inf)
    parent = np.full((full, m), -1, dtype=np.int64)
    for j in range(m):
        dp[1 << j, j] = d[0, j + 1]
    sub = d[1:, 1:]
    for mask in range(1, full):
        row = dp[mask]
        if not np.isfinite(row).any():
            continue
        # extend the paths ending at each j in mask by one node k not in mask
        cand = row[:, None] + sub                      # (j, k)
        best_j = np.argmin(cand, axis=0)
        best = cand[best_j, np.arange(m)]
        for k in range(m):
            bit = 1 << k
            if mask & bit:
                continue
            nm = mask | bit
            if best[k] < dp[nm, k]:
                dp[nm, k] = best[k]
                parent[nm, k] = best_j[k]
    last = dp[full - 1] + d[1:, 0]
    j = int(np.argmin(last))
    length = last[j]
    order = []
    mask = full - 1
    while j >= 0:
        order.append(j + 1)
        pj = int(parent[mask, j])
        mask ^= 1 << j
        j = pj
    return int(round(length)), [0] + order[::-1]


# ----------------------------------------------------------------------------- 1-tree bound
def mst_edges(w: ArrayLike) -> tuple[float, NDArray[np.int64], NDArray[np.float64]]:
    """Prim's minimum spanning tree of a dense symmetric matrix: (cost, degrees, edge weights)."""
    w = np.asarray(w, dtype=np.float64)
    n = w.shape[0]
    deg = np.zeros(n, dtype=np.int64)
    if n <= 1:
        return 0.0, deg, np.zeros(0)
    in_tree = np.zeros(n, dtype=bool)
    in_tree[0] = True
    best = w[0].copy()
    best[0] = np.inf
    parent = np.zeros(n, dtype=np.int64)
    edges = np.empty(n - 1)
    for e in range(n - 1):
        j = int(np.argmin(best))
        edges[e] = best[j]
        deg[j] += 1
        deg[parent[j]] += 1
        in_tree[j] = True
        best[j] = np.inf
        closer = (w[j] < best) & ~in_tree
        best[closer] = w[j][closer]
        parent[closer] = j
    return float(edges.sum()), deg, edges


def _one_tree(w: NDArray[np.float64], special: int) -> tuple[float, NDArray[np.int64]]:
    """Cost and degrees of the minimum 1-tree: an MST of the others plus `special`'s two cheapest edges."""
    n = w.shape[0]
    others = np.flatnonzero(np.arange(n) != special)
    cost, deg_o, _ = mst_edges(w[np.ix_(others, others)])
    deg = np.zeros(n, dtype=np.int64)
    deg[others] = deg_o
    row = w[special, others]
    two = np.argpartition(row, 1)[:2]
    cost += float(row[two].sum())
    deg[others[two]] += 1
    deg[special] = 2
    return cost, deg


def _nearest_neighbour_tour(d: NDArray[np.float64]) -> float:
    n = d.shape[0]
    seen = np.zeros(n, dtype=bool)
    seen[0] = True
    cur, total = 0, 0.0
    for _ in range(n - 1):
        row = np.where(seen, np.inf, d[cur])
        nxt = int(np.argmin(row))
        total += d[cur, nxt]
        seen[nxt] = True
        cur = nxt
    return total + d[cur, 0]


def one_tree_bound(
    dist: ArrayLike,
    *,
    upper_bound: float | None = None,
    max_iter: int | None = None,
    special: int = 0,
) -> int:
    """Held-Karp lower bound on the optimal closed tour of a symmetric integer matrix `dist`.

    Maximises the Lagrangian `w(pi) = min 1-tree(d_ij + pi_i + pi_j) - 2 sum(pi)` over node
    penalties `pi` by subgradient steps (Held & Karp 1971; the step size of Held, Wolfe and
    Crowder 1974 with `upper_bound`, halved after stalls). Every `w(pi)` is a lower bound on
    the optimal tour; the best is kept and rounded up, since a tour of an integer matrix has an
    integer length. Entries may be negative (the forced-edge trick of `path_from_lower_bound`).
    `upper_bound` (e.g. a heuristic tour's length) only steers the steps; a nearest-neighbour
    tour is used when it is not given. Returns the exact optimum for n <= 3.
    """
    d = np.asarray(dist, dtype=np.float64)
    n = d.shape[0]
    if d.shape != (n, n):
        raise ValueError(f"dist must be square, got shape {d.shape}")
    if not np.allclose(d, d.T):
        raise ValueError("dist must be symmetric")
    if n == 1:
        return 0
    if n == 2:
        return int(round(2 * d[0, 1]))
    if n == 3:
        return int(round(d[0, 1] + d[1, 2] + d[0, 2]))
    ub = _nearest_neighbour_tour(d) if upper_bound is None else float(upper_bound)
    iters = max_iter if max_iter is not None else max(300, 12 * n)
    patience = max(10, n // 4)
    pi = np.zeros(n)
    best = -np.inf
    lam, stall = 2.0, 0
    for _ in range(iters):
        cost, deg = _one_tree(d + pi[:, None] + pi[None, :], special)
        value = cost - 2.0 * pi.sum()
        if value > best + 1e-9:
            best, stall = value, 0
        else:
            stall += 1
        g = (deg - 2).astype(np.float64)
        norm = float(g @ g)
        if norm == 0.0 or best >= ub - 1e-6:  # the 1-tree is a tour, or the bound meets the tour
            break
        if stall >= patience:
            lam, stall = lam / 2.0, 0
            if lam < 1e-4:
                break
        pi += lam * max(ub - value, 1e-3) / norm * g
    return int(math.ceil(best - 1e-6))


def path_lower_bound(dist: ArrayLike, **kwargs) -> int:
    """Lower bound on the shortest Hamiltonian path (any start, any end) over the nodes of `dist`.

    A Hamiltonian path is a tour through the nodes plus a dummy node at distance 0 from all.
    """
    d = np.asarray(dist, dtype=np.float64)
    n = d.shape[0]
    if n <= 1:
        return 0
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = d
    return one_tree_bound(aug, special=n, **kwargs)


def path_from_lower_bound(dist: ArrayLike, start: int = 0, **kwargs) -> int:
    """Lower bound on the shortest Hamiltonian path that starts at node `start` (any end).

    Tour over the nodes plus a dummy at distance 0 from every node, except -M to `start`:
    the tour that closes a path from `start` through the dummy costs (path - M), so
    path >= bound(augmented) + M for any M (a large M makes the bound tight).
    """
    d = np.asarray(dist, dtype=np.float64)
    n = d.shape[0]
    if n <= 1:
        return 0
    big = float(n * max(d.max(), 1.0) + 1.0)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = d
    aug[n, start] = aug[start, n] = -big
    kwargs.setdefault("upper_bound", _nearest_neighbour_tour(aug))
    return one_tree_bound(aug, special=n, **kwargs) + int(big)


# ----------------------------------------------------------------------------- bounds on J
@dataclass(frozen=True)
class BoundResult:
    """Lower bounds on one layout's metrics that hold for every policy (docs/bounds.md)."""

    objective: float
    """Lower bound on the paper objective J (eq. 9): the number the gap is taken against."""
    time_avg_aoi: float
    """Lower bound on (1/T) * integral of the average AoI over [0, T], s."""
    time_max_aoi: float
    """Lower bound on (1/T) * integral of the maximum AoI over [0, T], s."""
    avg_aoi_floor: float
    """Steady-state floor of the average AoI at any time once it exceeds all rank bounds, s."""
    max_aoi_floor: float
    """Floor of the maximum AoI at any time once every sensor has been read, s."""
    first_cover_s: float
    """No policy reads every sensor before this time, s (the maximum AoI equals t until then)."""
    path_moves_lb: int
    """Lower bound on the moves of a Hamiltonian path through the occupied cells (K = 1)."""
    tour_moves_lb: int
    """Lower bound on the moves of the optimal closed tour of the occupied cells."""
    tour_time_lb: float
    """tour_moves_lb * tau + all upload times: bounds the peak maximum AoI of one UAV, s."""
    n_occupied: int
    n_uavs: int


def _nn_distances(d: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each node to its nearest other node."""
    masked = d + np.diag(np.full(d.shape[0], np.inf))
    return masked.min(axis=1)


def rank_bounds(layout: Layout, params: SystemParams, n_uavs: int = 1) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(weights, ages): the cell of AoI rank k holds at most weights[k] of the sensors (as a
    fraction of N, descending) and its AoI is at least min(t, ages[k]) (ascending), s."""
    occ = layout.occupied_cells
    g = occ.size
    c = params.cells_per_side
    counts = np.sort(layout.cell_count[occ])[::-1].astype(np.float64)
    weights = counts / layout.n_sensors
    if g == 1:
        path = np.zeros(1)
    else:
        nn = np.sort(_nn_distances(distance_matrix(occ, c).astype(np.float64)))
        # L_1 = 0, L_k = sum of the 2nd..k-th smallest nearest-neighbour distances
        path = np.concatenate([[0.0], np.cumsum(nn[1:])])
    per_uav = np.arange(g) // n_uavs                   # rank k (0-based) -> j = floor(k / K)
    ages = params.move_time_s * path[per_uav]
    return weights, ages


def _avg_lb(t: NDArray[np.float64], weights: NDArray[np.float64], ages: NDArray[np.float64]) -> NDArray[np.float64]:
    """sum_k weights[k] * min(t, ages[k]) for an array of times (ages ascending)."""
    prefix = np.concatenate([[0.0], np.cumsum(weights * ages)])
    suffix = np.concatenate([np.cumsum(weights[::-1])[::-1], [0.0]])
    idx = np.searchsorted(ages, t, side="right")
    return prefix[idx] + t * suffix[idx]


def _max_lb(t: NDArray[np.float64], first_cover: float, floor: float) -> NDArray[np.float64]:
    """The maximum AoI is t before the first cover, and at least min(t, floor) after."""
    return np.where(t < first_cover, t, np.minimum(t, floor))


def _max_lb_interval(lo: NDArray[np.float64], hi: NDArray[np.float64], first_cover: float, floor: float) -> NDArray[np.float64]:
    """Minimum of `_max_lb` over [lo, hi] (the function is nondecreasing on each side of first_cover)."""
    at_lo = _max_lb(lo, first_cover, floor)
    after = np.minimum(np.maximum(lo, first_cover), floor)
    return np.where(hi >= first_cover, np.minimum(at_lo, after), at_lo)


def objective_lower_bound(
    layout: Layout | ArrayLike,
    params: SystemParams | None = None,
    n_uavs: int = 1,
    *,
    tour_upper_bound: float | None = None,
) -> BoundResult:
    """Lower bounds on J and on the time-averaged AoI of `layout` for any policy of K UAVs.

    `tour_upper_bound` (moves of a known tour, e.g. the `tour` agent's) only speeds up the
    subgradient search of the tour bound. See docs/bounds.md for every step of the argument.
    """
    params = SystemParams() if params is None else params
    lay = layout if isinstance(layout, Layout) else compile_layout(layout, params)
    k = int(n_uavs)
    if k < 1:
        raise ValueError(f"n_uavs must be >= 1, got {n_uavs}")
    tau = params.move_time_s
    horizon = params.horizon_s
    occ = lay.occupied_cells
    c = params.cells_per_side
    upload_total = float(lay.upload_time.sum())
    hover_max = float(lay.cell_hover.max())
    d = distance_matrix(occ, c).astype(np.float64)
    hangar_nodes = np.concatenate([[HANGAR_CELL], occ])
    dh = distance_matrix(hangar_nodes, c).astype(np.float64)

    tour_lb = one_tree_bound(d, upper_bound=tour_upper_bound)
    path_lb = path_lower_bound(d)
    if k == 1:
        path_from_lb = max(path_from_lower_bound(dh, start=0), path_lb)
        cover_moves, floor_moves = float(path_from_lb), float(path_lb)
    else:
        # K paths from the hangar form a connected graph on {hangar} + G: >= its MST;
        # K paths anywhere form a spanning forest of <= K trees: >= MST minus its K-1 longest edges.
        mst_h, _, _ = mst_edges(dh)
        _, _, edges = mst_edges(d)
        forest = float(np.sort(edges)[: max(edges.size - (k - 1), 0)].sum())
        cover_moves, floor_moves = mst_h, forest
    first_cover = (tau * cover_moves + upload_total) / k
    max_floor = (tau * floor_moves + upload_total) / k
    weights, ages = rank_bounds(lay, params, k)

    # J: the average of f(t_z) over the m epochs with t_z <= T, minimised over every m and
    # every placement of the epochs that the move durations allow.
    w1, w2 = params.weight_avg_aoi, params.weight_max_aoi
    step_max = tau + hover_max
    m_min = int(math.floor(horizon / step_max - _EPS))
    m_max = k * int(math.floor(horizon / tau + _EPS))
    best = 0.0 if m_min <= 0 else np.inf
    for m in range(max(m_min, 1), m_max + 1):
        z = np.arange(1, m + 1, dtype=np.float64)
        lo = np.maximum(tau * np.ceil(z / k - _EPS), horizon - (m + 1 - z) * step_max) - _EPS
        hi = np.minimum(z * step_max, horizon - (m - z) * tau if k == 1 else horizon) + _EPS
        lo = np.maximum(np.minimum(lo, hi), 0.0)
        f = w1 * _avg_lb(lo, weights, ages) + w2 * _max_lb_interval(lo, hi, first_cover, max_floor)
        best = min(best, float(f.mean()))

    # Exact integrals of the pointwise bounds over [0, T].
    capped = np.minimum(ages, horizon)
    time_avg = float((weights * (capped * horizon - capped**2 / 2.0)).sum()) / horizon
    if first_cover >= horizon:
        time_max = horizon / 2.0
    else:
        fl = min(max_floor, first_cover)
        time_max = (first_cover**2 / 2.0 + (horizon - first_cover) * fl) / horizon
    return BoundResult(
        objective=float(best),
        time_avg_aoi=time_avg,
        time_max_aoi=time_max,
        avg_aoi_floor=float((weights * ages).sum()),
        max_aoi_floor=max_floor,
        first_cover_s=first_cover,
        path_moves_lb=int(path_lb),
        tour_moves_lb=int(tour_lb),
        tour_time_lb=tau * tour_lb + upload_total,
        n_occupied=int(occ.size),
        n_uavs=k,
    )
