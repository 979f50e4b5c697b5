"""A TorchRL policy (trained by BenchMARL, TorchRL or by hand) as a uavbench `Agent`.

The policy is any TensorDict module that reads `(group, "observation")`, shape (B, K, D), and
optionally `(group, "action_mask")`, (B, K, 4) bool, and writes `(group, "action")`, (B, K):
what `make_torchrl_env` feeds it. The harness's ready mask becomes the env's action mask (a busy
UAV may only take the placeholder action, which is ignored), so the policy sees at evaluation
exactly what it saw in training.

With `action_mode="cell"` the policy's actions are target cells (what `make_torchrl_env(...,
action_mode="cell")` trained it on): the agent asks it only when a UAV has arrived (or at the start),
with the masks of `uavbench.core.macro.cell_masks`, and flies the chosen cell by the env's own
x-then-y moves (`path_move`), so the harness's per-step evaluation sees the env's cell-mode episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..agents.base import Agent, AgentContext
from ..agents.training.threads import torch_threads
from ..core.grid import N_MOVES
from ..core.macro import allowed_cells, cell_masks, check_action_mode, check_cell_mask, path_move
from ..envs.session import PLACEHOLDER_ACTION
from ._deps import require

__all__ = ["TorchRLPolicyAgent", "action_mask_from_ready"]


def action_mask_from_ready(ready: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(..., K) ready flags -> (..., K, 4) action masks as the env writes them (docs/interop.md)."""
    ready = np.asarray(ready, dtype=bool)
    mask = np.zeros(ready.shape + (N_MOVES,), dtype=bool)
    mask[ready] = True
    mask[~ready, PLACEHOLDER_ACTION] = True
    return mask


class TorchRLPolicyAgent(Agent):
    """Acts with a TorchRL policy module; learns nothing (`pretrain` and `adapt` are no-ops).

    `deterministic=True` takes the policy's mode (TorchRL's `ExplorationType.DETERMINISTIC`);
    with False it samples, from torch's generator seeded at every `reset` from `context.rng`.
    `threads`: torch's thread count while acting (1 by default; None leaves it). `flatten_cells`: feed
    the "cells" table flattened to (B, K, C*C*F), as BenchMARL's task does for its MLP (False: (B, K, C*C, F)).
    """

    name = "torchrl-policy"
    privileged = False

    def __init__(self, policy: Any, *, group: str = "uav", obs_mode: str = "paper", deterministic: bool = True,
                 threads: int | None = 1, action_mode: str = "step", cell_mask: str = "any",
                 flatten_cells: bool = True) -> None:
        require("torchrl", "TorchRLPolicyAgent")
        self.action_mode = check_action_mode(action_mode)
        self.cell_mask = check_cell_mask(cell_mask)
        self._target = np.zeros((0, 0), dtype=np.int64)
        self.policy = policy
        self.group = group
        self.obs_mode = obs_mode
        self.deterministic = deterministic
        self.threads = threads
        self.flatten_cells = bool(flatten_cells)

    def reset(self, context: AgentContext) -> None:
        self._target = np.full((context.n_envs, context.n_uavs), -1, dtype=np.int64)
        if not self.deterministic:
            import torch

            torch.manual_seed(int(context.rng.integers(2**62)))

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        ready = np.asarray(context.ready, dtype=bool)
        if self.action_mode == "step":
            actions = self._policy_actions(obs, action_mask_from_ready(ready))
            actions[~ready] = PLACEHOLDER_ACTION
            return actions
        knowledge = context.knowledge
        cell = np.asarray(knowledge.uav_cell)
        deciding = ready & ((self._target < 0) | (cell == self._target))
        if deciding.any():
            allowed = allowed_cells(self.cell_mask, np.asarray(knowledge.sensor_cell), knowledge.params.n_cells)
            chosen = self._policy_actions(obs, cell_masks(allowed, cell, deciding))
            self._target[deciding] = chosen[deciding]
        return path_move(cell, self._target, knowledge.cells_per_side)

    def _policy_actions(self, obs: NDArray[np.float32], mask: NDArray[np.bool_]) -> NDArray[np.int64]:
        """The policy's (B, K) actions for observations (B, K, ...) and action masks (B, K, n)."""
        import torch
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        b, k = mask.shape[:2]
        x = np.asarray(obs, dtype=np.float32)
        if self.obs_mode == "cells" and self.flatten_cells:   # BenchMARL's MLP reads the (C*C, F) table flattened
            x = x.reshape(b, k, -1)
        group_td = TensorDict({"observation": torch.as_tensor(x),
                               "action_mask": torch.as_tensor(mask)}, batch_size=[b, k])
        td = TensorDict({self.group: group_td}, batch_size=[b])
        mode = ExplorationType.DETERMINISTIC if self.deterministic else ExplorationType.RANDOM
        with torch_threads(self.threads), torch.no_grad(), set_exploration_type(mode):
            out = self.policy(td)
        return out.get((self.group, "action")).detach().cpu().numpy().astype(np.int64).reshape(b, k)

    def __repr__(self) -> str:
        return (f"TorchRLPolicyAgent(group={self.group!r}, deterministic={self.deterministic}, "
                f"action_mode={self.action_mode!r})")
