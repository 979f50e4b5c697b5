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
from ..core.grid import distance_matrix

__all__ = [
    "BoundResult",
    "objective_lower_bound",
    "one_tree_bound",
    "tour_dp",
    "path_lower_bound",
    "path_from_lower_bound",
    "mst_edges",
    "path_through_k_bounds",
    "rank_bounds",
    "PointwiseBounds",
    "pointwise_bounds",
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
    """Lower bound on the average AoI at any time t after the largest rank age (steady state), s."""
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


def _two_nearest(d: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distances from each node to its nearest and its second-nearest other node (inf if none)."""
    n = d.shape[0]
    masked = d + np.diag(np.full(n, np.inf))
    if n < 3:
        return masked.min(axis=1), np.full(n, np.inf)
    two = np.partition(masked, 1, axis=1)[:, :2]
    return two[:, 0], two[:, 1]


def path_through_k_bounds(d: ArrayLike, path_all: float | None = None) -> NDArray[np.float64]:
    """L[k-1] <= the length of any path through k distinct nodes, k = 1..n (nondecreasing).

    Two bounds, the larger kept (docs/bounds.md, "rank bounds"):
      * every path edge leaving a node is at least its nearest-neighbour distance nn1: the
        edges of a path through k nodes are >= the 2nd..k-th smallest nn1;
      * every interior node of a path has two path edges to two distinct nodes, together at
        least nn1 + nn2 (nearest plus second nearest), an end node one: counting each edge at
        both ends, length >= (sum of the k-2 smallest (nn1 + nn2) + the 2 smallest nn1) / 2.
    `path_all`, a bound on the Hamiltonian path through all n nodes, raises the last entry.
    """
    dm = np.asarray(d, dtype=np.float64)
    n = dm.shape[0]
    out = np.zeros(n)
    if n == 1:
        return out
    nn1, nn2 = _two_nearest(dm)
    by_nn1 = np.sort(nn1)
    out = np.concatenate([[0.0], np.cumsum(by_nn1[1:])])
    if n >= 3:
        half = np.concatenate([[0.0], np.cumsum(np.sort(nn1 + nn2))])     # half[j]: j smallest
        k = np.arange(2, n + 1)
        out[1:] = np.maximum(out[1:], 0.5 * (half[k - 2] + by_nn1[0] + by_nn1[1]))
    if path_all is not None:
        out[-1] = max(out[-1], float(path_all))
    return np.maximum.accumulate(out)


def rank_bounds(layout: Layout, params: SystemParams, n_uavs: int = 1,
                path_all: float | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(weights, ages): the cell of AoI rank k holds at most weights[k] of the sensors (as a
    fraction of N, descending) and its AoI is at least min(t, ages[k]) (ascending), s.

    With K UAVs the cell of rank k is at least the ceil(k/K)-th most recent of one UAV.
    `path_all` bounds the Hamiltonian path through all occupied cells (moves).
    """
    occ = layout.occupied_cells
    g = occ.size
    counts = np.sort(layout.cell_count[occ])[::-1].astype(np.float64)
    weights = counts / layout.n_sensors
    path = path_through_k_bounds(distance_matrix(occ, params.cells_per_side), path_all)
    per_uav = np.arange(g) // n_uavs                   # rank k (0-based) -> j = floor(k / K)
    ages = params.move_time_s * path[per_uav]
    return weights, ages


@dataclass(frozen=True)
class PointwiseBounds:
    """Bounds on the average and maximum AoI at any time t of any policy (docs/bounds.md).

    avg_aoi(t) >= sum_k weights[k] * min(t, ages[k]);
    max_aoi(t) == t before `first_cover`, and >= min(t, max_floor) from then on.
    """

    weights: NDArray[np.float64]
    """(G,) sensor fraction of the cell of AoI rank k, descending."""
    ages: NDArray[np.float64]
    """(G,) lower bound on the AoI of the cell of rank k, ascending, s."""
    first_cover: float
    """No policy reads every sensor before this time, s."""
    max_floor: float
    """Once every sensor has been read, the maximum AoI is at least this, s."""

    def avg(self, t: ArrayLike) -> NDArray[np.float64]:
        """Lower bound on the average AoI at times `t` (array), s."""
        t = np.asarray(t, dtype=np.float64)
        prefix = np.concatenate([[0.0], np.cumsum(self.weights * self.ages)])
        suffix = np.concatenate([np.cumsum(self.weights[::-1])[::-1], [0.0]])
        idx = np.searchsorted(self.ages, t, side="right")
        return prefix[idx] + t * suffix[idx]

    def max(self, t: ArrayLike) -> NDArray[np.float64]:
        """Lower bound on the maximum AoI at times `t` (array), s."""
        t = np.asarray(t, dtype=np.float64)
        return np.where(t < self.first_cover, t, np.minimum(t, self.max_floor))

    def max_over(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.float64]:
        """Minimum of `max` over each interval [lo, hi] (it is nondecreasing on both sides of first_cover)."""
        at_lo = self.max(lo)
        after = np.minimum(np.maximum(lo, self.first_cover), self.max_floor)
        return np.where(hi >= self.first_cover, np.minimum(at_lo, after), at_lo)

    def time_avg(self, horizon: float) -> float:
        """(1/T) * exact integral of `avg` over [0, T]."""
        capped = np.minimum(self.ages, horizon)
        return float((self.weights * (capped * horizon - capped**2 / 2.0)).sum()) / horizon

    def time_max(self, horizon: float) -> float:
        """(1/T) * integral over [0, T] of a minorant of `max` (exact when max_floor <= first_cover)."""
        if self.first_cover >= horizon:
            return horizon / 2.0
        floor = min(self.max_floor, self.first_cover)
        return (self.first_cover**2 / 2.0 + (horizon - self.first_cover) * floor) / horizon


def _grid_tour_bound(d: NDArray[np.float64], upper_bound: float | None) -> int:
    """1-tree bound on the closed tour of grid cells, rounded up to even (a closed walk on a
    grid has as many moves up as down and left as right)."""
    if d.shape[0] == 1:
        return 2  # reading the one cell again means leaving it and coming back
    lb = one_tree_bound(d, upper_bound=upper_bound)
    return lb + (lb % 2)


def _shave(x):
    """x lowered by 1e-9 relative (never below 0), so a bound met exactly survives rounding."""
    return np.maximum(np.asarray(x, dtype=np.float64) * (1.0 - 1e-9) - 1e-12, 0.0)


def pointwise_bounds(layout: Layout, params: SystemParams, n_uavs: int = 1) -> tuple[PointwiseBounds, dict[str, int]]:
    """The pointwise AoI bounds of `layout` for K UAVs, and the path bounds (moves) they use."""
    k = int(n_uavs)
    if k < 1:
        raise ValueError(f"n_uavs must be >= 1, got {n_uavs}")
    tau = params.move_time_s
    occ = layout.occupied_cells
    c = params.cells_per_side
    upload_total = float(layout.upload_time.sum())
    d = distance_matrix(occ, c).astype(np.float64)
    dh = distance_matrix(np.concatenate([[HANGAR_CELL], occ]), c).astype(np.float64)
    path_lb = path_lower_bound(d)
    if k == 1:
        cover_moves = max(path_from_lower_bound(dh, start=0), path_lb)
        floor_moves = path_lb
    else:
        # K paths from the hangar form a connected graph on {hangar} + G: >= its MST;
        # K paths anywhere form a forest of <= K trees: >= the MST minus its K-1 longest edges.
        cover_moves = mst_edges(dh)[0]
        edges = np.sort(mst_edges(d)[2])
        floor_moves = float(edges[: max(edges.size - (k - 1), 0)].sum())
    weights, ages = rank_bounds(layout, params, k, float(path_lb) if k == 1 else None)
    bounds = PointwiseBounds(  # every time shaved by 1e-9 relative: safe against rounding
        weights=weights,
        ages=_shave(ages),
        first_cover=float(_shave((tau * cover_moves + upload_total) / k)),
        max_floor=float(_shave((tau * floor_moves + upload_total) / k)),
    )
    return bounds, {"path": int(path_lb), "cover": int(round(cover_moves)), "floor": int(round(floor_moves))}


def objective_lower_bound(
    layout: Layout | ArrayLike,
    params: SystemParams | None = None,
    n_uavs: int = 1,
    *,
    tour_upper_bound: float | None = None,
) -> BoundResult:
    """Lower bounds on J and on the time-averaged AoI of `layout` for any policy of K UAVs.

    `tour_upper_bound` (moves of a known tour, e.g. the `tour` agent's) only steers the
    subgradient search of the tour bound. docs/bounds.md gives every step of the argument.
    """
    params = SystemParams() if params is None else params
    lay = layout if isinstance(layout, Layout) else compile_layout(layout, params)
    k = int(n_uavs)
    pw, moves = pointwise_bounds(lay, params, k)
    tau, horizon = params.move_time_s, params.horizon_s
    d = distance_matrix(lay.occupied_cells, params.cells_per_side).astype(np.float64)
    tour_lb = _grid_tour_bound(d, tour_upper_bound)
    upload_total = float(lay.upload_time.sum())

    # J: the mean of f(t_z) over the m epochs with t_z <= T, minimised over every m and
    # every placement of the epochs that the move durations allow.
    w1, w2 = params.weight_avg_aoi, params.weight_max_aoi
    step_max = tau + float(lay.cell_hover.max())
    m_min = int(math.floor(horizon / step_max - _EPS))
    m_max = k * int(math.floor(horizon / tau + _EPS))
    best = 0.0 if m_min <= 0 else np.inf
    for m in range(max(m_min, 1), m_max + 1):
        z = np.arange(1, m + 1, dtype=np.float64)
        lo = np.maximum(tau * np.ceil(z / k - _EPS), horizon - (m + 1 - z) * step_max) - _EPS
        hi = np.minimum(z * step_max, horizon - (m - z) * tau if k == 1 else horizon) + _EPS
        lo = np.maximum(np.minimum(lo, hi), 0.0)
        f = w1 * pw.avg(lo) + w2 * pw.max_over(lo, hi)
        best = min(best, float(f.mean()))
    return BoundResult(
        objective=float(best),
        time_avg_aoi=pw.time_avg(horizon),
        time_max_aoi=pw.time_max(horizon),
        avg_aoi_floor=float((pw.weights * pw.ages).sum()),
        max_aoi_floor=pw.max_floor,
        first_cover_s=pw.first_cover,
        path_moves_lb=moves["path"],
        tour_moves_lb=int(tour_lb),
        tour_time_lb=tau * tour_lb + upload_total,
        n_occupied=int(lay.occupied_cells.size),
        n_uavs=k,
    )
