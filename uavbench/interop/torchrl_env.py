"""The env as TorchRL sees it: batched over the compiled core, or TorchRL's `PettingZooWrapper`.

    >>> from uavbench.interop.torchrl_env import make_torchrl_env
    >>> env = make_torchrl_env("uavbench/fleet-k4-v0", num_envs=256, action_mode="cell")  # batch_size [256]
    >>> env = make_torchrl_env(task="uavbench/fleet-k4-v0")    # one env, TorchRL's PettingZooWrapper
    >>> td = env.rollout(100)            # random actions that respect the action mask

With `num_envs` the env is `BatchedAoIEnv` (`torchrl_batched.py`): every copy stepped by one call
of the simulator core, the fast path (docs/interop.md, "Measured"). Without it, the PettingZoo form:

The wrapper is TorchRL's own, unchanged; this module only picks the arguments it needs here:
`flat_info=True` (TorchRL builds its info spec from the first info, so the keys must not change)
and one group `"uav"` of the K UAVs. TorchRL reads the action mask from the info and writes it to
`("uav", "action_mask")`; a busy UAV's mask allows only the placeholder action 0 (docs/interop.md).
"""

from __future__ import annotations

import warnings
from typing import Any

from ._deps import require

__all__ = ["make_torchrl_env", "GROUP"]

#: The TorchRL group of the K UAVs (TorchRL's default grouping of agents named `uav_<k>`).
GROUP = "uav"


def make_torchrl_env(task: Any = None, *, num_envs: int | None = None, seed: int | None = 0, device: str = "cpu",
                     **env_kwargs: Any) -> Any:
    """A TorchRL env of `task` (and any keyword of `uavbench.parallel_env`, e.g. `action_mode="cell"`).

    `num_envs=B`: a `BatchedAoIEnv` with `batch_size=[B]` over the compiled core. `num_envs=None`:
    TorchRL's `PettingZooWrapper` of `uavbench.parallel_env(**env_kwargs, flat_info=True)`, batch
    size []. Either way the agents form one group, `"uav"` (tensors (..., K, ...)); `seed` seeds
    the random actions (the dynamics are deterministic).
    """
    require("torchrl", "uavbench.interop.torchrl_env")
    if num_envs is not None:
        if env_kwargs.pop("flat_info", True) is not True:
            raise ValueError("flat_info is for the PettingZoo form (num_envs=None); leave it out")
        from .torchrl_batched import BatchedAoIEnv

        return BatchedAoIEnv(task, num_envs=num_envs, seed=seed, device=device, **env_kwargs)
    if task is not None:
        env_kwargs["task"] = task
    from torchrl.envs import PettingZooWrapper

    import uavbench

    if env_kwargs.get("flat_info") is False:
        raise ValueError("TorchRL needs flat_info=True (the same info keys at every step); leave it out")
    env_kwargs["flat_info"] = True
    base = uavbench.parallel_env(**env_kwargs)
    with warnings.catch_warnings():
        # TorchRL warns for every PettingZoo release but the one it is tested with; the tests here
        # check the wrapper on the installed one.
        warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested", category=UserWarning)
        return PettingZooWrapper(env=base, group_map={GROUP: list(base.possible_agents)}, use_mask=False,
                                 categorical_actions=True, seed=seed, device=device)
