"""`mldrl`: the paper's meta-learning DRL agent behind the `Agent` interface.

    agent = MLDRLAgent(tier="quick")                       # or MLDRLAgent(MLDRLConfig(...)), or I=..., W=...
    agent.pretrain(train_tasks, None, budget_steps=40_000) # meta-training on the tasks' layouts
    curve = agent.adapt(test_task, budget_steps=8_000)     # adaptation from the meta-parameters
    actions = agent.act(obs)                               # (B, obs_dim) -> (B,), or (B, 1, obs_dim) -> (B, 1)
    agent.save("ckpt/"); agent2 = MLDRLAgent.load("ckpt/")

Learned, not privileged: it sees observations only, the paper observation with the default MLP
(`network="mlp"`) or the grid observation with the CNN (`network="cnn"`; `agent.obs_mode` tells
the harness which). It builds its own vector envs from the tasks it is handed (one env for all
I x W trajectories of a meta-iteration), so `env_factory` is not used; budgets are enforced
inside and never exceeded. Single-UAV (K = 1).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Callable, Sequence

import numpy as np
import torch
from numpy.typing import NDArray

from ..base import Agent, AgentContext
from ..training.sampling import sample_from_logits
from ..training.targets import is_task
from .checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .config import MLDRLConfig
from .policy_kinds import forward_obs, obs_mode_of
from .mlp_policy import Params
from .trainer import AdaptSession, MLDRLTrainer

__all__ = ["MLDRLAgent"]


def _obs_dim(layout: NDArray[np.float64], params, network: str) -> int:
    """Numbers in one observation: N + 2J + 1 (paper, the MLP's) or 6 C^2 (grid, the CNN's)."""
    if network == "cnn":
        from ...core.observe import GRID_CHANNELS

        return len(GRID_CHANNELS) * int(params.n_cells)
    return int(len(layout) + 2 * params.n_cells + 1)


class MLDRLAgent(Agent):
    """MLDRL (Xiao et al.): a MAML-TRPO meta-learned policy, adapted to a new task by policy gradient.

    The policy is the paper's MLP over the paper observation, or with `network="cnn"` a small
    CNN over the grid observation; `obs_mode` ("paper" or "grid", per instance) follows it.

    Args:
      config: an `MLDRLConfig` (or a dict of its fields); default: the preset of `tier`, else Table I.
      tier: name of a budget tier whose preset (`MLDRLConfig.for_tier`: uavbench/agents/specs/mldrl.toml) is the
        base configuration.
      seed: the `MLDRLConfig.seed` (the harness passes the run's seed by name).
      param_overrides: `SystemParams` fields overridden in every task it trains or adapts on
        (e.g. {"horizon_s": 60.0} for quick experiments; empty for the benchmark).
      **hyper: `MLDRLConfig` fields overriding the base configuration.
    """

    name = "mldrl"
    max_uavs = 1
    privileged = False
    obs_mode = "paper"

    def __init__(self, config: MLDRLConfig | dict | None = None, *, tier: str | None = None, seed: int | None = None,
                 param_overrides: dict[str, float] | None = None, **hyper: Any) -> None:
        if isinstance(config, dict):
            config = MLDRLConfig.from_dict(config)
        if config is not None and not isinstance(config, MLDRLConfig):
            raise TypeError(f"config must be an MLDRLConfig, a dict or None, got {type(config).__name__}")
        if seed is not None:  # the harness passes the run's seed by name
            hyper["seed"] = seed
        base = config if config is not None else MLDRLConfig.for_tier(tier)
        fields = {f.name for f in dataclasses.fields(MLDRLConfig)}
        unknown = sorted(set(hyper) - fields)
        if unknown:
            raise TypeError(f"unknown MLDRL hyperparameter(s) {unknown}; accepted: config, tier, param_overrides and "
                            f"the MLDRLConfig fields {sorted(fields)}")
        self.config = base.replace(**hyper) if hyper else base
        self.obs_mode = obs_mode_of(self.config.network)
        """The observations it acts on: "paper" (network "mlp") or "grid" (network "cnn")."""
        self.param_overrides = dict(param_overrides or {})
        self.trainer: MLDRLTrainer | None = None
        self._policy: Params | None = None
        self._session: AdaptSession | None = None
        self.learning_curve: list[dict[str, Any]] = []
        """The curve of the current adaptation session (one dict per batch, see trainer.CurvePoint)."""
        self.history: list[dict[str, Any]] = []
        """One dict per meta-iteration of `pretrain` (trainer.IterationLog)."""

    def __repr__(self) -> str:
        net = ", network='cnn'" if self.config.network == "cnn" else ""
        return (f"{type(self).__name__}(I={self.config.I}, W={self.config.W}, hidden={self.config.hidden}{net}, "
                f"seed={self.config.seed})")

    # ------------------------------------------------------------------ helpers
    def _params(self, task) -> Any:
        return task.params.with_overrides(self.param_overrides) if self.param_overrides else task.params

    def _ensure_trainer(self, obs_dim: int, params) -> MLDRLTrainer:
        if self.trainer is None:
            self.trainer = MLDRLTrainer(self.config, obs_dim, params)
        elif self.trainer.obs_dim != obs_dim:
            raise ValueError(f"this agent was built for observations of {self.trainer.obs_dim} numbers, got "
                             f"{obs_dim} (another number of sensors or grid, or another obs_mode?)")
        return self.trainer

    # ------------------------------------------------------------------ Agent interface
    def pretrain(self, train_tasks: Sequence[Any], env_factory: Callable[..., Any] | int | None = None,
                 budget_steps: int | None = None) -> list[dict[str, Any]]:
        """Meta-train on the train tasks' layouts (`config.pretrain_phases`) within `budget_steps` env steps.

        `env_factory` is accepted for the interface and unused (one vector env of I x W copies
        is built per meta-iteration); `pretrain(tasks, budget)` also works. Returns the history.
        """
        if budget_steps is None and isinstance(env_factory, (int, np.integer)) and not isinstance(env_factory, bool):
            env_factory, budget_steps = None, int(env_factory)
        if budget_steps is None:
            raise TypeError("pretrain needs budget_steps (env steps)")
        tasks = list(train_tasks)
        if not tasks:
            raise ValueError("pretrain needs at least one train task")
        params = self._params(tasks[0])
        for t in tasks[1:]:
            if self._params(t) != params:
                raise ValueError("all train tasks must share their SystemParams (one family variant)")
        layouts = [np.asarray(t.layout(phase), dtype=np.float64)
                   for t in tasks for phase in self.config.pretrain_phases]
        trainer = self._ensure_trainer(_obs_dim(layouts[0], params, self.config.network), params)
        trainer.env_params = params
        trainer.pretrain(layouts, int(budget_steps))
        self._session = None
        self.history = [dataclasses.asdict(log) for log in trainer.history]
        self._policy = trainer.theta
        return self.history

    def adapt(self, env: Any, budget_steps: int) -> list[dict[str, Any]]:
        """Adapt to a new task within `budget_steps` more env steps; returns this call's curve points.

        `env` is a `uavbench.tasks.Task` (its post-disaster layout), the harness's adaptation env
        (its `make(kind="vector", ...)` gives the batches' env, on the same budget), an
        `AoIVectorEnv` (all its copies form each batch) or another single-UAV uavbench env (its
        layout). The first call on a task starts from the meta-parameters; further calls on the
        same task continue that adaptation (the harness adapts in chunks and evaluates between
        them); another task starts afresh from the meta-parameters. Without pretrain/load it
        adapts from a random initialisation (plain policy gradient).
        """
        key, make_vec = self._adaptation_target(env)
        session = self._session
        if session is None or session.key != key:
            vec = make_vec()
            mode = getattr(getattr(vec, "unwrapped", vec), "scenario", None)
            mode = getattr(mode, "obs_mode", self.obs_mode)
            if mode != self.obs_mode:
                raise ValueError(f"MLDRL with network={self.config.network!r} adapts on obs_mode={self.obs_mode!r} "
                                 f"envs, got an env of obs_mode={mode!r}")
            obs_dim = int(np.prod(vec.single_observation_space.shape))
            trainer = self._ensure_trainer(obs_dim, getattr(vec, "unwrapped", vec).params)
            session = trainer.new_session()
            session.key, session.env = key, vec
            self._session = session
        _, points = self.trainer.adapt(session.env, int(budget_steps), session)
        self._policy = session.theta
        self.learning_curve = [c.to_dict() for c in session.curve]
        return [c.to_dict() for c in points]

    def _adaptation_target(self, target: Any) -> tuple[Any, Callable[[], Any]]:
        """(key of the task, a function making the vector env of the adaptation batches)."""
        from ...envs import AoIVectorEnv

        b = self.config.adapt_batch
        mode = self.obs_mode
        base = getattr(target, "unwrapped", target)
        if is_task(target):
            params = self._params(target)
            layout = np.asarray(target.agent_layout, dtype=np.float64)
            make = lambda: AoIVectorEnv(b, layouts=[layout] * b, params=params, obs_mode=mode,  # noqa: E731
                                        autoreset_mode="same_step")
        elif isinstance(base, AoIVectorEnv):
            layout, params = np.asarray(base.scenario.positions), base.params
            make = lambda: target  # noqa: E731
        elif getattr(base, "scenario", None) is not None:
            scenario = base.scenario
            if scenario.n_uavs != 1:
                raise ValueError(f"MLDRL is a single-UAV agent; this env has K = {scenario.n_uavs} UAVs")
            layout, params = np.asarray(scenario.positions), scenario.params
            if hasattr(target, "make"):  # the harness's adaptation env: more envs on the same budget
                make = lambda: target.make(kind="vector", num_envs=b, obs_mode=mode,  # noqa: E731
                                           autoreset_mode="same_step")
            else:
                make = lambda: AoIVectorEnv(b, layouts=[layout] * b, params=params, obs_mode=mode,  # noqa: E731
                                            autoreset_mode="same_step")
        else:
            raise TypeError(f"adapt takes a uavbench Task or a uavbench env (AoIEnv, AoIVectorEnv, parallel_env), "
                            f"got {type(target).__name__}")
        key = (layout.tobytes(), tuple(sorted(params.to_dict().items())))
        return key, make

    def reset(self, context: AgentContext) -> None:
        if context.obs_mode != self.obs_mode:
            raise ValueError(f"MLDRL with network={self.config.network!r} acts on the {self.obs_mode} observation "
                             f"(obs_mode={self.obs_mode!r}), got obs_mode={context.obs_mode!r}")
        if context.n_uavs != 1:
            raise ValueError(f"MLDRL is a single-UAV agent; this batch has K = {context.n_uavs} UAVs")

    def act(self, obs: NDArray[np.float32], context: AgentContext | None = None) -> NDArray[np.int64]:
        """Actions for (B, *obs) -> (B,) or (B, 1, *obs) -> (B, 1) observations (greedy or sampled); `obs` is
        (obs_dim,) for the MLP, the grid's (6, C, C) for the CNN."""
        if self._policy is None:
            raise RuntimeError("MLDRLAgent has no policy yet: call pretrain, adapt or MLDRLAgent.load first")
        tr = self.trainer
        shape = (tr.obs_dim,) if tr.obs_mode == "paper" else tuple(tr.codec.shape)
        x = np.asarray(obs, dtype=np.float32)
        squeeze = x.ndim == len(shape) + 1
        if x.ndim == len(shape) + 2:
            if x.shape[1] != 1:
                raise ValueError(f"MLDRL is a single-UAV agent: got observations of {x.shape[1]} UAVs")
            x = x[:, 0]
        elif not squeeze:
            dims = "obs_dim" if len(shape) == 1 else ", ".join(map(str, shape))
            raise ValueError(f"observations must have shape (B, {dims}) or (B, 1, {dims}), got {x.shape}")
        if x.shape[1:] != shape:
            raise ValueError(f"observations of shape {x.shape[1:]}, the policy expects {shape} "
                             f"(obs_mode={self.obs_mode!r})")
        with torch.no_grad():
            obs_t = torch.from_numpy(np.ascontiguousarray(x)).to(tr.device, tr.dtype)
            logits = forward_obs(self._policy, tr.codec, obs_t).double().cpu().numpy()
        if self.config.act_mode == "greedy":
            a = logits.argmax(-1)
        else:
            # without a context: a generator of the seed made afresh, so act() is a function of obs
            rng = context.rng if context is not None else np.random.default_rng(self.config.seed)
            a = sample_from_logits(logits, rng)
        a = a.astype(np.int64)
        return a if squeeze else a[:, None]

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | os.PathLike) -> None:
        """Write the agent (config, meta-parameters, current policy, value function) to the directory `path`."""
        if self.trainer is None:
            raise RuntimeError("nothing to save: call pretrain or adapt first")
        tr = self.trainer
        tensors = {f"meta/{k}": v for k, v in tr.theta.items()}
        tensors.update({f"policy/{k}": v for k, v in (self._policy or tr.theta).items()})
        tensors.update({f"value/{k}": v for k, v in tr.value.state().items()})
        meta = {"config": self.config.to_dict(), "network": self.config.network, "obs_mode": self.obs_mode,
                "obs_dim": tr.obs_dim, "system_params": tr.env_params.to_dict(),
                "param_overrides": self.param_overrides, "history": self.history,
                "learning_curve": self.learning_curve, "total_env_steps": tr.total_steps}
        save_checkpoint(path, meta, tensors)

    @classmethod
    def load(cls, path: str | os.PathLike, **changes: Any) -> "MLDRLAgent":
        """A new agent from a checkpoint directory (a CheckpointError if it is not a valid one).

        `changes` may override run-time settings of the config (e.g. act_mode, device, seed); a
        `network` other than the checkpoint's is a CheckpointError (the weights are another network's).
        """
        from ...core.params import SystemParams

        meta, tensors = load_checkpoint(path)
        stored_config = meta.get("config")
        stored = stored_config.get("network", "mlp") if isinstance(stored_config, dict) else "mlp"
        if "network" in changes and changes["network"] != stored:
            raise CheckpointError(f"{path} holds an MLDRL agent with network={stored!r}, not network="
                                  f"{changes['network']!r}: MLDRLAgent.load(path) loads it as it was trained")
        try:
            config = MLDRLConfig.from_dict(meta["config"]).replace(**changes)
            params = SystemParams(**meta["system_params"])
            obs_dim = int(meta["obs_dim"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{path}: invalid configuration in the checkpoint: {exc}") from None
        agent = cls(config, param_overrides=meta.get("param_overrides") or {})
        trainer = agent._ensure_trainer(obs_dim, params)
        groups: dict[str, Params] = {}
        expected = {"meta": trainer.theta, "policy": trainer.theta, "value": trainer.value.state()}
        for group, like in expected.items():
            out = {}
            for k, ref in like.items():
                t = tensors.get(f"{group}/{k}")
                if t is None:
                    raise CheckpointError(f"{path}: tensor {group}/{k} is missing")
                if tuple(t.shape) != tuple(ref.shape):
                    raise CheckpointError(f"{path}: tensor {group}/{k} has shape {tuple(t.shape)}, "
                                          f"expected {tuple(ref.shape)}")
                out[k] = t.to(device=trainer.device, dtype=trainer.dtype)
            groups[group] = out
        extra = sorted(set(tensors) - {f"{g}/{k}" for g, like in expected.items() for k in like})
        if extra:
            raise CheckpointError(f"{path}: unexpected tensors {extra[:5]}")
        trainer.theta = groups["meta"]
        trainer.value.load_state(groups["value"])
        trainer.total_steps = int(meta.get("total_env_steps", 0))
        agent._policy = groups["policy"]
        agent.history = list(meta.get("history") or [])
        agent.learning_curve = list(meta.get("learning_curve") or [])
        return agent
