"""TorchRL's own PettingZooWrapper over uavbench.parallel_env: specs, masks, and the same episode."""

from __future__ import annotations

import numpy as np
import pytest

from interop_helpers import INSTALL_HINT, native_episode

torch = pytest.importorskip("torch", reason=INSTALL_HINT)
pytest.importorskip("torchrl", reason=INSTALL_HINT)

from torchrl.envs.utils import check_env_specs  # noqa: E402

from uavbench.interop import MissingInteropDependency, require  # noqa: E402
from uavbench.interop.torchrl_env import GROUP, make_torchrl_env  # noqa: E402

# K = 1 on the paper's task, K = 4 on the fleet's; T = 300 s keeps an episode to a few hundred epochs.
CASES = {1: dict(task="uavbench/paper-v0", horizon_s=300.0), 4: dict(task="uavbench/fleet-k4-v0", horizon_s=300.0)}


@pytest.mark.parametrize("k", [1, 4])
def test_check_env_specs_passes(k):
    env = make_torchrl_env(**CASES[k])
    check_env_specs(env, seed=0)
    assert env.group_map == {GROUP: [f"uav_{i}" for i in range(k)]}
    assert env.observation_spec[GROUP, "action_mask"].shape == (k, 4)
    assert env.full_action_spec[GROUP, "action"].shape == (k,)


@pytest.mark.parametrize("k", [1, 4])
def test_random_rollout_gives_the_native_episode(k):
    """A random policy through TorchRL (masked sampling), then the same actions natively: the same J."""
    env = make_torchrl_env(**CASES[k])
    torch.manual_seed(k)
    td = env.rollout(10_000, break_when_any_done=True)
    steps = td.batch_size[0]
    assert 100 <= steps < 10_000 and bool(td["next", "done"][-1])
    actions = td[GROUP, "action"].numpy()
    mask = td[GROUP, "action_mask"].numpy()
    stats, readies = native_episode(actions, **CASES[k])
    assert stats["decision_epochs"] == steps
    assert stats["J"] == env._env.episode_stats()["J"]  # the wrapped env, bit for bit
    # TorchRL's own info (float32) carries the same J at the last step
    np.testing.assert_allclose(td["next", GROUP, "info", "episode_J"][-1].numpy(), stats["J"], rtol=1e-6)
    ready = np.stack(readies)
    np.testing.assert_array_equal(mask.all(-1), ready)  # ready: every move allowed
    busy = ~ready
    if k == 1:
        assert not busy.any()
    else:
        assert busy.any()  # UAVs do wait for each other
        np.testing.assert_array_equal(mask[busy], np.tile([True, False, False, False], (int(busy.sum()), 1)))
        assert (actions[busy] == 0).all()  # the masked sampler drew the placeholder


def test_flat_info_cannot_be_turned_off():
    with pytest.raises(ValueError, match="flat_info"):
        make_torchrl_env(n_sensors=5, flat_info=False)


def test_a_missing_library_names_the_extra():
    with pytest.raises(MissingInteropDependency, match=r"uavbench\[interop\]"):
        require("no_such_marl_library", "this test")


def test_torchrl_wraps_a_v1_discover_env():
    """The v1 information model through TorchRL's own wrapper: the specs check and a rollout runs."""
    from torchrl.envs import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    import uavbench

    env = PettingZooWrapper(uavbench.parallel_env(task="uavbench/fleet-k2-v1", flat_info=True, obs_mode="grid"),
                            seed=0)
    check_env_specs(env)
    assert env.rollout(20)["uav", "observation"].shape == (20, 2, 6, 20, 20)
