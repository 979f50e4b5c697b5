"""The batched TorchRL env (`make_torchrl_env(task, num_envs=B)`): specs, the native episode, autoreset, masks."""

from __future__ import annotations

import numpy as np
import pytest
from interop_helpers import INSTALL_HINT

torch = pytest.importorskip("torch", reason=INSTALL_HINT)
pytest.importorskip("torchrl", reason=INSTALL_HINT)

from tensordict import TensorDict  # noqa: E402
from tensordict.nn import TensorDictModule  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import uavbench  # noqa: E402
from uavbench.agents import evaluate  # noqa: E402
from uavbench.interop import make_torchrl_env  # noqa: E402
from uavbench.interop.torchrl_agent import TorchRLPolicyAgent  # noqa: E402
from uavbench.interop.torchrl_batched import GROUP, BatchedAoIEnv, masked_uniform  # noqa: E402

SHORT = dict(horizon_s=200.0)


@pytest.mark.parametrize("task", ["uavbench/paper-v0", "uavbench/fleet-k2-v0", "uavbench/fleet-k2-v1"])
@pytest.mark.parametrize("obs_mode", ["paper", "grid"])
def test_check_env_specs_passes_with_cell_actions(task, obs_mode):
    env = make_torchrl_env(task, num_envs=3, action_mode="cell", obs_mode=obs_mode, **SHORT)
    assert isinstance(env, BatchedAoIEnv) and env.batch_size == torch.Size([3])
    check_env_specs(env, seed=0)
    k = uavbench.task_spec(task).n_uavs
    assert env.observation_spec[GROUP, "action_mask"].shape == (3, k, 400)
    assert env.full_action_spec[GROUP, "action"].space.n == 400


def test_check_env_specs_passes_with_step_actions():
    env = make_torchrl_env("uavbench/fleet-k4-v0", num_envs=2, **SHORT)
    check_env_specs(env, seed=0)
    assert env.observation_spec[GROUP, "action_mask"].shape == (2, 4, 4)


@pytest.mark.parametrize("action_mode", ["step", "cell"])
def test_a_batched_rollout_gives_the_native_episode(action_mode):
    """Random actions through the batched env, then the first finished copy's actions natively: the same J."""
    kwargs = dict(task="uavbench/fleet-k2-v0", action_mode=action_mode, **SHORT)
    env = make_torchrl_env(num_envs=4, seed=1, **kwargs)
    td = env.rollout(10_000, break_when_any_done=True)
    done = td["next", "done"][:, -1, 0].numpy()
    assert done.any()
    b = int(np.flatnonzero(done)[0])
    actions, masks = td[GROUP, "action"][b].numpy(), td[GROUP, "action_mask"][b].numpy()
    assert np.take_along_axis(masks, actions[..., None], axis=-1).all()   # drawn within the masks
    native = uavbench.parallel_env(**kwargs)
    _, infos = native.reset()
    rewards = []
    for step_actions in actions:
        acts = {a: int(step_actions[k]) for k, a in enumerate(native.possible_agents) if infos[a]["ready"]}
        _, reward, _, _, infos = native.step(acts)
        rewards.append([reward[a] for a in native.possible_agents])
    assert not native.agents
    assert infos["uav_0"]["episode"]["J"] == env.episode_stats()["J"][b]
    np.testing.assert_allclose(td["next", GROUP, "reward"][b, ..., 0].numpy(), np.array(rewards), rtol=1e-6)


def test_finished_copies_are_reset_and_the_others_fly_on():
    env = make_torchrl_env("uavbench/paper-v0", num_envs=3, action_mode="cell", horizon_s=60.0)
    td = env.rollout(60, break_when_any_done=False)
    done = td["next", "done"][..., 0].numpy()
    t = td[GROUP, "info", "t"][..., 0].numpy()          # the clock at each step's start
    assert done.sum(axis=1).min() >= 2                   # every copy finished several episodes
    for b in range(3):
        ends = np.flatnonzero(done[b])[:-1]
        assert (t[b, ends + 1] == 0).all()               # the step after an end starts at t = 0
        assert (np.diff(t[b])[~done[b, :-1]] > 0).all()  # elsewhere the clock runs on


def test_an_action_outside_the_mask_is_refused():
    env = make_torchrl_env("uavbench/fleet-k2-v0", num_envs=2, action_mode="cell")
    td = env.reset()
    td[GROUP, "action"] = torch.tensor([[5, 5], [0, 5]])   # copy 1's UAV 0 is at its own cell 0
    with pytest.raises(ValueError, match=r"UAV 0 of copy 1 is cell 0 .*own cell"):
        env.step(td)
    with pytest.raises(ValueError, match="action_mode must be one of"):
        make_torchrl_env("uavbench/paper-v0", num_envs=2, action_mode="macro")


def test_masked_uniform_draws_only_allowed_entries():
    rng = np.random.default_rng(0)
    masks = np.zeros((500, 50), dtype=bool)
    masks[:, 7] = True
    masks[::2, 40:] = True
    draws = masked_uniform(masks, rng)
    assert masks[np.arange(500), draws].all()
    assert set(draws[1::2]) == {7} and len(set(draws[::2])) == 11


def _first_allowed_policy() -> TensorDictModule:
    """A deterministic 'policy': the lowest allowed action of every UAV."""
    return TensorDictModule(lambda mask: mask.to(torch.float32).argmax(-1), in_keys=[(GROUP, "action_mask")],
                            out_keys=[(GROUP, "action")])


def test_a_cell_policy_as_an_agent_flies_the_env_s_cell_episode():
    """TorchRLPolicyAgent(action_mode="cell") under the harness's per-step evaluation = the cell-mode env."""
    agent = TorchRLPolicyAgent(_first_allowed_policy(), action_mode="cell", cell_mask="occupied")
    j = evaluate(agent, "uavbench/fleet-k2-v1", index=0, episodes=1).mean("J")
    env = make_torchrl_env("uavbench/fleet-k2-v1", num_envs=1, action_mode="cell", cell_mask="occupied")
    td = env.rollout(100_000, policy=_first_allowed_policy(), break_when_any_done=True)
    assert bool(td["next", "done"][0, -1]) and env.episode_stats()["J"][0] == j


def test_benchmarl_task_builds_the_batched_env():
    pytest.importorskip("benchmarl", reason=INSTALL_HINT)
    from uavbench.interop.benchmarl_task import UavbenchTask

    task = UavbenchTask.FLEET_K2.get_task({"action_mode": "cell", "overrides": SHORT})
    env = task.get_env_fun(num_envs=5, continuous_actions=False, seed=0, device="cpu")()
    assert isinstance(env, BatchedAoIEnv) and env.batch_size == torch.Size([5])
    assert task.action_mask_spec(env)[GROUP, "action_mask"].shape == (2, 400)
    assert task.action_spec(env)[GROUP, "action"].shape == (2,)
    out = env.rand_action(TensorDict({}, batch_size=[5]))
    assert out[GROUP, "action"].shape == (5, 2)
