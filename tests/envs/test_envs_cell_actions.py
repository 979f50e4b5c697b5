"""`action_mode="cell"` ("fly to cell") on every face: the same dynamics, the checkers, masks, errors."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from cell_policies import MacroGreedy, masked_random
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, parallel_api_test

import uavbench
from uavbench.agents import evaluate, make_agent
from uavbench.bench import StepMeter, metering
from uavbench.bench.protocol.budget import EnvFactory
from uavbench.core.macro import path_move
from uavbench.tasks import make_task

SHORT = dict(horizon_s=300.0)
MODES = pytest.mark.parametrize("obs_mode", ["paper", "grid"])
TASKS = pytest.mark.parametrize("task", ["uavbench/paper-v0", "uavbench/fleet-k2-v0", "uavbench/fleet-k2-v1"])


def _random_episode(env, seed: int = 0):
    """Fly `env` (parallel, cell actions) with a masked random policy; (infos, rewards summed, steps)."""
    rng = np.random.default_rng(seed)
    _, infos = env.reset(seed=seed)
    total, steps = 0.0, 0
    while env.agents:
        actions = {a: masked_random(infos[a]["action_mask"], rng) for a in env.agents}
        _, rewards, _, _, infos = env.step(actions)
        total += sum(rewards.values())
        steps += 1
    return infos, total, steps


def test_greedy_as_cell_actions_gives_the_per_step_greedy_J_exactly():
    reference = evaluate(make_agent("greedy-max-aoi"), "uavbench/paper-v0", index=0, episodes=1).mean("J")
    env = uavbench.parallel_env(task="uavbench/paper-v0", action_mode="cell")
    env.reset()
    policy = MacroGreedy()
    steps = 0
    while env.agents:
        _, _, _, _, infos = env.step({"uav_0": policy(env)})
        steps += 1
    episode = infos["uav_0"]["episode"]
    assert episode["J"] == reference
    assert steps < episode["moves"] / 2   # a step is a flight of several moves


def test_a_fleet_flown_by_cells_is_the_same_moves_flown_per_step():
    """Random targets of two UAVs, replayed as their x-then-y moves per step: the same J, rewards, moves."""
    kwargs = dict(task="uavbench/fleet-k2-v0", **SHORT)
    env = uavbench.parallel_env(action_mode="cell", **kwargs)
    rng = np.random.default_rng(3)
    _, infos = env.reset()
    targets: list[list[int]] = [[], []]
    total = 0.0
    while env.agents:
        actions = {}
        for k, a in enumerate(env.agents):
            if infos[a]["ready"]:
                actions[a] = masked_random(infos[a]["action_mask"], rng)
                targets[k].append(actions[a])
        _, rewards, _, _, infos = env.step(actions)
        total += sum(rewards.values())
    macro = infos["uav_0"]["episode"]

    step_env = uavbench.parallel_env(**kwargs)
    _, infos = step_env.reset()
    c = step_env.params.cells_per_side
    current = [targets[0].pop(0), targets[1].pop(0)]
    step_total = 0.0
    while step_env.agents:
        actions = {}
        for k, a in enumerate(step_env.agents):
            if infos[a]["ready"]:
                cell = int(step_env.sim.uav_cell[0, k])
                if cell == current[k]:
                    current[k] = targets[k].pop(0)
                actions[a] = int(path_move(np.int64(cell), np.int64(current[k]), c))
        _, rewards, _, _, infos = step_env.step(actions)
        step_total += sum(rewards.values())
    per_step = infos["uav_0"]["episode"]
    assert macro["J"] == per_step["J"] and macro["moves"] == per_step["moves"]
    assert macro["decision_epochs"] == per_step["decision_epochs"]
    assert total == pytest.approx(step_total, rel=1e-12)


@TASKS
@MODES
def test_pettingzoo_checkers_pass_with_cell_actions(task, obs_mode):
    env = uavbench.parallel_env(task=task, obs_mode=obs_mode, action_mode="cell", **SHORT)
    assert all(env.action_space(a) == gymnasium.spaces.Discrete(400) for a in env.possible_agents)
    parallel_api_test(env, num_cycles=200)
    api_test(uavbench.env(task=task, obs_mode=obs_mode, action_mode="cell", **SHORT), num_cycles=200)


@MODES
@pytest.mark.parametrize("task", ["uavbench/paper-v0", "uavbench/paper-v1"])
def test_gymnasium_check_env_with_cell_actions(task, obs_mode):
    # Gymnasium's checker draws unmasked actions (its seeded draws never hit the one forbidden cell here)
    env = uavbench.AoIEnv(task=task, obs_mode=obs_mode, action_mode="cell", **SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        gym_check_env(env, skip_render_check=True)
    occupied = uavbench.AoIEnv(task=task, obs_mode=obs_mode, action_mode="cell", cell_mask="occupied", **SHORT)
    _, info = occupied.reset()
    assert occupied.action_space.n == 400 and info["action_mask"].shape == (400,)
    assert np.array_equal(occupied.action_masks(), info["action_mask"].astype(bool))
    assert 0 < info["action_mask"].sum() < 399


@pytest.mark.parametrize("task, cell_mask", [("uavbench/paper-v0", "any"), ("uavbench/fleet-k2-v0", "occupied"),
                                             ("uavbench/fleet-k4-v1", "occupied")])
def test_a_masked_random_policy_ends_with_a_finite_J(task, cell_mask):
    infos, total, steps = _random_episode(uavbench.parallel_env(task=task, action_mode="cell", cell_mask=cell_mask))
    episode = infos["uav_0"]["episode"]
    assert np.isfinite(episode["J"]) and episode["t_end"] >= 1800.0 and episode["out_of_area_moves"] == 0
    assert np.isfinite(total) and total > 0 and steps > 10


def test_a_flying_uav_allows_only_the_placeholder_and_its_action_is_ignored():
    env = uavbench.parallel_env(task="uavbench/fleet-k2-v0", action_mode="cell")
    _, infos = env.reset()
    _, _, _, _, infos = env.step({"uav_0": 19, "uav_1": 399})   # (19, 0) arrives first
    assert infos["uav_0"]["ready"] and not infos["uav_1"]["ready"]
    busy = infos["uav_1"]["action_mask"]
    assert busy[0] == 1 and busy.sum() == 1
    ready = infos["uav_0"]["action_mask"]
    assert ready.sum() == 399 and ready[19] == 0   # every cell but its own
    _, rewards, _, _, infos = env.step({"uav_0": 18, "uav_1": 0})   # one move left; uav_1's 0 is ignored
    assert rewards["uav_1"] == 0.0 and rewards["uav_0"] > 0 and not infos["uav_1"]["ready"]
    assert env.sim.uav_cell[0].tolist() == [18, 39]   # uav_1: 19 moves right (x first), then up to (19, 1)


def test_the_occupied_mask_reads_the_belief_not_the_truth():
    """Under "discover" a cell the prior fills but the truth does not is allowed until sensed, and vice versa."""
    params = dict(cell_side_m=250.0, area_side_m=1000.0, horizon_s=200.0)   # 4 x 4 cells
    truth = np.array([[875.0, 125.0], [125.0, 875.0]])                       # cells 3 and 12
    prior = np.array([[375.0, 125.0], [125.0, 875.0]])                       # cells 1 and 12
    env = uavbench.parallel_env(sensor_positions=truth, prior_positions=prior, action_mode="cell",
                                cell_mask="occupied", coverage_radius_m=180.0, **params)
    _, infos = env.reset()
    assert np.flatnonzero(infos["uav_0"]["action_mask"]).tolist() == [1, 12]
    _, _, _, _, infos = env.step({"uav_0": 1})          # senses cell 1: its sensor is not there
    assert np.flatnonzero(infos["uav_0"]["action_mask"]).tolist() == [12]
    with pytest.raises(ValueError, match="uav_0.*cell 3 .*forbids: no sensor is believed to be there"):
        env.step({"uav_0": 3})


def test_cell_action_errors_name_what_is_wrong():
    env = uavbench.parallel_env(task="uavbench/fleet-k2-v0", action_mode="cell")
    env.reset()
    with pytest.raises(ValueError, match=r"uav_1.*cell 0 \(col 0, row 0\).*forbids: it is the UAV's own cell"):
        env.step({"uav_0": 5, "uav_1": 0})
    with pytest.raises(ValueError, match=r"action of uav_0 must be in 0\.\.399 \(a target cell"):
        env.step({"uav_0": 400, "uav_1": 5})
    with pytest.raises(ValueError, match=r"action_mode must be one of \('step', 'cell'\), got 'cells'"):
        uavbench.parallel_env(action_mode="cells")
    with pytest.raises(ValueError, match=r"cell_mask must be one of \('any', 'occupied'\)"):
        uavbench.AoIEnv(action_mode="cell", cell_mask="free")
    with pytest.raises(ValueError, match="cell_mask='occupied' goes with action_mode='cell'"):
        uavbench.AoIVectorEnv(2, cell_mask="occupied")
    vec = uavbench.AoIVectorEnv(2, action_mode="cell")
    vec.reset()
    with pytest.raises(ValueError, match=r"UAV 0 of copy 1 is cell 0 .*own cell"):
        vec.step(np.array([3, 0]))


def test_vector_env_with_cell_actions_matches_the_scalar_env():
    kwargs = dict(task="uavbench/paper-v0", action_mode="cell", horizon_s=100.0)
    vec = uavbench.AoIVectorEnv(3, autoreset_mode="same_step", **kwargs)
    single = uavbench.AoIEnv(**kwargs)
    obs, infos = vec.reset(seed=0)
    s_obs, s_info = single.reset()
    rng = np.random.default_rng(1)
    for _ in range(200):
        assert infos["action_mask"].shape == (3, 400) and np.array_equal(infos["action_mask"][0], s_info["action_mask"])
        acts = np.array([masked_random(m, rng) for m in infos["action_mask"]])
        obs, rewards, terminated, _, infos = vec.step(acts)
        s_obs, s_reward, s_term, _, s_info = single.step(int(acts[0]))
        assert rewards[0] == s_reward and terminated[0] == s_term
        if s_term:
            assert infos["episode"]["J"][0] == s_info["episode"]["J"]
            assert np.array_equal(infos["final_obs"][0], s_obs)
            s_obs, s_info = single.reset()
            break
        assert np.array_equal(obs[0], s_obs)
    assert s_term, "no episode ended"
    assert np.array_equal(obs[0], s_obs)   # autoreset in the same step: the start state again


def test_vector_env_with_cell_actions_next_step_autoreset():
    vec = uavbench.AoIVectorEnv(2, task="uavbench/paper-v0", action_mode="cell", horizon_s=60.0)
    first, infos = vec.reset()
    rng = np.random.default_rng(2)
    terminated = np.zeros(2, dtype=bool)
    while not terminated.any():
        obs, rewards, terminated, _, infos = vec.step(np.array([masked_random(m, rng) for m in infos["action_mask"]]))
    done = int(np.flatnonzero(terminated)[0])
    obs, rewards, terminated, _, infos = vec.step(np.array([masked_random(m, rng) for m in infos["action_mask"]]))
    assert rewards[done] == 0.0 and not terminated[done] and np.array_equal(obs[done], first[done])
    assert infos["action_mask"][done].sum() == 399


def test_env_factory_makes_cell_envs_metered_in_simulator_moves():
    task = make_task("uavbench/fleet-k2-v0", "train", 0)
    meter = StepMeter("pretrain", 10_000)
    factory = EnvFactory(meter)
    with metering(meter):
        env = factory(task, kind="parallel", action_mode="cell")
        _, infos = env.reset()
        assert env.action_space("uav_0").n == 400
        _, _, _, _, infos = env.step({"uav_0": 399, "uav_1": 19})
        assert meter.used == env.unwrapped.sim.moves.sum() > 19   # uav_1 flew 19 moves, uav_0 is on its way
        vec = factory([make_task("uavbench/paper-v0", "train", 0)] * 2, kind="vector", action_mode="cell")
        _, infos = vec.reset()
        used = meter.used
        vec.step(np.array([2, 20]))
        assert meter.used == used + 2 + 1   # two moves right, one up


def test_a_budget_stops_a_flight_after_exactly_its_moves():
    """The meter is charged before every simulator step of a flight, so it refuses the move past the budget."""
    from uavbench.bench import BudgetExceeded

    task = make_task("uavbench/paper-v0", "train", 0)
    meter = StepMeter("pretrain", 10)
    with metering(meter):
        env = EnvFactory(meter)(task, kind="single", action_mode="cell")
        env.reset()
        with pytest.raises(BudgetExceeded, match="would exceed the budget"):
            env.step(19)                                   # 19 moves right, the budget holds 10
        assert meter.used == 10 and env.unwrapped._session.sim.moves.sum() == 10
