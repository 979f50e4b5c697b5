"""Layout compilation, grid moves and the batched simulator's bookkeeping (resets, layouts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavbench import BatchedSim, SystemParams
from uavbench.core.grid import neighbour_table
from uavbench.core.layout import compile_layout, random_positions
from uavbench.core.observe import make_observer

from aoi_reference import xi_of

P150 = SystemParams(area_side_m=150.0)


def test_compile_layout_upload_order_and_hover():
    pos = [[60.0, 10.0], [10.0, 140.0], [75.0, 25.0], [140.0, 140.0], [99.0, 49.0]]
    lay = compile_layout(pos, P150)
    assert lay.n_sensors == 5
    assert lay.sensor_cell.tolist() == [1, 6, 1, 8, 1]
    assert lay.occupied_cells.tolist() == [1, 6, 8]
    assert lay.cell_count[:9].tolist() == [0, 3, 0, 0, 0, 0, 1, 0, 1]
    assert lay.cell_sensors[1].tolist() == [0, 2, 4]  # ascending SN index
    xi = [xi_of(math.hypot(15, 15)), xi_of(0.0), xi_of(math.hypot(24, 24))]
    np.testing.assert_allclose(lay.cell_start_offset[1], [0.0, xi[0], xi[0] + xi[1]], rtol=1e-12)
    np.testing.assert_allclose(lay.cell_done_offset[1], np.cumsum(xi), rtol=1e-12)
    assert lay.cell_hover[1] == pytest.approx(sum(xi), rel=1e-12)
    assert lay.cell_hover[0] == 0.0 and lay.cell_hover[9] == 0.0  # empty cell, dummy off-grid cell
    assert lay.cell_count[9] == 0


def test_compile_layout_pads_to_max_per_cell():
    lay = compile_layout([[75.0, 25.0]], P150, max_per_cell=3)
    assert lay.max_per_cell == 3
    with pytest.raises(ValueError, match="max_per_cell"):
        compile_layout([[75.0, 25.0], [76.0, 25.0]], P150, max_per_cell=1)


def test_neighbour_table_moves_and_borders():
    table = neighbour_table(P150)  # C = 3, J = 9
    # 0 up (+y), 1 down (-y), 2 left (-x), 3 right (+x); 9 = off the grid
    assert table[0].tolist() == [3, 9, 9, 1]
    assert table[4].tolist() == [7, 1, 3, 5]
    assert table[8].tolist() == [9, 5, 7, 9]
    assert table[9].tolist() == [9, 9, 9, 9]


def test_random_positions_are_uniform_in_the_area():
    rng = np.random.default_rng(0)
    pos = random_positions(2000, SystemParams(), rng)
    assert pos.shape == (2000, 2)
    assert pos.min() >= 0 and pos.max() <= 1000
    assert abs(pos.mean() - 500) < 20
    with pytest.raises(TypeError, match="n_sensors"):
        random_positions(3.0, SystemParams(), rng)
    with pytest.raises(ValueError, match="n_sensors"):
        random_positions(0, SystemParams(), rng)


def test_make_observer_unknown_mode():
    sim = BatchedSim([np.array([[10.0, 10.0]])], SystemParams())
    with pytest.raises(ValueError, match="obs_mode.*'pixels'"):
        make_observer(sim, "pixels")


def test_partial_reset_leaves_the_other_copies_alone():
    lay = np.array([[75.0, 25.0], [25.0, 75.0]])
    sim = BatchedSim([lay, lay, lay], P150, n_uavs=2)
    sim.reset()
    for _ in range(3):
        sim.step(np.array([[3, 0], [0, 3], [3, 3]]))
    t_before = sim.t.copy()
    aoi_before = sim.aoi()
    sim.reset(np.array([False, True, False]))
    assert sim.t[1] == 0.0 and sim.t[0] == t_before[0] and sim.t[2] == t_before[2]
    np.testing.assert_array_equal(sim.aoi()[[0, 2]], aoi_before[[0, 2]])
    np.testing.assert_array_equal(sim.aoi()[1], 0.0)
    assert sim.uav_cell[1].tolist() == [0, 0] and sim.ready[1].all()
    assert sim.objective_epochs[1] == 0 and sim.steps[1] == 0


def test_set_layouts_changes_the_maps():
    sim = BatchedSim([np.array([[75.0, 25.0]])], P150)
    sim.set_layouts([np.array([[125.0, 125.0]])])
    sim.reset()
    res = sim.step(np.array([[3]]))
    assert res.dt[0] == pytest.approx(2.6, abs=1e-12)  # (1, 0) is now empty
    with pytest.raises(ValueError, match="expected 1 layouts"):
        sim.set_layouts([np.array([[1.0, 1.0]])] * 2)
    with pytest.raises(ValueError, match="N = 1"):
        sim.set_layouts([np.array([[1.0, 1.0], [2.0, 2.0]])])


def test_batched_copies_with_different_layouts_are_independent():
    a = np.array([[75.0, 25.0], [140.0, 140.0]])
    b = np.array([[140.0, 140.0], [10.0, 140.0]])
    sim = BatchedSim([a, b], P150)
    sim.reset()
    res = sim.step(np.array([[3], [3]]))
    assert res.dt[0] == pytest.approx(2.6 + xi_of(0.0), rel=1e-12)
    assert res.dt[1] == pytest.approx(2.6, abs=1e-12)
    np.testing.assert_allclose(sim.aoi(), [[xi_of(0.0), 2.6 + xi_of(0.0)], [2.6, 2.6]], rtol=1e-9)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_sim_continues_exactly_and_independently(how):
    import copy
    import pickle

    params = SystemParams(area_side_m=300.0, horizon_s=200.0)
    layout = np.random.default_rng(4).uniform(0, 300, (12, 2))
    sim = BatchedSim([layout, layout], params)
    sim.reset()
    actions = np.random.default_rng(5).integers(0, 4, (60, 2, 1))
    for a in actions[:20]:
        sim.step(a)
    twin = copy.deepcopy(sim) if how == "deepcopy" else pickle.loads(pickle.dumps(sim))
    for a in actions[20:40]:
        sim.step(a)
        twin.step(a)
    np.testing.assert_array_equal(twin.t, sim.t)
    np.testing.assert_array_equal(twin.gen_time, sim.gen_time)
    np.testing.assert_array_equal(twin.max_aoi_integral, sim.max_aoi_integral)
    twin.step(actions[40])  # stepping the copy leaves the original alone
    assert twin.t[0] != sim.t[0] and not np.shares_memory(twin.gen_time, sim.gen_time)
