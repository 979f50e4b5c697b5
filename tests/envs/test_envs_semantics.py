"""What the env faces show: observation contents (paper and grid), infos, resets, episode end."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import uavbench

from aoi_reference import xi_of

L = 150.0
T = 100.0


def _centres(c=3, l=50.0):
    return [((j % c + 0.5) * l, (j // c + 0.5) * l) for j in range(c * c)]


# ---------------------------------------------------------------------------- paper observation
def test_paper_observation_layout_single_uav():
    pos = [[75.0, 25.0], [125.0, 125.0]]
    env = uavbench.AoIEnv(sensor_positions=pos, area_side_m=L, horizon_s=T)
    obs, _ = env.reset()
    n, j = 2, 9
    assert obs.shape == (n + 2 * j + 1,) and obs.dtype == np.float32
    np.testing.assert_array_equal(obs[:n], 0.0)
    expected = []
    for cx, cy in _centres():
        expected += [(cx - 25.0) / L, (cy - 25.0) / L]  # x then y for every cell, from the hangar
    np.testing.assert_allclose(obs[n : n + 2 * j], expected, atol=1e-7)
    assert obs[-1] == pytest.approx(1.0)
    obs, _, _, _, info = env.step(3)  # -> cell (1, 0), centre (75, 25): collects SN 0
    t = 2.6 + xi_of(0.0)
    np.testing.assert_allclose(obs[:n], [xi_of(0.0) / T, t / T], rtol=1e-5)
    expected = []
    for cx, cy in _centres():
        expected += [(cx - 75.0) / L, (cy - 25.0) / L]
    np.testing.assert_allclose(obs[n : n + 2 * j], expected, atol=1e-7)
    assert obs[-1] == pytest.approx((T - t) / T, rel=1e-6)


def test_paper_observation_other_uavs_offsets():
    env = uavbench.parallel_env(n_uavs=3, sensor_positions=[[125.0, 125.0]], area_side_m=L, horizon_s=T)
    env.reset()
    obs, _, _, _, _ = env.step({"uav_0": 0, "uav_1": 3, "uav_2": 1})  # -> (0,1), (1,0), stays (0,0)
    n, j = 1, 9
    base = n + 2 * j + 1
    pos = {"uav_0": (25.0, 75.0), "uav_1": (75.0, 25.0), "uav_2": (25.0, 25.0)}
    for a, o in obs.items():
        assert o.shape == (base + 4,)
        others = [b for b in env.possible_agents if b != a]
        exp = []
        for b in others:
            exp += [(pos[b][0] - pos[a][0]) / L, (pos[b][1] - pos[a][1]) / L]
        np.testing.assert_allclose(o[base:], exp, atol=1e-7)


# ---------------------------------------------------------------------------- grid observation
def test_grid_observation_channels():
    # cell (1, 0): SNs 0, 1; cell (2, 2): SN 2; cell (0, 1): SN 3
    pos = [[75.0, 25.0], [60.0, 10.0], [125.0, 125.0], [25.0, 75.0]]
    env = uavbench.parallel_env(n_uavs=2, sensor_positions=pos, area_side_m=L, horizon_s=T, obs_mode="grid")
    obs, _ = env.reset()
    o = obs["uav_0"]
    assert o.shape == (6, 3, 3) and o.dtype == np.float32
    counts = np.zeros((3, 3))
    counts[0, 1], counts[2, 2], counts[1, 0] = 2, 1, 1  # [row, col]
    np.testing.assert_array_equal(o[2], counts)
    np.testing.assert_array_equal(o[0], 0.0)
    np.testing.assert_array_equal(o[1], 0.0)
    hangar = np.zeros((3, 3))
    hangar[0, 0] = 1
    np.testing.assert_array_equal(o[3], hangar)
    np.testing.assert_array_equal(o[4], hangar)  # the other UAV is at the hangar too
    np.testing.assert_array_equal(o[5], 1.0)
    # both right: both collect cell (1, 0) (SNs 0 then 1); t = 2.6 + xi0 + xi1
    x0, x1 = xi_of(0.0), xi_of(math.hypot(15.0, 15.0))
    obs, _, _, _, _ = env.step({"uav_0": 3, "uav_1": 3})
    t = 2.6 + x0 + x1
    o = obs["uav_1"]
    mean = np.zeros((3, 3))
    mx = np.zeros((3, 3))
    mean[0, 1], mx[0, 1] = (x0 + x1 + x1) / 2 / T, (x0 + x1) / T
    mean[2, 2] = mx[2, 2] = t / T
    mean[1, 0] = mx[1, 0] = t / T
    np.testing.assert_allclose(o[0], mean, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(o[1], mx, rtol=1e-5, atol=1e-9)
    me = np.zeros((3, 3))
    me[0, 1] = 1
    np.testing.assert_array_equal(o[3], me)
    np.testing.assert_array_equal(o[4], me)  # uav_0 is over the same cell
    np.testing.assert_allclose(o[5], (T - t) / T, rtol=1e-6)


# ---------------------------------------------------------------------------- infos, resets
def test_infos_keys_and_types():
    env = uavbench.parallel_env(n_uavs=2, n_sensors=10, horizon_s=20.0)
    _, infos = env.reset()
    for a, info in infos.items():
        assert info["t"] == 0.0 and info["dt"] == 0.0
        assert info["avg_aoi"] == 0.0 and info["max_aoi"] == 0.0
        assert info["ready"] is True and info["out_of_bounds"] is False
        assert info["action_mask"].dtype == np.int8 and info["action_mask"].tolist() == [1, 1, 1, 1]
    while env.agents:
        _, rew, term, trunc, infos = env.step({a: 0 for a in env.agents})
        assert all(isinstance(r, float) for r in rew.values())
        assert not any(trunc.values())
    for info in infos.values():
        ep = info["episode"]
        assert set(ep) >= {"J", "time_avg_aoi", "time_max_aoi", "moves", "out_of_area_moves", "decision_epochs"}
    assert env.agents == []


def test_reset_restarts_the_same_episode():
    env = uavbench.AoIEnv(n_sensors=15, horizon_s=30.0, seed=4)
    first = []
    o, _ = env.reset()
    first.append(o)
    for a in [0, 3, 3, 0, 1, 2] * 5:
        o, r, term, _, _ = env.step(a)
        first.append((o, r))
        if term:
            break
    o, info = env.reset()
    np.testing.assert_array_equal(o, first[0])
    assert info["t"] == 0.0
    for a, (o_prev, r_prev) in zip([0, 3, 3, 0, 1, 2] * 5, first[1:]):
        o, r, _, _, _ = env.step(a)
        np.testing.assert_array_equal(o, o_prev)
        assert r == r_prev


def test_reset_mid_episode():
    env = uavbench.parallel_env(n_uavs=2, n_sensors=8, horizon_s=50.0)
    obs0, _ = env.reset()
    env.step({"uav_0": 0, "uav_1": 3})
    obs, infos = env.reset()
    for a in env.possible_agents:
        np.testing.assert_array_equal(obs[a], obs0[a])
        assert infos[a]["t"] == 0.0 and infos[a]["ready"]


def test_observations_are_copies():
    env = uavbench.AoIEnv(n_sensors=5, horizon_s=30.0)
    o0, _ = env.reset()
    keep = o0.copy()
    env.step(0)
    np.testing.assert_array_equal(o0, keep)


def test_an_episode_emits_no_warnings():
    env = uavbench.parallel_env(n_uavs=2, n_sensors=40, horizon_s=60.0, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=1)
        while env.agents:
            env.step({a: env.action_space(a).sample() for a in env.agents})


def test_aec_view_busy_agent():
    """In the AEC view a busy UAV still takes a turn; its action is ignored."""
    pos = [[75.0, 25.0]]
    aec = uavbench.env(n_uavs=2, sensor_positions=pos, area_side_m=L, horizon_s=T)
    aec.reset()
    # first cycle: uav_0 right (to the occupied cell), uav_1 up (empty)
    aec.step(3)
    aec.step(0)
    _, _, _, _, info0 = aec.last()  # uav_0's turn again
    assert aec.agent_selection == "uav_0"
    assert info0["ready"] is False and info0["action_mask"].tolist() == [1, 0, 0, 0]  # the placeholder only
    aec.step(2)  # ignored: uav_0 is hovering
    _, _, _, _, info1 = aec.last()
    assert info1["ready"] is True
    aec.step(3)  # uav_1 moves on
    assert aec.unwrapped.sim.uav_cell[0].tolist() == [1, 4]  # uav_0 over (1, 0), not moved left


def test_save_trajectory(tmp_path):
    env = uavbench.AoIEnv(n_sensors=10, horizon_s=20.0)
    env.reset()
    for a in (0, 3, 3):
        env.step(a)
    out = tmp_path / "traj.png"
    env.save_trajectory(str(out))
    assert out.stat().st_size > 1000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------- flat infos (docs/interop.md)
def test_flat_info_has_the_same_scalar_keys_at_every_step():
    """`flat_info=True`: no nested dict, the same keys from reset to the end, J at the end as in "episode"."""
    env = uavbench.parallel_env(n_uavs=2, n_sensors=10, horizon_s=30.0, seed=1, flat_info=True)
    ref = uavbench.parallel_env(n_uavs=2, n_sensors=10, horizon_s=30.0, seed=1)
    _, infos = env.reset(seed=0)
    ref.reset(seed=0)
    keys = set(infos["uav_0"])
    assert "episode" not in keys and {"episode_J", "episode_moves", "ready", "action_mask"} <= keys
    assert np.isnan(infos["uav_0"]["episode_J"])  # no epoch yet
    actions = [3, 0, 3, 0, 1, 2] * 20
    step = 0
    while env.agents:
        acts = {a: actions[(step + k) % len(actions)] for k, a in enumerate(env.agents)}
        step += 1
        _, _, _, _, infos = env.step(acts)
        _, _, _, _, ref_infos = ref.step(acts)
        for a, info in infos.items():
            assert set(info) == keys
            assert all(np.ndim(v) <= 1 and not isinstance(v, dict) for v in info.values())
    for a in infos:
        for name, value in ref_infos[a]["episode"].items():
            assert infos[a]["episode_" + name] == value


def test_flat_info_must_be_a_bool():
    with pytest.raises(TypeError, match="flat_info"):
        uavbench.parallel_env(n_sensors=5, flat_info="yes")


def test_envs_accept_a_task_object_as_well_as_its_id():
    import gymnasium as gym

    import uavbench
    from uavbench.tasks import make_task

    task = make_task("uavbench/disaster-severe-v0", "test", 3)
    grid = dict(obs_mode="grid")  # the grid observation shows the sensor map
    by_object, by_id = uavbench.parallel_env(task=task, **grid), uavbench.parallel_env(task=task.task_id, index=3, **grid)
    obs_a, _ = by_object.reset(seed=0)
    obs_b, _ = by_id.reset(seed=0)
    assert obs_a.keys() == obs_b.keys() and all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
    other, _ = uavbench.parallel_env(task=task.task_id, **grid).reset(seed=0)
    assert not np.array_equal(obs_a["uav_0"], other["uav_0"])  # index 0 is another map: the object's index was used
    single = gym.make("uavbench/AoI-v0", task=task, **grid)
    assert np.array_equal(single.reset(seed=0)[0], obs_a["uav_0"])
    with pytest.raises(TypeError, match="task must be a task id"):
        uavbench.parallel_env(task=3)
