"""The learned references' training reward: hand-computed AoI drops, and its alignment with J."""

from __future__ import annotations

import numpy as np
import pytest

from uavbench import REWARDS, SystemParams
from uavbench.agents.training.training_reward import TRAIN_REWARDS, TrainingReward
from uavbench.envs.vector import AoIVectorEnv

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
MOVE_S = 0.1 + 50.0 / 20.0  # phi + l / v of Table I


def _env(positions, **params):
    p = SystemParams(**params)
    return AoIVectorEnv(1, sensor_positions=np.asarray(positions, dtype=float), params=p, autoreset_mode="same_step"), p


def test_paper_mode_passes_the_env_reward_through():
    env, p = _env([[75.0, 25.0]])
    env.reset(seed=0)
    shaper = TrainingReward("paper", p, 1)
    _, r, term, _, info = env.step(np.array([RIGHT]))
    assert shaper(r, info, term) == pytest.approx(r)


def test_a_move_that_collects_is_rewarded_by_the_weighted_aoi_it_removes():
    """One sensor in cell (1, 0). Moving there at t = 0 the sensor (AoI 0 + 2.6 s by arrival)
    samples on arrival, so the move removes 2.6 s of AoI from the average and the maximum:
    drop = (eps1 + eps2) * 2.6 s, reward = 2.6 s * (T - t) / T / 10 s. Moving on into an
    empty cell removes nothing: reward 0. An out-of-area move removes nothing either."""
    env, p = _env([[75.0, 25.0]])
    env.reset(seed=0)
    shaper = TrainingReward("aoi_drop", p, 1)
    _, r, term, _, info = env.step(np.array([RIGHT]))
    t = float(info["t"][0])
    assert t > MOVE_S  # the hover (upload) after the flight
    assert shaper(r, info, term)[0] == pytest.approx(MOVE_S * (p.horizon_s - t) / p.horizon_s / 10.0, rel=1e-9)
    _, r, term, _, info = env.step(np.array([RIGHT]))  # cell (2, 0): no sensor
    assert shaper(r, info, term)[0] == pytest.approx(0.0, abs=1e-9)
    _, r, term, _, info = env.step(np.array([DOWN]))  # would leave the area
    assert bool(info["out_of_bounds"][0])
    assert shaper(r, info, term)[0] == pytest.approx(0.0, abs=1e-9)


def test_a_second_visit_removes_all_the_aoi_accrued_since_the_first_sample():
    """Collect, move away, come back. On return the sensor's AoI would have been t - 2.6 s (its
    sample was at 2.6 s) and is xi = dt - 2.6 s after the upload, so the move removes
    t - dt = the end time of the previous move, weighted by the time left."""
    env, p = _env([[75.0, 25.0]])
    env.reset(seed=0)
    shaper = TrainingReward("aoi_drop", p, 1)
    for action in (RIGHT, RIGHT):  # collect, then away
        _, r, term, _, info = env.step(np.array([action]))
        shaper(r, info, term)
    _, r, term, _, info = env.step(np.array([LEFT]))  # back over the sensor
    t, dt = float(info["t"][0]), float(info["dt"][0])
    removed = t - dt
    assert removed == pytest.approx(2 * MOVE_S + (dt - MOVE_S), rel=1e-9)  # before it: two moves, one upload (8.8 ms)
    assert shaper(r, info, term)[0] == pytest.approx(removed * (p.horizon_s - t) / p.horizon_s / 10.0, rel=1e-9)


def test_the_undiscounted_return_ranks_policies_as_j_does():
    """Summed over an episode, the AoI-drop reward is (up to the near-constant number of epochs)
    a decreasing function of J: a policy that tours the sensors beats one that never collects."""
    positions = [[75.0, 25.0], [75.0, 75.0], [25.0, 75.0]]
    env, p = _env(positions, horizon_s=120.0)
    results = {}
    for name, cycle in {"tour": [RIGHT, UP, LEFT, DOWN], "idle": [DOWN, LEFT]}.items():
        env.reset(seed=0)
        shaper = TrainingReward("aoi_drop", p, 1)
        total, k = 0.0, 0
        while True:
            _, r, term, _, info = env.step(np.array([cycle[k % len(cycle)]]))
            total += float(shaper(r, info, term)[0])
            k += 1
            if term[0]:
                results[name] = (total, float(info["episode"]["J"][0]))
                break
    assert results["tour"][1] < results["idle"][1]
    assert results["tour"][0] > results["idle"][0] == pytest.approx(0.0, abs=1e-9)


def test_terminal_steps_reset_the_memory_for_the_next_episode():
    env, p = _env([[75.0, 25.0]], horizon_s=10.0)
    env.reset(seed=0)
    shaper = TrainingReward("aoi_drop", p, 1)
    while True:
        _, r, term, _, info = env.step(np.array([LEFT]))  # bump the wall until T
        shaper(r, info, term)
        if term[0]:
            break
    _, r, term, _, info = env.step(np.array([RIGHT]))  # first move of the next episode: collects 2.6 s
    t = float(info["t"][0])
    assert shaper(r, info, term)[0] == pytest.approx(MOVE_S * (p.horizon_s - t) / p.horizon_s / 10.0, rel=1e-9)


def test_an_unknown_mode_is_named():
    with pytest.raises(ValueError, match="train_reward must be one of"):
        TrainingReward("shaped", SystemParams(), 1)
    assert set(TRAIN_REWARDS) == {"paper", "aoi_drop", "aoi_cost"} == set(REWARDS.names())


def test_agents_validate_their_training_reward_and_act_mode():
    from uavbench.agents.mldrl.config import MLDRLConfig
    from uavbench.agents.sb3 import SB3Agent

    with pytest.raises(ValueError, match="MLDRLConfig.train_reward must be one of"):
        MLDRLConfig(train_reward="dense")
    with pytest.raises(ValueError, match="train_reward must be one of"):
        SB3Agent(algo="ppo", tier="smoke", overrides={"train_reward": "dense"})
    with pytest.raises(ValueError, match="act_mode must be 'greedy' or 'sample'"):
        SB3Agent(algo="a2c", tier="smoke", overrides={"act_mode": "argmax"})
    with pytest.raises(ValueError, match="DQN acts greedily"):
        SB3Agent(algo="dqn", tier="smoke", overrides={"act_mode": "sample"})
    with pytest.raises(ValueError, match="train_reward must be one of"):
        from uavbench.agents.sb3 import SharedPPOAgent

        SharedPPOAgent(algo="ppo", transfer=False, tier="smoke", overrides={"train_reward": "dense"})
