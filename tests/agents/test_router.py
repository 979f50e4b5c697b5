"""router: sweep lengths and symmetries by hand, the decoded sweep, POMO learning, the patrol, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from agent_helpers import drive, sensors_at, tiny_params  # noqa: E402
from hypothesis import given, settings, strategies as st  # noqa: E402
from uavbench.agents import TourAgent, evaluate, make_agent  # noqa: E402
from uavbench.agents.saved import load_saved_agent  # noqa: E402
from uavbench.agents.checkpoint import CheckpointError  # noqa: E402
from uavbench.agents.router.agent import RouterAgent, polish_sweep  # noqa: E402
from uavbench.agents.router.model import RouterNet  # noqa: E402
from uavbench.agents.router.sweeps import TrainingMaps, cell_coords, sweep_lengths, symmetries  # noqa: E402
from uavbench.agents.router.train import (RouterTrainConfig, decode_sweep, imitate_router, search_sweep,  # noqa: E402
                                          train_router)
from uavbench.core.grid import manhattan  # noqa: E402
from uavbench.core.layout import compile_layout, random_positions  # noqa: E402
from uavbench.core.params import SystemParams  # noqa: E402


def _tiny_router(**changes) -> RouterAgent:
    return RouterAgent(**{**dict(dim=16, heads=2, layers=1, updates=0, starts=4, maps_per_update=2), **changes})


def test_sweep_length_of_a_square_and_of_a_zigzag_by_hand():
    xy = torch.tensor([[[0, 0], [1, 0], [1, 1], [0, 1]]])
    assert sweep_lengths(xy, torch.tensor([[[0, 1, 2, 3], [0, 2, 1, 3]]])).tolist() == [[4, 6]]
    # 0 -> 2 is two moves, 2 -> 1 one, 1 -> 3 two, 3 -> 0 one


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5)), min_size=2, max_size=12))
def test_the_eight_symmetries_keep_every_manhattan_distance(points):
    xy = torch.tensor(points)
    images = symmetries(xy, 6)
    assert images.shape == (8, len(points), 2)
    assert images.min() >= 0 and images.max() <= 5
    d = (xy[:, None] - xy[None]).abs().sum(-1)
    for image in images:
        assert torch.equal((image[:, None] - image[None]).abs().sum(-1), d)
    assert len({tuple(map(tuple, im.tolist())) for im in images}) >= 1


def test_training_maps_have_the_batch_size_and_stay_on_the_grid():
    maps = TrainingMaps([np.arange(10), np.arange(20, 32)], 6, jitter=0.3, seed=1)
    for _ in range(5):
        xy = maps.batch(4)
        assert xy.shape[0] == 4 and xy.shape[1] in (10, 12) and xy.min() >= 0 and xy.max() <= 5
        flat = xy[..., 1] * 6 + xy[..., 0]
        assert all(torch.unique(row).numel() == row.numel() for row in flat)   # distinct cells
    with pytest.raises(ValueError, match="at least 3 occupied cells"):
        TrainingMaps([np.arange(2)], 6)


def test_decoded_sweep_is_a_permutation_and_its_length_is_its_moves():
    cells = np.array([0, 5, 7, 14, 22, 30, 33, 35])
    net = RouterNet(dim=16, heads=2, layers=1)
    order, moves = decode_sweep(net, cells, 6)
    assert sorted(order.tolist()) == cells.tolist()
    assert moves == int(manhattan(order, np.roll(order, -1), 6).sum())
    # the eight images can only shorten the best sweep
    assert decode_sweep(net, cells, 6)[1] <= decode_sweep(net, cells, 6, augment=False)[1]


def test_pomo_training_shortens_the_greedy_sweeps():
    rng = np.random.default_rng(0)
    sets = [rng.choice(64, size=12, replace=False) for _ in range(8)]
    torch.manual_seed(0)                                # the initial weights (the test order must not matter)
    net = RouterNet(dim=32, heads=4, layers=1)
    before = np.mean([decode_sweep(net, s, 8, augment=False)[1] for s in sets[:4]])   # 52 moves untrained
    hist = train_router(net, sets, 8, RouterTrainConfig(updates=60, maps_per_update=8, starts=12, lr=1e-3,
                                                       eval_every=30), seed=0, check_sets=sets[:4])
    assert hist.updates == [30, 60] and len(hist.check_moves) == 2
    assert hist.check_moves[-1] < 0.8 * before and hist.check_moves[-1] <= 33


def test_the_distance_prior_alone_sweeps_a_row_and_a_ring_optimally():
    # untrained, the prior dominates: from any start the nearest unvisited cell comes next
    net = RouterNet(dim=16, heads=2, layers=1, distance_bias=True)
    with torch.no_grad():
        net.log_beta.fill_(np.log(1000.0))
    row = np.array([2, 3, 4, 5, 6, 7])                          # one row of a 10 x 10 grid
    assert decode_sweep(net, row, 10)[1] == 2 * (7 - 2)          # out and back
    ring = np.array([0, 1, 2, 12, 22, 21, 20, 10])               # the border of a 3 x 3 block
    assert decode_sweep(net, ring, 10)[1] == 8


def test_active_search_keeps_a_permutation_never_lengthens_and_leaves_the_network():
    rng = np.random.default_rng(2)
    cells = np.sort(rng.choice(100, size=18, replace=False))
    net = RouterNet(dim=16, heads=2, layers=1)
    weights = {k: v.clone() for k, v in net.state_dict().items()}
    greedy = decode_sweep(net, cells, 10, max_starts=6)[1]
    order, moves = search_sweep(net, cells, 10, updates=5, max_starts=6, seed=0)
    assert sorted(order.tolist()) == cells.tolist()
    assert moves == int(manhattan(order, np.roll(order, -1), 10).sum()) <= greedy
    assert all(torch.equal(weights[k], v) for k, v in net.state_dict().items())
    assert search_sweep(net, cells, 10, updates=5, max_starts=6, seed=0)[1] == moves   # seeded


def test_teacher_forcing_returns_the_teachers_log_probability_and_imitation_learns_it():
    cells = np.array([0, 1, 2, 3, 13, 23, 22, 21, 20, 10])        # the border of a 4 x 3 block: 10 moves
    ring = np.arange(10)                                          # indices: the border in order
    net = RouterNet(dim=32, heads=4, layers=1)
    xy = torch.as_tensor(cell_coords(cells, 10)).float().unsqueeze(0) / 9
    forced = torch.as_tensor(ring).view(1, 1, 10)
    tours, logp = net.rollout(xy, forced[..., 0], greedy=False, forced=forced)
    assert torch.equal(tours, forced) and logp.item() < 0
    with pytest.raises(ValueError, match="begin at their start"):
        net.rollout(xy, torch.tensor([[3]]), greedy=False, forced=forced)
    with pytest.raises(ValueError, match="teacher sweep"):
        imitate_router(net, [cells], [np.array([0, 0, 1, 2, 3, 4, 5, 6, 7, 8])], 10, updates=1)
    hist = imitate_router(net, [cells], [ring], 10, updates=40, lr=3e-3, eval_every=20, seed=0, check_sets=[cells])
    assert hist.train_moves[-1] < hist.train_moves[0]             # the teacher's NLL per step falls
    assert decode_sweep(net, cells, 10, augment=False)[1] == 10   # and greedy decoding flies the ring


def test_polish_uncrosses_a_square_by_hand():
    order, moves = polish_sweep(np.array([0, 11, 1, 10]), 10)   # corners of a 2 x 2 block, crossed
    assert moves == 4 and sorted(order.tolist()) == [0, 1, 10, 11]


def test_router_flying_the_tours_cycle_gets_the_tours_J_exactly(monkeypatch):
    params = SystemParams(horizon_s=900.0)
    pos = random_positions(25, params, np.random.default_rng(3))
    tour = TourAgent()
    cycle = tour.plan(compile_layout(pos, params), params, 1)[0]
    router = _tiny_router()
    monkeypatch.setattr(router, "sweep", lambda cells, c: (cycle, 0))
    for k in (1, 2):
        assert evaluate(router, pos, params=params, n_uavs=k, episodes=1).J[0] == \
            evaluate(tour, pos, params=params, n_uavs=k, episodes=1).J[0]


def test_router_reads_every_occupied_cell_each_lap_and_stays_in_the_area():
    params = tiny_params(4, moves=120)
    pos = sensors_at([0, 3, 5, 10, 12, 15], params)
    _, cells, sim, _ = drive(_tiny_router(), pos, params, n_uavs=2, steps=100)
    assert sim.oob_moves.sum() == 0
    assert {0, 3, 5, 10, 12, 15} <= set(cells.ravel().tolist())
    assert np.isfinite(sim.max_aoi[0]) and sim.max_aoi[0] < 60 * params.move_time_s


def test_router_is_not_privileged_and_plans_on_the_knowledge_view():
    agent = make_agent("router", tier="smoke")
    assert not agent.privileged
    res = evaluate(agent, "uavbench/fleet-k2-v0", episodes=1)
    assert np.isfinite(res.J).all()


def test_pretrain_save_load_keeps_the_sweep(tmp_path):
    from uavbench.tasks import make_task

    agent = make_agent("router", tier="smoke", seed=1)
    tasks = [make_task("uavbench/paper-v0", "train", i) for i in range(2)]
    hist = agent.pretrain(tasks)
    assert hist["simulator_steps"] == 0 and hist["training_maps"] == 4 and len(hist["check_moves"]) == 1
    assert hist["imitation"]["updates"] == [2] and hist["imitation"]["teacher_s"] > 0   # 2 imitation updates
    occ = compile_layout(tasks[0].after, tasks[0].params).occupied_cells
    agent.save(tmp_path / "ck")
    back = load_saved_agent(tmp_path / "ck")
    assert isinstance(back, RouterAgent) and back.history == hist
    assert np.array_equal(back.sweep(occ, 20)[0], agent.sweep(occ, 20)[0])
    (tmp_path / "ck" / "router.json").write_text("{not json")
    with pytest.raises(CheckpointError):
        load_saved_agent(tmp_path / "ck")


@pytest.mark.parametrize("bad", [dict(dim=0), dict(updates=-1), dict(lr=0.0), dict(starts=True), dict(search_updates=-1),
                                 dict(polish="yes"), dict(distance_bias=1), dict(search_lr=-1.0)])
def test_bad_configs_are_clear_errors(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        RouterAgent(**bad)


def test_heads_must_divide_dim():
    with pytest.raises(ValueError, match="multiple of heads"):
        RouterNet(dim=10, heads=4)


def test_cell_coords_are_col_row():
    assert cell_coords(np.array([0, 7, 23]), 5).tolist() == [[0, 0], [2, 1], [3, 4]]
