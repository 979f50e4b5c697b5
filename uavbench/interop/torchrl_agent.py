"""A TorchRL policy (trained by BenchMARL, TorchRL or by hand) as a uavbench `Agent`.

The policy is any TensorDict module that reads `(group, "observation")`, shape (B, K, D), and
optionally `(group, "action_mask")`, (B, K, 4) bool, and writes `(group, "action")`, (B, K):
what `make_torchrl_env` feeds it. The harness's ready mask becomes the env's action mask (a busy
UAV may only take the placeholder action, which is ignored), so the policy sees at evaluation
exactly what it saw in training.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..agents.base import Agent, AgentContext
from ..envs.session import PLACEHOLDER_ACTION
from ._deps import require
from ._threads import torch_threads

__all__ = ["TorchRLPolicyAgent", "action_mask_from_ready"]


def action_mask_from_ready(ready: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(..., K) ready flags -> (..., K, 4) action masks as the env writes them (docs/interop.md)."""
    ready = np.asarray(ready, dtype=bool)
    mask = np.zeros(ready.shape + (4,), dtype=bool)
    mask[ready] = True
    mask[~ready, PLACEHOLDER_ACTION] = True
    return mask


class TorchRLPolicyAgent(Agent):
    """Acts with a TorchRL policy module; learns nothing (`pretrain` and `adapt` are no-ops).

    `deterministic=True` takes the policy's mode (TorchRL's `ExplorationType.DETERMINISTIC`);
    with False it samples, from torch's generator seeded at every `reset` from `context.rng`.
    `threads`: torch's thread count while acting (1 by default; None leaves it).
    """

    name = "torchrl-policy"
    privileged = False

    def __init__(self, policy: Any, *, group: str = "uav", obs_mode: str = "paper", deterministic: bool = True,
                 threads: int | None = 1) -> None:
        require("torchrl", "TorchRLPolicyAgent")
        self.policy = policy
        self.group = group
        self.obs_mode = obs_mode
        self.deterministic = deterministic
        self.threads = threads

    def reset(self, context: AgentContext) -> None:
        if not self.deterministic:
            import torch

            torch.manual_seed(int(context.rng.integers(2**62)))

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        import torch
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        ready = np.asarray(context.ready, dtype=bool)
        b, k = ready.shape
        group_td = TensorDict({"observation": torch.as_tensor(np.asarray(obs, dtype=np.float32)),
                               "action_mask": torch.as_tensor(action_mask_from_ready(ready))}, batch_size=[b, k])
        td = TensorDict({self.group: group_td}, batch_size=[b])
        mode = ExplorationType.DETERMINISTIC if self.deterministic else ExplorationType.RANDOM
        with torch_threads(self.threads), torch.no_grad(), set_exploration_type(mode):
            out = self.policy(td)
        actions = out.get((self.group, "action")).detach().cpu().numpy().astype(np.int64).reshape(b, k)
        actions[~ready] = PLACEHOLDER_ACTION
        return actions

    def __repr__(self) -> str:
        return f"TorchRLPolicyAgent(group={self.group!r}, deterministic={self.deterministic})"
