"""`uavbench.REWARDS` and `reward=` on every env face (paper-v0): another reward changes the rewards, never J."""

from __future__ import annotations

import numpy as np
import pytest

import uavbench
from uavbench import REWARDS
from uavbench.bench.protocol.budget import EnvFactory, StepMeter, metering
from uavbench.core.rewards import RewardRegistry
from uavbench.tasks import make_task

TASK = "uavbench/paper-v0"
ACTIONS = np.random.default_rng(7).integers(0, 4, size=4000)


def _constant(step):
    return 2.5


def _parallel(reward, n_uavs=None):
    kwargs = {} if reward is None else {"reward": reward}
    if n_uavs is not None:
        kwargs["n_uavs"] = n_uavs
    env = uavbench.parallel_env(task=TASK, **kwargs)
    env.reset(seed=0)
    rewards, i = [], 0
    while env.agents:
        acts = {a: int(ACTIONS[(i + k) % len(ACTIONS)]) for k, a in enumerate(env.agents)}
        _, r, _, _, _ = env.step(acts)
        rewards.append([r[a] for a in env.possible_agents])
        i += 1
    return env.episode_stats()["J"], np.array(rewards)


def _single(reward):
    env = uavbench.AoIEnv(task=TASK, reward=reward)
    env.reset(seed=0)
    rewards, i, info = [], 0, {}
    while True:
        _, r, term, _, info = env.step(int(ACTIONS[i]))
        rewards.append(r)
        i += 1
        if term:
            return info["episode"]["J"], np.array(rewards)


def _vector(reward, make=None):
    env = make(reward) if make else uavbench.AoIVectorEnv(2, task=TASK, reward=reward)
    env.reset(seed=0)
    rewards, i = [], 0
    while True:
        _, r, term, _, info = env.step(np.array([ACTIONS[i], ACTIONS[i + 1]]))
        rewards.append(r)
        i += 1
        if term.all():
            return tuple(info["episode"]["J"]), np.array(rewards)


def _aec(reward):
    env = uavbench.env(task=TASK, reward=reward)
    env.reset(seed=0)
    rewards, i = [], 0
    for agent in env.agent_iter():
        _, r, term, trunc, _ = env.last()
        rewards.append(r)
        env.step(None if term or trunc else int(ACTIONS[i % len(ACTIONS)]))
        i += 1
    return env.unwrapped.episode_stats()["J"], np.array(rewards)


def _harness(reward):
    meter = StepMeter("pretrain", 10**7)
    factory = EnvFactory(meter)
    with metering(meter):
        return _vector(reward, make=lambda rw: factory([make_task(TASK, "test", 0)] * 2, "after", kind="vector",
                                                      num_envs=2, reward=rw))


FACES = {"parallel": _parallel, "single": _single, "vector": _vector, "aec": _aec, "harness": _harness}


@pytest.mark.parametrize("face", sorted(FACES))
def test_a_registered_alternative_and_a_callable_change_the_rewards_and_not_j(face):
    run = FACES[face]
    j_paper, r_paper = run("paper")
    j_drop, r_drop = run("aoi_drop")
    j_const, r_const = run(_constant)
    assert j_paper == j_drop == j_const  # the reward never changes the dynamics nor J
    assert r_paper.shape == r_drop.shape == r_const.shape
    assert not np.allclose(r_paper, r_drop)
    assert (r_drop >= 0).all() and (r_paper < 0).any()  # eq. 14 penalises out-of-area moves; the drop is >= 0
    if face != "aec":  # the AEC view's first `last()` of each agent is its reward before it acted (0)
        assert (r_const == 2.5).all()  # a constant broadcasts to every UAV of every copy
    else:
        assert set(np.unique(r_const)) <= {0.0, 2.5} and (r_const == 2.5).any()


def test_the_default_is_eq_14():
    assert REWARDS.default == "paper"
    j_default, r_default = _parallel(None)
    j_paper, r_paper = _parallel("paper")
    assert j_default == j_paper and np.array_equal(r_default, r_paper)


def test_aoi_drop_is_one_team_reward_per_copy_and_a_per_copy_array_broadcasts():
    _, r_drop = _parallel("aoi_drop", n_uavs=2)
    assert np.array_equal(r_drop[:, 0], r_drop[:, 1]) and r_drop.sum() > 0
    _, r_time = _parallel(lambda step: step.t, n_uavs=2)  # (B,) -> every UAV of the copy
    assert np.array_equal(r_time[:, 0], r_time[:, 1]) and (np.diff(r_time[:, 0]) >= 0).all()


def test_a_reward_that_does_not_broadcast_is_a_clear_error():
    env = uavbench.parallel_env(task=TASK, n_uavs=2, reward=lambda step: np.zeros(3))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"broadcast to \(B, K\)"):
        env.step({"uav_0": 0, "uav_1": 0})


def test_an_unknown_name_is_a_value_error_listing_the_names():
    for make in (uavbench.parallel_env, uavbench.AoIEnv, uavbench.env):
        with pytest.raises(ValueError, match="unknown reward 'shaped'; registered rewards: aoi_cost, aoi_drop, paper"):
            make(task=TASK, reward="shaped")
    with pytest.raises(ValueError, match="unknown reward"):
        uavbench.AoIVectorEnv(2, task=TASK, reward="shaped")
    with pytest.raises(TypeError, match="registered name"):
        uavbench.parallel_env(task=TASK, reward=3)


def test_a_registry_refuses_a_name_twice_and_a_reward_that_is_not_callable():
    reg = RewardRegistry("paper")
    reg.register("paper", _constant)
    with pytest.raises(ValueError, match="already registered"):
        reg.register("paper", _constant)
    with pytest.raises(TypeError, match="callable"):
        reg.register("other", 3)
    assert reg.names() == ("paper",) and "paper" in reg and len(reg) == 1


def _cell_episode(reward, face: str):
    """One episode of a fixed cycle of target cells under cell actions: (J, the rewards per step)."""
    targets = [5, 390, 17, 230, 399, 100]
    if face == "vector":
        env = uavbench.AoIVectorEnv(2, task=TASK, reward=reward, action_mode="cell")
        env.reset(seed=0)
        rewards, i, j = [], 0, [None, None]
        while None in j:  # the copies' flights differ, so their episodes end at different steps
            _, r, term, _, info = env.step(np.array([targets[i % 6], targets[(i + 1) % 6]]))
            rewards.append(np.where([x is None for x in j], r, 0.0))
            i += 1
            for b in np.flatnonzero(term):
                j[b] = j[b] if j[b] is not None else float(info["episode"]["J"][b])
        return tuple(j), np.array(rewards)
    env = uavbench.parallel_env(task=TASK, reward=reward, action_mode="cell")
    env.reset(seed=0)
    rewards, i = [], 0
    while env.agents:
        _, r, _, _, _ = env.step({a: targets[i % 6] for a in env.agents})
        rewards.append([r[a] for a in env.possible_agents])
        i += 1
    return env.episode_stats()["J"], np.array(rewards)


@pytest.mark.parametrize("face", ["parallel", "vector"])
def test_under_cell_actions_a_reward_reads_the_whole_flight_and_never_changes_j(face: str) -> None:
    j_paper, r_paper = _cell_episode(None, face)
    j_drop, r_drop = _cell_episode("aoi_drop", face)
    j_dt, r_dt = _cell_episode(lambda step: step.dt, face)
    assert j_paper == j_drop == j_dt
    assert not np.allclose(r_paper, r_drop)
    # a flight is one step of the reward: its dt is the flight's duration, so they add up to the episode's
    # length (>= T), not to the length of the flights' last moves
    horizon = make_task(TASK, "test", 0).params.horizon_s
    assert r_dt.sum(axis=0).min() >= horizon
