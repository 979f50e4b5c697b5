"""`sb3-maskppo`: sb3-contrib's MaskablePPO on cell actions over the per-cell table, as a uavbench agent.

    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("sb3-maskppo", tier="smoke")
    >>> agent.pretrain([make_task("uavbench/paper-v0", "train", i) for i in range(16)], budget_steps=3000)

`pretrain` trains on the train tasks' pre-disaster layouts (one copy each), `adapt` goes on
training on the test task's layout (its own envs, or the harness's under "discover"); both stop
before their budget of simulator moves is spent. `act` flies the argmax cell of the policy by
the env's x-then-y moves (as `TorchRLPolicyAgent(action_mode="cell")` does), asking the policy
only when the UAV has arrived. Non-privileged: it sees the "cells" observation and the belief.
Checkpoints: agent.json + weights.pt (tensors only, loaded with weights_only=True; no pickle).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from sb3_contrib import MaskablePPO
from stable_baselines3.common.callbacks import BaseCallback

from ...core.macro import allowed_cells, cell_masks, path_move
from ...core.observe import CELL_FEATURES
from ...core.params import SystemParams
from ...tasks.types import Task
from ..base import Agent, AgentContext
from ..checkpoint import TORCH_FILE, CheckpointError, library_versions, load_checkpoint_dir, save_checkpoint_dir
from ..spec import builtin_preset
from ..training.budgets import check_budget, training_summary
from ..training.targets import discover_venv, resolve_target
from ..training.threads import torch_threads
from .candidates import candidate_mask
from .config import MASKPPO_DEFAULTS, sb3_kwargs
from .policy import CellPointerPolicy
from .venv import CellSB3VecEnv

__all__ = ["MaskPPOAgent", "FORMAT"]

FORMAT = "uavbench-sb3-maskppo-agent"
_META = "agent.json"


class _MoveBudget(BaseCallback):
    """Stops learning before the env's next step could pass `limit` simulator moves; keeps the episodes."""

    def __init__(self, env: CellSB3VecEnv, limit: int, episodes: list[dict[str, Any]]) -> None:
        super().__init__()
        self.env, self.limit, self.episodes = env, limit, episodes

    def _on_step(self) -> bool:
        self.episodes.extend(i["episode"] for i in self.locals["infos"] if "episode" in i)
        return self.env.moves + self.env.max_moves_per_step <= self.limit


class MaskPPOAgent(Agent):
    """MaskablePPO (sb3-contrib) with a per-cell pointer policy, flying cell actions (see module doc).

    Args:
      tier: budget tier: its preset in specs/sb3-maskppo.toml (smoke: smaller rollouts); the harness hands the budgets.
      seed: seeds the network, SB3's sampling and the env order.
      device: torch device.
      threads: torch threads while training and acting (1: the harness runs on shared cores).
      overrides: MASKPPO_DEFAULTS keys to change (n_envs, n_steps, learning_rate, hidden, cell_mask, ...).
    """

    name = "sb3-maskppo"
    privileged = False
    training_note = "candidate cut: picks among the 8 occupied cells of largest max-AoI (docs/agents.md)"
    obs_mode = "cells"
    max_uavs = 1

    def __init__(self, *, tier: str = "smoke", seed: int = 0, device: str = "cpu", threads: int | None = 1,
                 overrides: dict[str, Any] | None = None) -> None:
        preset = dict(builtin_preset("sb3-maskppo", tier).get("overrides") or {})  # its spec file's tier preset
        overrides = {**preset, **dict(overrides or {})}
        unknown = sorted(set(overrides or {}) - set(MASKPPO_DEFAULTS))
        if unknown:
            raise ValueError(f"unknown sb3-maskppo override(s) {unknown}; known: {sorted(MASKPPO_DEFAULTS)}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed!r}")
        self.tier, self.seed, self.device, self.threads = tier, int(seed), str(device), threads
        self.overrides = dict(overrides or {})
        self.config = {**MASKPPO_DEFAULTS, **self.overrides}
        self.cell_mask = str(self.config["cell_mask"])
        self._model: MaskablePPO | None = None
        self._policy: CellPointerPolicy | None = None
        self._n_cells: int | None = None
        self._target = np.zeros((0, 0), dtype=np.int64)
        self.history: dict[str, Any] = {"pretrain_moves": 0, "adapt_moves": 0, "adapt_task": None}

    def __repr__(self) -> str:
        return f"MaskPPOAgent(tier={self.tier!r}, seed={self.seed}, overrides={self.overrides})"

    def __deepcopy__(self, memo: dict[int, Any]) -> "MaskPPOAgent":
        """A copy with the policy's weights and no training session (the harness copies once per test task)."""
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        new.__dict__.update({k: copy.deepcopy(v, memo) for k, v in self.__dict__.items()
                             if k not in ("_model", "_policy")})
        new._model, new._policy = None, None
        if self._policy is not None:
            new._policy = new._fresh_policy(self._n_cells)
            new._policy.load_state_dict(self._policy.state_dict())
        return new

    # ------------------------------------------------------------------ training
    def _train(self, layouts: Sequence[NDArray[np.float64]], params: SystemParams, budget: int,
               make_venv: Callable[..., Any] | None = None) -> tuple[int, list[dict[str, Any]]]:
        """Train (continuing from the current policy, if any) on `layouts` for at most `budget` moves."""
        with torch_threads(self.threads):
            env = CellSB3VecEnv(layouts, params, cell_mask=self.cell_mask, candidates=int(self.config["candidates"]),
                                reward=str(self.config["reward"]), make_venv=make_venv)
            episodes: list[dict[str, Any]] = []
            if budget < env.max_moves_per_step:  # not even one step fits
                env.close()
                if self._policy is None:
                    self._policy = self._fresh_policy(params.n_cells)
                return 0, episodes
            model = MaskablePPO(CellPointerPolicy, env, seed=self.seed, device=self.device,
                                policy_kwargs={"hidden": int(self.config["hidden"])}, **sb3_kwargs(self.config))
            if self._policy is not None:
                model.policy.load_state_dict(self._policy.state_dict())
            model.learn(total_timesteps=10**12, callback=_MoveBudget(env, budget, episodes))
            self._policy, self._n_cells = model.policy, params.n_cells
            self._policy.set_training_mode(False)
            env.close()
            return env.moves, episodes

    def pretrain(self, train_tasks: Sequence[Task], env_factory: Callable[..., Any] | None = None,
                 budget_steps: int | None = None) -> dict[str, Any]:
        """Train on the pre-disaster layouts of `train_tasks` (n_envs of them, cycled) within `budget_steps` moves."""
        budget = check_budget(budget_steps)
        tasks = list(train_tasks)
        if not tasks or not all(isinstance(t, Task) for t in tasks):
            raise TypeError("train_tasks must be a non-empty sequence of uavbench Tasks")
        if any(t.n_uavs != 1 for t in tasks):
            raise ValueError("sb3-maskppo flies one UAV (max_uavs = 1)")
        n = int(self.config["n_envs"])
        layouts = [np.asarray(tasks[i % len(tasks)].before) for i in range(n)]
        moves, episodes = self._train(layouts, tasks[0].params, budget)
        self.history["pretrain_moves"] = moves
        return training_summary(moves, episodes)

    def adapt(self, env: Any, budget_steps: int | None = None) -> dict[str, Any]:
        """Go on training on the test task's layout (`env`: a Task or a uavbench env, the harness's metered one)."""
        budget = check_budget(budget_steps)
        layout, params, n_uavs, task_id = resolve_target(env)
        if n_uavs != 1:
            raise ValueError("sb3-maskppo flies one UAV (max_uavs = 1)")
        make = discover_venv(env)
        venv = None if make is None else (lambda n, **kw: env.make(kind="vector", num_envs=n, **kw))
        moves, episodes = self._train([layout] * int(self.config["n_envs"]), params, budget, venv)
        self.history.update(adapt_moves=self.history["adapt_moves"] + moves, adapt_task=task_id)
        return training_summary(moves, episodes)

    # ------------------------------------------------------------------ acting
    def _fresh_policy(self, n_cells: int) -> CellPointerPolicy:
        obs = spaces.Box(-np.inf, np.inf, shape=(n_cells, len(CELL_FEATURES)), dtype=np.float32)
        policy = CellPointerPolicy(obs, spaces.Discrete(n_cells), lambda _: 0.0, hidden=int(self.config["hidden"]))
        policy.set_training_mode(False)
        self._n_cells = n_cells
        return policy

    def reset(self, context: AgentContext) -> None:
        if context.obs_mode != "cells":
            raise ValueError(f"sb3-maskppo acts on the 'cells' observation, got obs_mode={context.obs_mode!r}")
        self._target = np.full((context.n_envs, context.n_uavs), -1, dtype=np.int64)

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        """(B, 1, J, F) per-cell tables -> (B, 1) moves toward each UAV's chosen cell (a new one on arrival)."""
        if self._policy is None:
            raise RuntimeError("sb3-maskppo has no policy yet: pretrain(), adapt() or load() it first")
        know = context.knowledge
        cell = np.asarray(know.uav_cell)
        if self._target.shape != cell.shape:
            self._target = np.full(cell.shape, -1, dtype=np.int64)
        ready = np.asarray(context.ready, dtype=bool)
        deciding = ready & ((self._target < 0) | (cell == self._target))
        if deciding.any():
            allowed = allowed_cells(self.cell_mask, np.asarray(know.sensor_cell), know.params.n_cells)
            x = np.asarray(obs, dtype=np.float32)
            b, k = cell.shape
            masks = candidate_mask(x.reshape((b * k,) + x.shape[2:]), cell_masks(allowed, cell, deciding).reshape(b * k, -1),
                                   int(self.config["candidates"]))
            with torch_threads(self.threads):
                chosen, _ = self._policy.predict(x.reshape((b * k,) + x.shape[2:]), deterministic=True,
                                                 action_masks=masks.reshape(b * k, -1))
            chosen = np.asarray(chosen, dtype=np.int64).reshape(b, k)
            self._target[deciding] = chosen[deciding]
        return path_move(cell, self._target, know.cells_per_side)

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path) -> Path:
        """Write agent.json and weights.pt (the policy's state dict) into the directory `path`."""
        if self._policy is None:
            raise RuntimeError("sb3-maskppo has no policy to save yet")
        meta = {"agent": self.name, "tier": self.tier, "seed": self.seed, "overrides": self.overrides,
                "config": self.config, "n_cells": self._n_cells, "history": self.history}
        return save_checkpoint_dir(path, {"policy": self._policy.state_dict()}, meta, format=FORMAT, format_version=1,
                                   meta_file=_META, weights_files=(TORCH_FILE,), nested=True,
                                   versions=library_versions("stable_baselines3", "sb3_contrib"))

    def load(self, path: str | Path) -> "MaskPPOAgent":
        """Load the weights written by `save` (same hidden size)."""
        meta, weights = load_checkpoint_dir(path, format=FORMAT, format_version=1, kind_name="an sb3-maskppo checkpoint",
                                            meta_file=_META, weights_files=(TORCH_FILE,), nested=True)
        try:
            policy = self._fresh_policy(int(meta["n_cells"]))
            policy.load_state_dict(weights["policy"], strict=True)
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise CheckpointError(f"{path}: not an sb3-maskppo policy of this configuration ({exc})") from None
        self._policy, self._model = policy, None
        self.history = dict(meta.get("history") or self.history)
        return self

    @classmethod
    def from_checkpoint(cls, path: str | Path, *, device: str = "cpu") -> "MaskPPOAgent":
        """A new agent of the checkpoint's tier, seed and overrides, with its weights."""
        meta, _ = load_checkpoint_dir(path, format=FORMAT, format_version=1, kind_name="an sb3-maskppo checkpoint",
                                      meta_file=_META, weights_files=(TORCH_FILE,), nested=True)
        return cls(tier=str(meta.get("tier", "smoke")), seed=int(meta.get("seed", 0)), device=device,
                   overrides=dict(meta.get("overrides") or {})).load(path)
