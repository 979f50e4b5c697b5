"""sb3-maskppo (sb3-contrib MaskablePPO on cell actions) and the "cells" observation it reads."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import uavbench
from uavbench import make_task
from uavbench.core.observe import CELL_FEATURES

pytest.importorskip("sb3_contrib")

from uavbench.agents import evaluate, make_agent  # noqa: E402
from uavbench.agents.training.macro_reward import MacroAoIDrop  # noqa: E402
from uavbench.agents.saved import load_saved_agent  # noqa: E402

TINY = {"n_envs": 2, "n_steps": 8, "batch_size": 16, "n_epochs": 1, "hidden": 8}


def test_cells_observation_agrees_with_the_grid_and_its_space() -> None:
    cells = uavbench.parallel_env(task="uavbench/grid-10x10-v0", obs_mode="cells", action_mode="cell")
    grid = uavbench.parallel_env(task="uavbench/grid-10x10-v0", obs_mode="grid", action_mode="cell")
    oc, _ = cells.reset()
    og, info = grid.reset()
    rng = np.random.default_rng(0)
    space = cells.observation_space("uav_0")
    assert space.shape == (100, len(CELL_FEATURES))
    n, j = len(cells.unwrapped.scenario.positions), 100
    for _ in range(6):
        x, g = oc["uav_0"], og["uav_0"].reshape(6, j)
        assert space.contains(x)
        np.testing.assert_allclose(x[:, 0] * n / j, g[2], atol=1e-4)        # believed counts
        np.testing.assert_allclose(x[:, 2], g[1], atol=1e-5)                # max AoI / T
        assert x[:, 7].sum() == 1.0 and x[np.argmax(g[3]), 7] == 1.0        # own cell
        target = int(rng.choice(np.flatnonzero(info["uav_0"]["action_mask"])))
        oc, *_ = cells.step({"uav_0": target})
        og, _, _, _, info = grid.step({"uav_0": target})


def test_gymnasium_check_env_passes_in_cells_mode() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(uavbench.AoIEnv(task="uavbench/grid-10x10-v0", obs_mode="cells", action_mode="cell"),
              skip_render_check=True)


def test_macro_reward_is_the_time_weighted_aoi_drop() -> None:
    params = make_task("uavbench/paper-v0", "test", 0).params
    fn = MacroAoIDrop(params, 1)
    w = params.weight_avg_aoi + params.weight_max_aoi
    r1 = fn({"t": [10.0], "avg_aoi": [10.0], "max_aoi": [10.0]}, np.array([False]))
    assert r1[0] == 0.0                                         # no reception: every AoI grew by dt
    r2 = fn({"t": [20.0], "avg_aoi": [15.0], "max_aoi": [20.0]}, np.array([True]))
    want = params.weight_avg_aoi * 5.0 / w * (params.horizon_s - 20.0) / params.horizon_s / 10.0
    assert r2[0] == pytest.approx(want, rel=1e-6)
    r3 = fn({"t": [5.0], "avg_aoi": [5.0], "max_aoi": [5.0]}, np.array([False]))   # a new episode after the end
    assert r3[0] == 0.0


def test_agent_trains_within_budget_acts_saves_and_evaluates(tmp_path) -> None:
    agent = make_agent("sb3-maskppo", overrides=TINY)
    train = [make_task("uavbench/grid-10x10-v0", "train", i) for i in range(2)]
    summary = agent.pretrain(train, budget_steps=600)
    assert 0 < summary["steps"] <= 600
    test = make_task("uavbench/grid-10x10-v0", "test", 0)
    out = agent.adapt(test, budget_steps=300)
    assert out["steps"] <= 300
    before = evaluate(agent, test, episodes=1).mean("J")
    assert np.isfinite(before)
    clone = copy.deepcopy(agent)
    assert evaluate(clone, test, episodes=1).mean("J") == before
    agent.save(tmp_path / "ck")
    loaded = load_saved_agent(tmp_path / "ck")
    assert type(loaded).__name__ == "MaskPPOAgent"
    assert evaluate(loaded, test, episodes=1).mean("J") == before


def test_a_damaged_checkpoint_is_refused(tmp_path) -> None:
    from uavbench.agents.checkpoint import CheckpointError

    agent = make_agent("sb3-maskppo", overrides=TINY)
    agent.pretrain([make_task("uavbench/grid-10x10-v0", "train", 0)], budget_steps=400)
    agent.save(tmp_path / "ck")
    (tmp_path / "ck" / "weights.pt").write_bytes(b"not torch")
    with pytest.raises(CheckpointError):
        load_saved_agent(tmp_path / "ck")


def test_unknown_override_is_an_error() -> None:
    with pytest.raises(ValueError, match="unknown sb3-maskppo override"):
        make_agent("sb3-maskppo", overrides={"n_env": 3})


def test_the_cost_reward_sums_to_minus_j_times_its_epochs() -> None:
    from uavbench.agents.training.macro_reward import MacroCost

    task = make_task("uavbench/grid-10x10-v0", "test", 0)
    p = task.params
    env = uavbench.AoIVectorEnv(1, sensor_positions=task.agent_layout, params=p, obs_mode="cells",
                                action_mode="cell", cell_mask="occupied", autoreset_mode="same_step")
    _, info = env.reset()
    reward = MacroCost(p, 1)
    rng = np.random.default_rng(1)
    total = 0.0
    while True:
        epochs = int(env.sim.objective_epochs[0])
        _, _, term, _, info = env.step(np.array([rng.choice(np.flatnonzero(info["action_mask"][0]))]))
        total += float(reward(info.get("final_info", info), term)[0])
        if term[0]:
            stats = info["episode"]
            break
    scale = 10.0 / ((p.weight_avg_aoi + p.weight_max_aoi) * p.horizon_s * p.max_decisions)
    j, steps = float(stats["J"][0]), int(stats["decision_epochs"][0])
    # J's numerator is J times the epochs within T: all of them, or all but the last (past T)
    assert any(total == pytest.approx(-scale * j * m, rel=1e-9) for m in (steps, steps - 1)), (total, j, steps)
    assert epochs > 0 and reward(info, np.array([False]))[0] <= 0.0


def test_the_env_reward_aoi_cost_is_the_agents_cost_reward() -> None:
    """`reward="aoi_cost"` (uavbench.REWARDS) pays per flight what sb3-maskppo's own cost reward computes."""
    from uavbench.agents.training.macro_reward import MacroCost

    task = make_task("uavbench/grid-10x10-v0", "test", 1)
    env = uavbench.AoIVectorEnv(1, sensor_positions=task.agent_layout, params=task.params, obs_mode="cells",
                                action_mode="cell", cell_mask="occupied", autoreset_mode="same_step",
                                reward="aoi_cost")
    _, info = env.reset()
    mine = MacroCost(task.params, 1)
    rng = np.random.default_rng(2)
    for _ in range(40):
        _, r, term, _, info = env.step(np.array([rng.choice(np.flatnonzero(info["action_mask"][0]))]))
        assert r[0] == pytest.approx(float(mine(info.get("final_info", info), term)[0]), rel=1e-6, abs=1e-9)  # float32
        assert r[0] <= 0.0
