"""The env as TorchRL sees it: `torchrl.envs.PettingZooWrapper` over `uavbench.parallel_env`.

    >>> from uavbench.interop.torchrl_env import make_torchrl_env
    >>> env = make_torchrl_env(task="uavbench/fleet-k4-v0")
    >>> td = env.rollout(100)            # random actions that respect the action mask

The wrapper is TorchRL's own, unchanged; this module only picks the arguments it needs here:
`flat_info=True` (TorchRL builds its info spec from the first info, so the keys must not change)
and one group `"uav"` of the K UAVs. TorchRL reads the action mask from the info and writes it to
`("uav", "action_mask")`; a busy UAV's mask allows only the placeholder action 0 (docs/interop.md).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

from ._deps import require

if TYPE_CHECKING:
    from torchrl.envs import PettingZooWrapper

__all__ = ["make_torchrl_env", "GROUP"]

#: The TorchRL group of the K UAVs (TorchRL's default grouping of agents named `uav_<k>`).
GROUP = "uav"


def make_torchrl_env(*, seed: int | None = 0, device: str = "cpu", **env_kwargs: Any) -> "PettingZooWrapper":
    """A TorchRL `PettingZooWrapper` of `uavbench.parallel_env(**env_kwargs, flat_info=True)`.

    `seed` seeds the action and observation spaces (the dynamics are deterministic); the agents
    form one group, `"uav"`, with tensors of shape (K, ...).
    """
    require("torchrl", "uavbench.interop.torchrl_env")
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
