"""greedy-max-aoi on hand-made layouts whose route is known, and its rules."""

from __future__ import annotations

import numpy as np
import pytest

from agent_helpers import drive, sensors_at, tiny_params
from uavbench.agents import GreedyMaxAoIAgent, evaluate, make_agent
from uavbench.core.layout import random_positions
from uavbench.core.params import SystemParams

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3


def test_two_far_cells_ping_pong_x_then_y():
    # 3 x 3: sensor 0 in cell 2 = (2, 0), sensor 1 in cell 6 = (0, 2); both 2 moves from the hangar
    params = tiny_params(3, moves=100)
    actions, cells, _, _ = drive(make_agent("greedy-max-aoi"), sensors_at([2, 6], params), params, steps=14)
    # tie at t = 0 -> equal distance -> lowest index (cell 2); then always the older of the two
    expected = [RIGHT, RIGHT, LEFT, LEFT, UP, UP, RIGHT, RIGHT, DOWN, DOWN, LEFT, LEFT, UP, UP]
    assert actions[:, 0].tolist() == expected
    assert cells[[1, 5, 9, 13], 0].tolist() == [2, 6, 2, 6]


def test_ties_go_to_the_nearest_cell_or_the_lowest_index():
    params = tiny_params(3, moves=100)
    pos = sensors_at([2, 3], params)       # sensor 0 two moves right, sensor 1 one move up
    nearest, _, _, _ = drive(make_agent("greedy-max-aoi"), pos, params, steps=3)
    by_index, _, _, _ = drive(make_agent("greedy-max-aoi", tie_break="index"), pos, params, steps=3)
    assert nearest[:, 0].tolist() == [UP, RIGHT, RIGHT]          # cell 3, then toward cell 2, x first
    assert by_index[:, 0].tolist() == [RIGHT, RIGHT, LEFT]       # cell 2 first, then cell 3


def test_collects_on_the_way_then_returns():
    params = tiny_params(3, moves=100)
    # sensor 0 in cell 2, sensor 1 in cell 1 on the way; tie-break by index targets cell 2 first
    actions, cells, sim, _ = drive(make_agent("greedy-max-aoi", tie_break="index"), sensors_at([2, 1], params),
                                params, steps=2)
    assert actions[:, 0].tolist() == [RIGHT, RIGHT]
    assert np.all(sim.gen_time[0, :2] > 0)                        # both read on the way


def test_target_in_own_cell_means_leave_and_return():
    params = tiny_params(3, moves=100)
    # sensor 0 under the hangar (counts 2 moves away), sensor 1 in the far corner (4 moves)
    actions, cells, _, _ = drive(make_agent("greedy-max-aoi"), sensors_at([0, 8], params), params, steps=6)
    assert actions[:, 0].tolist() == [UP, DOWN, RIGHT, RIGHT, UP, UP]
    assert cells[:, 0].tolist() == [3, 0, 1, 2, 5, 8]


def test_two_uavs_never_chase_the_same_cell():
    params = tiny_params(3, moves=100)
    actions, cells, _, _ = drive(make_agent("greedy-max-aoi"), sensors_at([2, 6], params), params, n_uavs=2, steps=4)
    assert actions[0].tolist() == [RIGHT, UP]                    # UAV 0 takes cell 2, UAV 1 cell 6
    assert cells[1].tolist() == [2, 6]


def test_deconfliction_falls_back_when_every_cell_is_taken():
    params = tiny_params(3, moves=40)
    res = evaluate("greedy-max-aoi", sensors_at([4], params), params=params, n_uavs=3, episodes=1, bound=False)
    assert res.oob_moves.sum() == 0 and res.mean("J") > 0


@pytest.mark.parametrize("n_uavs", [1, 2, 3])
def test_never_leaves_the_area(n_uavs):
    params = SystemParams(horizon_s=600.0)
    for seed in range(3):
        pos = random_positions(40, params, np.random.default_rng(seed))
        res = evaluate(GreedyMaxAoIAgent(), pos, params=params, n_uavs=n_uavs, episodes=1, bound=False)
        assert res.oob_moves.sum() == 0
        assert res.moves.sum() > 0


def test_bad_tie_break_is_an_error():
    with pytest.raises(ValueError, match="tie_break"):
        GreedyMaxAoIAgent(tie_break="random")
