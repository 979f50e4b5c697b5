"""Conformance with the PettingZoo, Gymnasium and Stable-Baselines3 checkers, and the vector env."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, parallel_api_test, render_test, seed_test

import uavbench

SMALL = dict(n_sensors=30, horizon_s=200.0)
FLEETS = pytest.mark.parametrize("n_uavs", [1, 3])
MODES = pytest.mark.parametrize("obs_mode", ["paper", "grid"])


# ---------------------------------------------------------------------------- PettingZoo
@FLEETS
@MODES
def test_parallel_api(n_uavs, obs_mode):
    env = uavbench.parallel_env(n_uavs=n_uavs, obs_mode=obs_mode, **SMALL)
    parallel_api_test(env, num_cycles=400)


@FLEETS
def test_parallel_and_aec_api_with_flat_info(n_uavs):
    """`flat_info=True` (the form TorchRL and BenchMARL need) passes PettingZoo's checkers too."""
    parallel_api_test(uavbench.parallel_env(n_uavs=n_uavs, flat_info=True, **SMALL), num_cycles=400)
    api_test(uavbench.env(n_uavs=n_uavs, flat_info=True, **SMALL), num_cycles=400)


@FLEETS
@MODES
def test_aec_api(n_uavs, obs_mode):
    env = uavbench.env(n_uavs=n_uavs, obs_mode=obs_mode, **SMALL)
    api_test(env, num_cycles=400)


@FLEETS
@MODES
def test_aec_seed(n_uavs, obs_mode):
    seed_test(lambda: uavbench.env(n_uavs=n_uavs, obs_mode=obs_mode, **SMALL), num_cycles=300)


@FLEETS
@MODES
def test_render(n_uavs, obs_mode):
    def make(render_mode=None):
        return uavbench.env(n_uavs=n_uavs, obs_mode=obs_mode, render_mode=render_mode, **SMALL)

    render_test(make)


@FLEETS
def test_parallel_render_rgb_array_frame(n_uavs):
    env = uavbench.parallel_env(n_uavs=n_uavs, render_mode="rgb_array", **SMALL)
    env.reset()
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.step({a: 0 for a in env.agents})
    frame2 = env.render()
    assert frame2.shape == frame.shape
    env.close()


def test_render_without_mode_warns_and_returns_none():
    env = uavbench.AoIEnv(**SMALL)
    env.reset()
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_agents_and_spaces():
    env = uavbench.parallel_env(n_uavs=3, **SMALL)
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2"]
    assert env.agents == []
    env.reset()
    assert env.agents == env.possible_agents
    j = 20 * 20
    for a in env.possible_agents:
        assert env.action_space(a) == gymnasium.spaces.Discrete(4)
        space = env.observation_space(a)
        assert space.dtype == np.float32
        assert space.shape == (30 + 2 * j + 1 + 2 * 2,)  # N + 2J + 1 + 2(K-1)
    grid = uavbench.parallel_env(n_uavs=3, obs_mode="grid", **SMALL)
    assert grid.observation_space("uav_0").shape == (6, 20, 20)


# ---------------------------------------------------------------------------- Gymnasium / SB3
@MODES
def test_gymnasium_check_env(obs_mode):
    env = uavbench.AoIEnv(obs_mode=obs_mode, **SMALL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        gym_check_env(env, skip_render_check=True)


@MODES
def test_gymnasium_check_env_through_make(obs_mode):
    env_id = "uavbench/AoI-v0" if obs_mode == "paper" else "uavbench/AoIGrid-v0"
    env = gymnasium.make(env_id, render_mode="rgb_array", **SMALL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        gym_check_env(env.unwrapped)
    env.close()


@MODES
def test_stable_baselines3_check_env(obs_mode):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = uavbench.AoIEnv(obs_mode=obs_mode, **SMALL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3 warns that a (6, C, C) float Box is no uint8 image
        sb3_env_checker.check_env(env, warn=True)


def test_gymnasium_make_default_id():
    env = gymnasium.make("uavbench/AoI-v0")
    assert isinstance(env.unwrapped, uavbench.AoIEnv)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs.shape == (120 + 2 * 400 + 1,)  # 120 SNs by default
    obs, reward, term, trunc, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and term is False and trunc is False
    assert info["t"] == pytest.approx(2.6, abs=0.1)
    env.close()


def test_gymnasium_make_grid_id():
    env = gymnasium.make("uavbench/AoIGrid-v0", **SMALL)
    obs, _ = env.reset()
    assert obs.shape == (6, 20, 20)


def test_gymnasium_make_episode_runs_to_T():
    env = gymnasium.make("uavbench/AoI-v0", **SMALL)
    env.reset(seed=1)
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(env.action_space.sample())
        steps += 1
        assert not trunc
        if term:
            break
    assert info["t"] >= 200.0
    assert info["episode"]["decision_epochs"] == steps
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(0)


# ---------------------------------------------------------------------------- vector env
NEXT_STEP = gymnasium.vector.AutoresetMode.NEXT_STEP
SAME_STEP = gymnasium.vector.AutoresetMode.SAME_STEP


def _make_vec(mode=None, num_envs=4, **kw):
    extra = {} if mode is None else {"autoreset_mode": mode}
    return gymnasium.make_vec("uavbench/AoI-v0", num_envs=num_envs, vectorization_mode="vector_entry_point",
                              **extra, **SMALL, **kw)


def test_make_vec_returns_the_vector_env():
    venv = _make_vec()
    assert isinstance(venv, uavbench.AoIVectorEnv)
    assert venv.num_envs == 4
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (4,) + venv.single_observation_space.shape
    assert venv.observation_space.contains(obs)
    obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
    assert obs.shape[0] == rew.shape[0] == term.shape[0] == trunc.shape[0] == 4
    assert rew.dtype.kind == "f" and term.dtype == bool and trunc.dtype == bool
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP


def _scalar_envs(n):
    return [uavbench.AoIEnv(**SMALL) for _ in range(n)]


def _policy(step, i):
    return (step * 7 + i * 3 + step // 5) % 4


def test_vector_env_next_step_autoreset():
    """Gymnasium's next-step autoreset: after a termination, the next step returns the reset
    observation with reward 0 and terminated False, ignoring that copy's action."""
    venv = _make_vec(NEXT_STEP)
    scalars = _scalar_envs(4)
    obs, _ = venv.reset(seed=0)
    for i, e in enumerate(scalars):
        o, _ = e.reset()
        np.testing.assert_array_equal(obs[i], o)
    reset_obs = obs[0].copy()
    pending = [False] * 4
    terminations = 0
    autoresets = 0
    for step in range(220):
        actions = np.array([_policy(step, i) for i in range(4)])
        obs, rew, term, trunc, infos = venv.step(actions)
        assert not trunc.any()
        for i, e in enumerate(scalars):
            if pending[i]:
                o, _ = e.reset()
                np.testing.assert_array_equal(obs[i], o)
                np.testing.assert_array_equal(obs[i], reset_obs)
                assert rew[i] == 0.0 and not term[i]
                pending[i] = False
                autoresets += 1
                continue
            o, r, t, _, info = e.step(int(actions[i]))
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r and term[i] == t
            if t:
                assert infos["_episode"][i]
                assert infos["episode"]["J"][i] == info["episode"]["J"]
                assert infos["episode"]["time_avg_aoi"][i] == info["episode"]["time_avg_aoi"]
                pending[i] = True
                terminations += 1
    assert terminations >= 4 and autoresets >= 4


def test_vector_env_same_step_autoreset():
    """Gymnasium's same-step autoreset: the terminating step returns the reset observation and
    puts the final observation in infos["final_obs"] (masked by infos["_final_obs"])."""
    venv = _make_vec(SAME_STEP)
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    scalars = _scalar_envs(4)
    obs, _ = venv.reset(seed=0)
    for e in scalars:
        e.reset()
    terminations = 0
    for step in range(170):
        actions = np.array([_policy(step, i) for i in range(4)])
        obs, rew, term, trunc, infos = venv.step(actions)
        for i, e in enumerate(scalars):
            o, r, t, _, info = e.step(int(actions[i]))
            assert rew[i] == r and term[i] == t
            if t:
                terminations += 1
                assert infos["_final_obs"][i]
                np.testing.assert_array_equal(infos["final_obs"][i], o)
                assert infos["episode"]["J"][i] == info["episode"]["J"]
                o, _ = e.reset()
                np.testing.assert_array_equal(obs[i], o)
            else:
                np.testing.assert_array_equal(obs[i], o)
                if "_final_obs" in infos:
                    assert not infos["_final_obs"][i]
    assert terminations >= 4


def test_vector_env_same_step_final_info():
    venv = _make_vec(SAME_STEP, num_envs=2)
    venv.reset(seed=0)
    for _ in range(200):
        _, _, term, _, infos = venv.step(np.zeros(2, dtype=np.int64))
        if term.any():
            break
    assert term.any()
    assert "final_info" in infos and "_final_info" in infos


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_accepts_gymnasium_mode_strings(mode):
    venv = uavbench.AoIVectorEnv(2, autoreset_mode=mode, **SMALL)
    assert venv.metadata["autoreset_mode"].value == mode


def test_vector_env_rejects_disabled_autoreset():
    with pytest.raises(ValueError, match="autoreset_mode"):
        uavbench.AoIVectorEnv(2, autoreset_mode=gymnasium.vector.AutoresetMode.DISABLED, **SMALL)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_vector_env_accepts_documented_mode_strings(mode):
    uavbench.AoIVectorEnv(2, autoreset_mode=mode, **SMALL)


def test_vector_env_with_own_layouts_matches_scalar_envs():
    rng = np.random.default_rng(5)
    layouts = [rng.uniform(0, 1000, size=(20, 2)) for _ in range(3)]
    venv = uavbench.AoIVectorEnv(3, layouts=layouts, horizon_s=100.0, obs_mode="grid")
    scalars = [uavbench.AoIEnv(sensor_positions=l, horizon_s=100.0, obs_mode="grid") for l in layouts]
    obs, _ = venv.reset()
    for i, e in enumerate(scalars):
        np.testing.assert_array_equal(obs[i], e.reset()[0])
    for step in range(30):
        actions = np.array([_policy(step, i) for i in range(3)])
        obs, rew, term, _, _ = venv.step(actions)
        for i, e in enumerate(scalars):
            o, r, t, _, _ = e.step(int(actions[i]))
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r and term[i] == t


# ---------------------------------------------------------------------------- the "discover" model (v1 ids)
def _discover_kwargs(n_uavs: int) -> dict:
    """A small map of one's own whose deployment map (prior) differs from the truth."""
    rng = np.random.default_rng(5)
    truth = rng.uniform(0, 1000.0, size=(30, 2))
    prior = truth.copy()
    prior[:10] = rng.uniform(0, 1000.0, size=(10, 2))
    return dict(n_uavs=n_uavs, sensor_positions=truth, prior_positions=prior, horizon_s=200.0)


@FLEETS
@MODES
def test_discover_envs_pass_pettingzoo_checkers(n_uavs, obs_mode):
    parallel_api_test(uavbench.parallel_env(obs_mode=obs_mode, **_discover_kwargs(n_uavs)), num_cycles=400)
    api_test(uavbench.env(obs_mode=obs_mode, **_discover_kwargs(n_uavs)), num_cycles=400)
    seed_test(lambda: uavbench.env(obs_mode=obs_mode, **_discover_kwargs(n_uavs)), num_cycles=300)


@MODES
def test_discover_envs_pass_gymnasium_checkers(obs_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        gym_check_env(uavbench.AoIEnv(obs_mode=obs_mode, **_discover_kwargs(1)), skip_render_check=True)
        env = gymnasium.make("uavbench/disaster-severe-v1", obs_mode=obs_mode)
        gym_check_env(env.unwrapped, skip_render_check=True)
    vec = gymnasium.make_vec("uavbench/AoI-v0", num_envs=3, vectorization_mode="vector_entry_point",
                             task="uavbench/paper-v1", obs_mode=obs_mode)
    obs, _ = vec.reset(seed=0)
    assert vec.observation_space.contains(obs) and vec.unwrapped.scenario.information == "discover"
    for _ in range(5):
        obs, *_ = vec.step(vec.action_space.sample())
    assert vec.observation_space.contains(obs)
