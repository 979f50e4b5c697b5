"""`benchmarl-mappo` and `benchmarl-ippo`: BenchMARL's MAPPO and IPPO on cell actions, as harness agents.

    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("benchmarl-mappo", tier="smoke")
    >>> agent.pretrain([make_task("uavbench/fleet-k2-v0", "train", i) for i in range(16)], budget_steps=3000)

`pretrain` runs a BenchMARL `Experiment` (`benchmarl_task.make_experiment`) on the batched TorchRL env
(`make_torchrl_env(num_envs=n)`) whose copies cycle over the train tasks' pre-disaster layouts, with
"fly to cell" actions (occupied-cell mask), the per-cell table and the per-cell model of
`benchmarl_models` (candidate cut k = 8), on a J-aligned team reward (`aoi_cost`). `adapt` goes on
training, from the same weights, on the test task's layout, once its allowance reaches `adapt_min_moves`. Both draw from one `MoveBudget` of
simulator moves and stop at the first batch that could pass it (that batch is not trained on), so the
harness's meter is never exceeded. `act` flies cells drawn from the policy (`TorchRLPolicyAgent`,
seeded from the harness's rng). Checkpoints:
agent.json + weights.pt (state dicts, `weights_only=True`; no pickle).
"""

from __future__ import annotations

import contextlib
import copy
import io
import shutil
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..agents.base import Agent, AgentContext
from ..agents.checkpoint import TORCH_FILE, CheckpointError, library_versions, load_checkpoint_dir, save_checkpoint_dir
from ..agents.spec import builtin_preset
from ..agents.training.targets import hides_its_map, resolve_target
from ..tasks.types import Task
from ._deps import require

require("benchmarl", "uavbench.interop.benchmarl_agent")

from benchmarl.experiment.callback import Callback  # noqa: E402

from .benchmarl_task import UavbenchTask, make_experiment, train  # noqa: E402
from .torchrl_agent import TorchRLPolicyAgent  # noqa: E402
from .torchrl_batched import GROUP, MoveBudget  # noqa: E402

__all__ = ["BenchMARLAgent", "BENCHMARL_DEFAULTS", "FORMAT"]

FORMAT = "uavbench-benchmarl-agent"
_META = "agent.json"
ALGOS = ("mappo", "ippo")
_CRITIC = "critic_network_params.module."   # the critic's weights in the PPO loss's state dict

#: One set of hyperparameters for every tier (the tier sets only the budgets); `n_envs` copies step together,
#: a batch is `frames_per_batch` copy-steps, trained `minibatch_iters` passes of `minibatch_size`.
BENCHMARL_DEFAULTS: dict[str, Any] = {
    "n_envs": 16, "frames_per_batch": 512, "minibatch_size": 256, "minibatch_iters": 10, "lr": 1e-3,
    "gamma": 0.99, "lmbda": 0.95, "entropy_coef": 0.0, "hidden": 64, "candidates": 8, "reward": "aoi_cost",
    "cell_mask": "occupied", "sample": True, "adapt_min_moves": 20_000,
}
#: `sample`: act by drawing from the policy (seeded by the harness's rng at every reset), not its argmax: UAVs of
#: one shared network that see alike tables would all take the same argmax cell (docs/interop.md).
#: `adapt_min_moves`: `adapt` trains only once its allowance (the unused moves of earlier calls included) reaches
#: this; a smaller one could not fill one batch, and a batch the budget cuts short is not trained on.


class _BudgetSpent(Exception):
    """Raised from the callback when a batch met the move budget: the experiment stops before training on it."""


class _StopAtBudget(Callback):
    """Records each batch's training J and moves; stops the run at the first batch the budget cut short."""

    def __init__(self, budget: MoveBudget, curve: list[dict[str, float]]) -> None:
        super().__init__()
        self.budget, self.curve = budget, curve

    def on_batch_collected(self, batch: Any) -> None:
        if self.budget.exhausted:
            raise _BudgetSpent
        done = batch.get(("next", "done")).squeeze(-1)
        if bool(done.any()):
            j = batch.get(("next", GROUP, "info", "episode_J"))[..., 0][done]
            self.curve.append({"moves": int(self.budget.used), "J_train": float(j.mean()), "episodes": int(done.sum())})


class BenchMARLAgent(Agent):
    """BenchMARL's MAPPO or IPPO with the per-cell model on cell actions (see module doc); any fleet size K.

    Args:
      algo: "mappo" (centralised critic) or "ippo".
      tier: budget tier: its preset in the spec file (smoke: small batches); the harness hands the budgets.
      seed: BenchMARL's experiment seed.
      threads: torch threads while training and acting (1: the harness runs on shared cores).
      overrides: BENCHMARL_DEFAULTS keys to change.
    """

    name = "benchmarl"
    privileged = False
    obs_mode = "cells"
    max_uavs = None
    training_note = "candidate cut: picks among the 8 occupied cells of largest max-AoI (docs/interop.md)"

    def __init__(self, *, algo: str = "mappo", tier: str = "smoke", seed: int = 0, threads: int | None = 1,
                 overrides: dict[str, Any] | None = None) -> None:
        if algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
        preset = dict(builtin_preset(f"benchmarl-{algo}", tier).get("overrides") or {})
        merged = {**preset, **dict(overrides or {})}
        unknown = sorted(set(merged) - set(BENCHMARL_DEFAULTS))
        if unknown:
            raise ValueError(f"unknown benchmarl override(s) {unknown}; known: {sorted(BENCHMARL_DEFAULTS)}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed!r}")
        self.algo, self.tier, self.seed, self.threads = algo, tier, int(seed), threads
        self.overrides = dict(overrides or {})
        self.config = {**BENCHMARL_DEFAULTS, **merged}
        self.name = f"benchmarl-{algo}"
        self._weights: dict[str, Any] | None = None
        self._shape: dict[str, Any] | None = None   # the task the network was built for (id, K, cells)
        self._actor: TorchRLPolicyAgent | None = None
        self.callbacks: list[Callback] = []
        """More BenchMARL callbacks for every training run (e.g. a learning curve's probe; not kept in copies)."""
        self.history: dict[str, Any] = {"pretrain_moves": 0, "adapt_moves": 0, "pretrain_curve": [], "adapt_task": None}

    def __repr__(self) -> str:
        return f"BenchMARLAgent(algo={self.algo!r}, tier={self.tier!r}, seed={self.seed}, overrides={self.overrides})"

    def __deepcopy__(self, memo: dict[int, Any]) -> "BenchMARLAgent":
        """A copy with the weights and no built network (the harness copies once per test task)."""
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        new.__dict__.update({k: copy.deepcopy(v, memo) for k, v in self.__dict__.items() if k not in ("_actor", "callbacks")})
        new._actor, new.callbacks = None, []
        return new

    # ------------------------------------------------------------------ training
    def _task_config(self, **where: Any) -> dict[str, Any]:
        c = self.config
        return {"obs_mode": "cells", "action_mode": "cell", "cell_mask": c["cell_mask"], "reward": c["reward"],
                "flatten_cells": False, **where}

    def _experiment(self, task_config: dict[str, Any], max_frames: int, budget: MoveBudget | None = None,
                    env_override: dict[str, Any] | None = None, callbacks: Sequence[Callback] = ()) -> Any:
        c = self.config
        task = UavbenchTask.FLEET_K2.get_task(task_config)   # the member names a default id; `task` overrides it
        task.move_budget = budget
        task.env_override = env_override
        experiment = make_experiment(self.algo, task, max_frames=max_frames, frames_per_batch=int(c["frames_per_batch"]),
                                     n_envs=int(c["n_envs"]), minibatch_size=int(c["minibatch_size"]),
                                     minibatch_iters=int(c["minibatch_iters"]), lr=float(c["lr"]), seed=self.seed,
                                     model="cell_pointer", model_kwargs={"hidden": int(c["hidden"]),
                                                                         "candidates": int(c["candidates"])},
                                     gamma=float(c["gamma"]), algorithm_kwargs={"lmbda": float(c["lmbda"]),
                                                                                "entropy_coef": float(c["entropy_coef"])},
                                     callbacks=list(callbacks))
        if self._weights is not None:
            _copy_critic(experiment.losses[GROUP], self._weights["critic"])
            experiment.policy.load_state_dict(self._weights["policy"])
        return experiment

    def _train(self, task_config: dict[str, Any], budget_steps: int,
               env_override: dict[str, Any] | None = None) -> tuple[int, int, list[dict[str, float]]]:
        """Train (from the current weights, if any) within `budget_steps` simulator moves; keeps the new weights.
        Returns (moves, frames trained on, the training curve)."""
        budget = MoveBudget(int(budget_steps))
        curve: list[dict[str, float]] = []
        # every copy-step moves at least one UAV, so the run never needs more frames than moves
        frames = max(int(budget_steps), int(self.config["frames_per_batch"]))
        experiment = self._experiment(task_config, frames, budget, env_override, [_StopAtBudget(budget, curve), *self.callbacks])
        try:
            # BenchMARL prints "Experiment failed" for any exception out of its loop, the budget's stop included
            with contextlib.redirect_stdout(io.StringIO()):
                train(experiment, threads=self.threads)
        except _BudgetSpent:
            pass
        finally:
            _close(experiment)
        self._weights = {"policy": _detached(experiment.policy.state_dict()),
                         "critic": _detached({k: v for k, v in experiment.losses[GROUP].state_dict().items()
                                              if k.startswith(_CRITIC) and hasattr(v, "detach")})}
        self._actor = None
        return budget.used, int(experiment.total_frames), curve

    def pretrain(self, train_tasks: Sequence[Task], env_factory: Callable[..., Any] | None = None,
                 budget_steps: int | None = None) -> dict[str, Any]:
        """Train on the pre-disaster layouts of `train_tasks` (one variant; the copies cycle over them)."""
        tasks = list(train_tasks)
        if not tasks or not all(isinstance(t, Task) for t in tasks):
            raise TypeError("train_tasks must be a non-empty sequence of uavbench Tasks")
        ids = {(t.task_id, t.split) for t in tasks}
        if len(ids) != 1:
            raise ValueError(f"train_tasks must come from one task variant and split, got {sorted(ids)}")
        task_id, split = ids.pop()
        where = {"task": task_id, "split": split, "index": [int(t.index) for t in tasks], "phase": "before"}
        self._shape = {"task": task_id, "n_uavs": tasks[0].n_uavs, "n_cells": tasks[0].params.n_cells}
        moves, frames, curve = self._train(self._task_config(**where), _budget(budget_steps))
        self.history.update(pretrain_moves=moves, pretrain_curve=curve)
        return {"moves": moves, "steps": moves, "frames": frames, "batches_with_episodes": len(curve),
                "J_train_last": curve[-1]["J_train"] if curve else None, "curve": curve}

    def adapt(self, env: Any, budget_steps: int | None = None) -> dict[str, Any]:
        """Go on training on the test task's layout (a Task or a uavbench env); under "discover" it keeps its weights
        (the map is hidden from it and this env copies only a known one)."""
        budget = _budget(budget_steps)
        if budget < int(self.config["adapt_min_moves"]):
            return {"moves": 0, "steps": 0, "waiting": f"allowance {budget} < adapt_min_moves; kept for later calls"}
        layout, params, n_uavs, task_id = resolve_target(env)
        if hides_its_map(env):
            return {"moves": 0, "steps": 0, "skipped": "discover: the map is hidden, the batched env needs it"}
        if self._shape is None:
            raise RuntimeError(f"{self.name} must be pre-trained (or loaded) before it adapts")
        override = {"sensor_positions": np.asarray(layout), "params": params, "n_uavs": int(n_uavs)}
        moves, frames, curve = self._train(self._task_config(task=self._shape["task"]), budget, env_override=override)
        self.history.update(adapt_moves=self.history["adapt_moves"] + moves, adapt_task=task_id)
        return {"moves": moves, "steps": moves, "frames": frames, "curve": curve}

    # ------------------------------------------------------------------ acting
    def _build_actor(self) -> TorchRLPolicyAgent:
        if self._weights is None or self._shape is None:
            raise RuntimeError(f"{self.name} has no policy yet: pretrain(), adapt() or load() it first")
        experiment = self._experiment(self._task_config(task=self._shape["task"], split="train", index=0), 1)
        _close(experiment)
        return TorchRLPolicyAgent(experiment.policy, group=GROUP, obs_mode="cells",
                                  deterministic=not bool(self.config["sample"]),
                                  threads=self.threads, action_mode="cell", cell_mask=str(self.config["cell_mask"]),
                                  flatten_cells=False)

    def reset(self, context: AgentContext) -> None:
        if context.obs_mode != "cells":
            raise ValueError(f"{self.name} acts on the 'cells' observation, got obs_mode={context.obs_mode!r}")
        if self._actor is None:
            self._actor = self._build_actor()
        self._actor.reset(context)

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        """(B, K, J, F) per-cell tables -> (B, K) moves toward each UAV's chosen cell (a new one on arrival)."""
        if self._actor is None:
            self._actor = self._build_actor()
            self._actor.reset(context)
        return self._actor.act(obs, context)

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path) -> Path:
        """Write agent.json and weights.pt (the policy's and the critic's state dicts) into the directory `path`."""
        if self._weights is None:
            raise RuntimeError(f"{self.name} has no policy to save yet")
        meta = {"agent": self.name, "algo": self.algo, "tier": self.tier, "seed": self.seed, "overrides": self.overrides,
                "config": self.config, "shape": self._shape, "history": self.history}
        return save_checkpoint_dir(path, self._weights, meta, format=FORMAT, format_version=1, meta_file=_META,
                                   weights_files=(TORCH_FILE,), nested=True,
                                   versions=library_versions("benchmarl", "torchrl"))

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> "BenchMARLAgent":
        """The agent `save` wrote: its algo, tier, seed, overrides and weights."""
        meta, weights = load_checkpoint_dir(path, format=FORMAT, format_version=1, kind_name="a BenchMARL agent checkpoint",
                                            meta_file=_META, weights_files=(TORCH_FILE,), nested=True)
        try:
            agent = cls(algo=str(meta["algo"]), tier=str(meta.get("tier", "smoke")), seed=int(meta.get("seed", 0)),
                        overrides=dict(meta.get("overrides") or {}))
            agent._shape = dict(meta["shape"])
            agent._weights = {"policy": dict(weights["policy"]), "critic": dict(weights["critic"])}
            agent.history = dict(meta.get("history") or agent.history)
            agent._build_actor()   # the weights must fit the network the configuration builds
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise CheckpointError(f"{path}: not a BenchMARL agent of this configuration ({exc})") from None
        return agent


def _close(experiment: Any) -> None:
    """Stop the experiment's collector and remove the temporary folder `make_experiment` gave it (no logger wrote
    there: the agent keeps its own history)."""
    experiment.collector.shutdown()
    folder = getattr(experiment.config, "save_folder", None)
    if folder and Path(folder).name.startswith("uavbench-benchmarl-"):
        shutil.rmtree(folder, ignore_errors=True)


def _budget(budget_steps: int | None) -> int:
    if budget_steps is None or isinstance(budget_steps, bool) or not isinstance(budget_steps, (int, np.integer)) \
            or budget_steps < 0:
        raise ValueError(f"budget_steps must be an int >= 0, got {budget_steps!r}")
    return int(budget_steps)


def _copy_critic(loss: Any, saved: dict[str, Any]) -> None:
    """Copy the saved critic weights (the PPO loss's state-dict keys) into the loss's critic parameters, in place."""
    import torch

    params = loss.critic_network_params
    prefix = "critic_network_params."
    with torch.no_grad():
        for key, value in saved.items():
            try:
                target = params.get(tuple(key[len(prefix):].split(".")))
            except KeyError:
                target = None
            if target is None or tuple(target.shape) != tuple(value.shape):
                raise RuntimeError(f"critic weight {key!r} does not fit this network")
            target.data.copy_(value)


def _detached(state: Any) -> dict[str, Any]:
    """A state dict's tensors copied out of the experiment (so the copy outlives it)."""
    return {k: v.detach().clone() for k, v in state.items()}
