"""The lower bounds: tours and paths against exact optima, J and AoI against every policy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uavbench.core.grid import distance_matrix
from uavbench.tasks.bounds import (
    mst_edges,
    objective_lower_bound,
    one_tree_bound,
    path_from_lower_bound,
    path_lower_bound,
    path_through_k_bounds,
    pointwise_bounds,
    tour_dp,
)
from uavbench.agents.evaluate import evaluate
from uavbench.tasks.tsp import solve_tour
from uavbench.core.layout import compile_layout

from agent_helpers import exhaustive, sensors_at, tiny_params


def _random_cells(rng: np.random.Generator, n: int, c: int = 20) -> np.ndarray:
    return np.sort(rng.choice(c * c, size=n, replace=False))


def _brute_paths(d: np.ndarray, start: int | None = None) -> int:
    n = d.shape[0]
    best = np.inf
    for perm in itertools.permutations(range(n)):
        if start is not None and perm[0] != start:
            continue
        best = min(best, sum(d[perm[i], perm[i + 1]] for i in range(n - 1)))
    return int(best)


@pytest.mark.parametrize("seed", range(8))
def test_tour_bound_below_optimum_and_solver_reaches_it(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 9))                          # <= 8 occupied cells
    cells = _random_cells(rng, n)
    d = distance_matrix(cells, 20)
    optimum, order = tour_dp(d)
    assert sorted(order) == list(range(n))
    assert optimum == sum(d[order[i], order[(i + 1) % n]] for i in range(n))
    assert optimum % 2 == 0                               # closed walks on a grid are even
    lb = one_tree_bound(d)
    assert lb <= optimum
    assert objective_lower_bound(sensors_at(list(cells), tiny_params(20))).tour_moves_lb <= optimum
    assert solve_tour(cells, 20).moves == optimum


@pytest.mark.parametrize("seed", range(6))
def test_path_bounds_below_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 8))
    cells = _random_cells(rng, n, c=8)
    d = distance_matrix(cells, 8)
    assert path_lower_bound(d) <= _brute_paths(d)
    hangar = np.concatenate([[0], cells])
    dh = distance_matrix(hangar, 8)
    assert path_from_lower_bound(dh, start=0) <= _brute_paths(dh, start=0)
    # the shortest path through any k of the cells
    lk = path_through_k_bounds(d, path_all=path_lower_bound(d))
    for k in range(1, n + 1):
        best = min(_brute_paths(d[np.ix_(s, s)]) for s in itertools.combinations(range(n), k)) if k > 1 else 0
        assert lk[k - 1] <= best + 1e-9, (k, lk, best)


def test_mst_matches_known_tree():
    d = distance_matrix(np.array([0, 1, 2, 22]), 20)   # (0,0) (1,0) (2,0) (2,1)
    cost, deg, edges = mst_edges(d)
    assert cost == 3 and sorted(deg) == [1, 1, 2, 2] and sorted(edges) == [1, 1, 1]


def _check_against_all_policies(positions, params, n_uavs, depth):
    res = exhaustive(positions, params, n_uavs, depth)
    lay = compile_layout(positions, params)
    bound = objective_lower_bound(lay, params, n_uavs)
    pw, _ = pointwise_bounds(lay, params, n_uavs)
    tol = 1e-9
    for t, avg, mx, live in res["epochs"]:
        assert np.all(avg[live] >= pw.avg(t[live]) - tol)
        assert np.all(mx[live] >= pw.max(t[live]) - tol)
    assert res["J"].min() >= bound.objective - tol
    assert res["time_avg_aoi"].min() >= bound.time_avg_aoi - tol
    assert res["time_max_aoi"].min() >= bound.time_max_aoi - tol
    # valid, and not vacuous (the several-UAV bounds divide path lengths by K: looser)
    assert bound.objective > (0.5 if n_uavs == 1 else 0.35) * res["J"].min()
    return res, bound


def test_bound_below_every_policy_2x2_three_cells():
    params = tiny_params(2, moves=7.5)                   # 8 moves, 7 counted epochs
    _check_against_all_policies(sensors_at([1, 2, 3], params, jitter=10.0), params, 1, 8)


def test_bound_below_every_policy_2x2_hangar_occupied():
    params = tiny_params(2, moves=7.5)
    _check_against_all_policies(sensors_at([0, 0, 3], params, jitter=10.0, seed=1), params, 1, 8)


def test_bound_below_every_policy_3x3_weighted_cells():
    params = tiny_params(3, moves=7.5)
    _check_against_all_policies(sensors_at([2, 4, 4, 4, 6], params, jitter=15.0, seed=2), params, 1, 8)


def test_bound_below_every_policy_3x3_four_cells():
    params = tiny_params(3, moves=6.5)
    _check_against_all_policies(sensors_at([1, 5, 6, 8], params, jitter=15.0, seed=3), params, 1, 7)


def test_bound_below_every_policy_two_uavs():
    params = tiny_params(2, moves=3.5)
    _check_against_all_policies(sensors_at([1, 2, 3, 3], params, jitter=10.0, seed=4), params, 2, 4)


def test_bound_below_every_policy_unequal_weights_eps():
    params = tiny_params(3, moves=6.5, weight_avg_aoi=1.0, weight_max_aoi=30.0)
    _check_against_all_policies(sensors_at([3, 7, 8, 8], params, jitter=15.0, seed=5), params, 1, 7)


def test_bound_below_tour_on_a_long_horizon(corners_3x3):
    positions, params = corners_3x3
    bound = objective_lower_bound(positions, params)
    tour = evaluate("tour", positions, params=params, episodes=1)
    assert bound.tour_moves_lb == 8
    assert bound.objective <= tour.mean("J")
    assert tour.gap is not None and 0 <= tour.gap < 0.5


def test_bound_with_several_uavs_is_smaller():
    params = tiny_params(6, moves=100)
    pos = sensors_at([3, 8, 14, 20, 27, 33, 35], params, jitter=10.0)
    one, two = (objective_lower_bound(pos, params, k) for k in (1, 2))
    assert 0 < two.objective < one.objective


def test_bound_below_every_policy_two_uavs_3x3():
    params = tiny_params(3, moves=3.5)
    _check_against_all_policies(sensors_at([2, 4, 4, 6], params, jitter=15.0, seed=6), params, 2, 4)


def test_bound_below_every_policy_deeper_horizon():
    # 9 moves: several laps of the 3-cell L, so the steady-state parts of the bounds are exercised
    params = tiny_params(3, moves=8.5)
    _check_against_all_policies(sensors_at([1, 2, 5], params, jitter=15.0, seed=7), params, 1, 9)
