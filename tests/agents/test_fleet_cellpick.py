"""cellpick-fleet, the cell picker for K UAVs: the fleet features by hand, the fleet teacher, the fleet
rollout's decision chains and budget, K = 1 equal to the single-UAV picker, the agent on a fleet task."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from agent_helpers import sensors_at, tiny_params  # noqa: E402

from uavbench.agents import evaluate, make_agent  # noqa: E402
from uavbench.agents.native.controllers import CellController  # noqa: E402
from uavbench.agents.native.fleet import FLEET_FEATURES, FleetCellController, FleetGreedyTeacher  # noqa: E402
from uavbench.agents.native.rollout import run_episodes  # noqa: E402
from uavbench.agents.saved import load_saved_agent  # noqa: E402
from uavbench.bench.protocol.budget import StepMeter, metering  # noqa: E402
from uavbench.core.dynamics import BatchedSim  # noqa: E402
from uavbench.core.layout import compile_layout  # noqa: E402
from uavbench.core.observe import GridObserver  # noqa: E402
from uavbench.tasks import make_task  # noqa: E402

F = {name: i for i, name in enumerate(FLEET_FEATURES)}


def _sim(cells, params, k, n_envs=1):
    return BatchedSim([compile_layout(sensors_at(cells, params), params)] * n_envs, params, n_uavs=k)


def test_what_the_other_uavs_do_is_read_by_hand():
    params = tiny_params(4, moves=40)
    sim = _sim([5, 10, 15], params, k=2)
    sim.reset()
    x = GridObserver(sim)()
    ctrl = FleetCellController(params, 1, 2)
    ctrl.start(x)
    ctrl.observe(x)
    rows = np.array([0])
    first = ctrl.inputs(x, rows, 1)
    assert first["cells"].shape[-1] == len(FLEET_FEATURES)
    assert not first["cells"][0, :, F["claimed"]].any()
    slot15 = int(np.flatnonzero(ctrl.uavs[1].slot_cells(rows)[0] == 15)[0])
    ctrl.apply(rows, np.array([slot15]), 1)                     # UAV 1 flies to cell 15
    second = ctrl.inputs(x, rows, 0)
    cells0 = ctrl.uavs[0].slot_cells(rows)[0]
    valid = second["valid"][0]
    claimed = {int(c) for c, v, f in zip(cells0, valid, second["cells"][0, :, F["claimed"]]) if v and f}
    assert claimed == {15}
    # moves from UAV 1's destination (cell 15 = row 3, col 3) to cell 5 (row 1, col 1): 4, over C = 4
    slot5 = int(np.flatnonzero(cells0 == 5)[0])
    assert second["cells"][0, slot5, F["others_moves"]] == pytest.approx(4 / 4)
    label = FleetGreedyTeacher().label(second)
    assert cells0[label[0]] != 15                                 # the teacher leaves the claimed cell alone


def test_one_uav_fleet_features_are_the_single_pickers_plus_constants():
    params = tiny_params(4, moves=40)
    sim = _sim([5, 10, 15, 15], params, k=1)
    sim.reset()
    x = GridObserver(sim)()
    fleet, single = FleetCellController(params, 1, 1), CellController(params, 1)
    fleet.start(x)
    single.start(x[:, 0])
    a, b = fleet.inputs(x, np.array([0]), 0), single.inputs(x[:, 0], np.array([0]))
    assert np.array_equal(a["cells"][..., :-2], b["cells"]) and np.array_equal(a["valid"], b["valid"])
    assert not a["cells"][..., F["claimed"]].any()
    assert (a["cells"][..., F["others_moves"]] == b["valid"]).all()  # 1 on valid cells: nobody else


def test_fleet_rollouts_chain_each_uavs_decisions_within_the_budget():
    params = tiny_params(4, moves=30)
    k, n = 2, 3
    sim = _sim([3, 12, 15, 5], params, k=k, n_envs=n)
    ctrl = FleetCellController(params, n, k)
    rng = np.random.default_rng(0)

    def policy(inputs):
        m = len(inputs["valid"])
        logits = np.where(inputs["valid"], rng.normal(size=inputs["valid"].shape), -1e9)
        return logits.argmax(1), np.zeros(m, np.float32), np.zeros(m, np.float32)

    meter = StepMeter("pretrain", 10 * n * k * params.max_decisions)
    with metering(meter):
        batch = run_episodes(sim, ctrl, policy, gamma=0.99)
    assert meter.used == batch.env_steps                           # env steps: the UAVs that decide
    assert set(batch.env.tolist()) == set(range(n * k))          # every (copy, UAV) decides
    assert batch.last.sum() == n * k                              # one last decision per chain
    assert np.isfinite(batch.episode_J).all()
    assert sim.oob_moves.sum() == 0
    cap = batch.env_steps - 5                                     # a cap the whole rollout does not fit in
    capped = run_episodes(sim, FleetCellController(params, n, k), policy, gamma=0.99, max_env_steps=cap)
    assert capped.env_steps <= cap
    finished = np.isfinite(capped.episode_J)
    assert not finished.all() and set((capped.env // k).tolist()) <= set(np.flatnonzero(finished).tolist())


@pytest.fixture(scope="module")
def fleet_agent():
    agent = make_agent("cellpick-fleet", tier="smoke", seed=0)
    agent.pretrain([make_task("uavbench/fleet-k2-v0", "train", i) for i in range(2)], None, 8_000)
    return agent


def test_the_fleet_agent_acts_saves_and_loads(fleet_agent, tmp_path):
    assert fleet_agent.n_uavs == 2 and "imitation start" in fleet_agent.training_note
    first = evaluate(fleet_agent, "uavbench/fleet-k2-v0", index=0, episodes=1, seed=3, bound=False)
    assert first.oob_moves.sum() == 0
    fleet_agent.save(tmp_path / "ckpt")
    loaded = load_saved_agent(tmp_path / "ckpt")
    assert loaded.name == "cellpick-fleet" and loaded.n_uavs == 2
    again = evaluate(loaded, "uavbench/fleet-k2-v0", index=0, episodes=1, seed=3, bound=False)
    assert again.J.tolist() == first.J.tolist()
    logs = fleet_agent.adapt(make_task("uavbench/fleet-k2-v0", "test", 0), 4_000)
    assert logs and sum(log["env_steps"] for log in logs) <= 4_000


def test_single_uav_agents_refuse_a_fleet_with_a_pointer():
    agent = make_agent("cellpick", tier="smoke", seed=0)
    with pytest.raises(ValueError, match="cellpick-fleet"):
        agent.pretrain([make_task("uavbench/fleet-k2-v0", "train", 0)], None, 3_000)
