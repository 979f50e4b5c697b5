"""RLlib's ParallelPettingZooEnv over uavbench.parallel_env: the same episode, and short PPO runs."""

from __future__ import annotations

import numpy as np
import pytest
from interop_helpers import INSTALL_HINT, native_episode

torch = pytest.importorskip("torch", reason=INSTALL_HINT)
pytest.importorskip("ray.rllib", reason=INSTALL_HINT)

from uavbench.interop.rllib_env import make_rllib_env, policy_ids, policy_mapping_fn, ppo_config  # noqa: E402

pytestmark = pytest.mark.xdist_group("ray")

SHORT = dict(task="uavbench/fleet-k2-v0", horizon_s=200.0)


@pytest.mark.parametrize("masked", [False, True])
def test_rllib_env_gives_the_native_episode(masked):
    """RLlib sends an action for every UAV at every step; the busy ones' are ignored: J is the native one."""
    env = make_rllib_env({**SHORT, "action_mask_in_obs": masked})
    obs, infos = env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions, busy_seen = [], False
    while True:
        assert set(obs) == {"uav_0", "uav_1"}  # every UAV, ready or not, at every step
        if masked:
            for a, o in obs.items():
                np.testing.assert_array_equal(o["action_mask"], infos[a]["action_mask"])
        busy_seen |= not all(infos[a]["ready"] for a in obs)
        step = rng.integers(0, 4, size=2)
        actions.append(step)
        obs, rewards, terms, truncs, infos = env.step({"uav_0": int(step[0]), "uav_1": int(step[1])})
        if terms["__all__"]:
            break
    assert busy_seen
    stats, _ = native_episode(actions, **SHORT)
    assert stats["J"] == env.get_sub_environments.episode_stats()["J"]


def test_mask_in_observation_is_rllibs_layout():
    """{"observations", "action_mask"}, the mask float32 as RLlib's masking module takes it (it takes the
    log), so not PettingZoo's int8 convention for masks in observations."""
    import uavbench
    from uavbench.interop.mask_obs import MaskInObservation

    env = MaskInObservation(uavbench.parallel_env(n_uavs=3, n_sensors=20, horizon_s=100.0))
    obs, infos = env.reset(seed=0)
    while env.agents:
        for a in env.possible_agents:
            assert env.observation_space(a).contains(obs[a])
            assert obs[a]["action_mask"].dtype == np.float32
            np.testing.assert_array_equal(obs[a]["action_mask"], infos[a]["action_mask"])
        obs, _, _, _, infos = env.step({a: 0 for a in env.agents})
    assert env.unwrapped.episode_stats()["decision_epochs"] > 0


def test_policy_mapping():
    assert policy_ids(3) == ["uav_0", "uav_1", "uav_2"] and policy_ids(3, shared=True) == ["uav"]
    assert policy_mapping_fn()("uav_1", None) == "uav_1"
    assert policy_mapping_fn(shared=True)("uav_1", None) == "uav"


@pytest.fixture(scope="module")
def ray_local():
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def test_ppo_with_a_policy_per_uav_and_action_masks(ray_local):
    algo = ppo_config(masked=True, hidden=(32,), train_batch_size=400, minibatch_size=100, num_epochs=1,
                      **SHORT).build_algo()
    try:
        result = algo.train()
        assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 400
        assert {"uav_0", "uav_1"} <= set(result["learners"])  # both UAVs' policies were updated
        module = algo.get_module("uav_1")
        n_obs = make_rllib_env(SHORT).observation_space["uav_1"].shape[0]
        obs = torch.rand(5, n_obs)
        busy = torch.tensor([[1.0, 0.0, 0.0, 0.0]] * 5)
        with torch.no_grad():
            out = module.forward_inference({"obs": {"observations": obs, "action_mask": busy}})
        probs = torch.softmax(out["action_dist_inputs"], dim=-1)
        assert torch.all(probs[:, 0] > 0.999)  # a busy UAV draws the placeholder action
    finally:
        algo.stop()


def test_ppo_on_cell_actions_learns_within_the_masks(ray_local):
    """PPO on "fly to cell" actions (Discrete(400)), a shared policy: it trains and obeys the cell mask."""
    algo = ppo_config(shared=True, hidden=(32,), train_batch_size=200, minibatch_size=100, num_epochs=1,
                      action_mode="cell", cell_mask="occupied", **SHORT).build_algo()
    try:
        result = algo.train()
        assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 200
        assert "uav" in result["learners"]
        env = make_rllib_env({**SHORT, "action_mode": "cell", "cell_mask": "occupied", "action_mask_in_obs": True})
        obs, _ = env.reset()
        assert env.action_space["uav_0"].n == 400
        module = algo.get_module("uav")
        batch = {key: torch.as_tensor(np.stack([obs[a][key] for a in ("uav_0", "uav_1")]))
                 for key in ("observations", "action_mask")}
        forbidden = batch["action_mask"] == 0
        assert forbidden.any() and (~forbidden).any()
        with torch.no_grad():
            out = module.forward_inference({"obs": batch})   # (RLlib's module pops the mask from the batch)
        probs = torch.softmax(out["action_dist_inputs"], dim=-1)
        assert torch.all(probs[forbidden] < 1e-6)            # nothing on a forbidden cell
    finally:
        algo.stop()
    with pytest.raises(ValueError, match="action_mode='cell' needs masked=True"):
        ppo_config(masked=False, action_mode="cell", **SHORT)


def test_a_shared_policy_config_maps_every_uav_to_it():
    config = ppo_config(shared=True, masked=False, task="uavbench/fleet-k4-v0")
    assert set(config.policies) == {"uav"}
    assert {config.policy_mapping_fn(f"uav_{k}", None) for k in range(4)} == {"uav"}
    assert "action_mask_in_obs" not in config.env_config
    assert ppo_config(task="uavbench/fleet-k4-v0").env_config["action_mask_in_obs"] is True
