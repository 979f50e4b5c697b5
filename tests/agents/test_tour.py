"""tour: the cycle, its following, the split tour for several UAVs."""

from __future__ import annotations

import numpy as np
import pytest

from agent_helpers import drive, sensors_at, tiny_params
from uavbench.agents import TourAgent, evaluate, make_agent
from uavbench.core.grid import distance_matrix, manhattan
from uavbench.tasks.tsp import local_search, solve_tour, tour_length
from uavbench.core.layout import compile_layout, random_positions
from uavbench.core.params import SystemParams


def _revisit_intervals(gens: np.ndarray) -> np.ndarray:
    """Time between consecutive readings of every sensor (from the generation-time history)."""
    out = []
    for g in gens.T:
        readings = np.unique(g[g > 0])
        out.extend(np.diff(readings).tolist())
    return np.array(out)


def test_corners_follow_the_perimeter(corners_3x3):
    positions, params = corners_3x3
    assert solve_tour([0, 2, 6, 8], 3).moves == 8
    _, cells, sim, gens = drive(make_agent("tour"), positions, params, steps=40)
    path = cells[:, 0]
    # the hangar is a corner: the UAV flies the 8-cell perimeter over and over
    assert set(path[:8].tolist()) == {1, 2, 5, 8, 7, 6, 3, 0}
    assert np.array_equal(path[:32], np.tile(path[:8], 4))
    # every corner is read every 8 moves (plus the hovers of the 4 corners)
    tau = params.move_time_s
    assert _revisit_intervals(gens) == pytest.approx(8 * tau, abs=0.05)


def test_two_uavs_split_the_cycle(corners_3x3):
    positions, params = corners_3x3
    _, cells, sim, gens = drive(make_agent("tour"), positions, params, n_uavs=2, steps=60)
    tau = params.move_time_s
    # the two UAVs fly the perimeter half a cycle apart: every corner is read every 4 moves
    assert _revisit_intervals(gens[10:]) == pytest.approx(4 * tau, abs=0.05)
    assert sim.oob_moves.sum() == 0


def test_single_occupied_cell_is_left_and_read_again():
    params = tiny_params(3, moves=40)
    res = evaluate("tour", sensors_at([4], params), params=params, episodes=1)
    _, cells, sim, _ = drive(TourAgent(), sensors_at([4], params), params, steps=10)
    assert sim.max_aoi[0] <= 2 * params.move_time_s + 0.05
    assert res.oob_moves.sum() == 0


@pytest.mark.parametrize("seed", range(3))
def test_every_occupied_cell_once_a_cycle(seed):
    params = SystemParams(horizon_s=1200.0)
    pos = random_positions(25, params, np.random.default_rng(seed))
    layout = compile_layout(pos, params)
    agent = TourAgent()
    cycle, entries = agent.plan(layout, params, 1)
    occ = set(layout.occupied_cells.tolist())
    assert sorted(cycle.tolist()) == sorted(occ)                  # each occupied cell once
    c = params.cells_per_side
    period = int(manhattan(cycle, np.roll(cycle, -1), c).sum())
    _, cells, sim, _ = drive(agent, pos, params, steps=10_000)
    path = cells[:, 0]
    start = int(np.flatnonzero(path == cycle[(entries[0] + 1) % cycle.size])[0])
    steady = path[start:]
    # periodic with the tour's length, and every window of one period reads every cell
    n = (steady.size // period - 1) * period
    assert n >= period
    assert np.array_equal(steady[:n], steady[period : period + n])
    for w in range(0, n, period // 3 + 1):
        assert occ <= set(steady[w : w + period].tolist())
    assert sim.oob_moves.sum() == 0


@pytest.mark.parametrize("n_uavs", [1, 2, 4])
def test_never_leaves_the_area(n_uavs):
    params = SystemParams(horizon_s=400.0)
    pos = random_positions(30, params, np.random.default_rng(7))
    res = evaluate("tour", pos, params=params, n_uavs=n_uavs, episodes=1, bound=False)
    assert res.oob_moves.sum() == 0


def test_split_tour_spreads_the_uavs():
    params = SystemParams(horizon_s=1800.0)
    pos = random_positions(60, params, np.random.default_rng(3))
    one, two = (evaluate("tour", pos, params=params, n_uavs=k, episodes=1, bound=False) for k in (1, 2))
    # sharing one cycle one arc apart roughly halves the maximum AoI
    assert two.mean("time_max_aoi") < 0.65 * one.mean("time_max_aoi")


def test_polish_only_shortens_and_keeps_a_permutation():
    rng = np.random.default_rng(5)
    cells = np.sort(rng.choice(400, size=40, replace=False))
    d = distance_matrix(cells, 20)
    order = rng.permutation(40)
    better = local_search(d, order)
    assert sorted(better.tolist()) == list(range(40))
    assert tour_length(d, better) <= tour_length(d, order)
    sol = solve_tour(cells, 20)
    assert sorted(sol.cells) == sorted(cells.tolist()) and sol.moves <= sol.ortools_moves


def test_a_tour_stopped_by_the_time_cap_says_so():
    cells = np.random.default_rng(3).choice(400, size=60, replace=False)
    with pytest.warns(RuntimeWarning, match="time cap"):  # GLS never reaches 10**6 solutions: the cap stops it
        solve_tour(cells, 20, solution_limit=10**6, time_limit_s=0.05, polish_kicks=0)
