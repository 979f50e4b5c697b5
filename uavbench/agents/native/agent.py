"""Agents trained by the native batched trainer, behind the `Agent` interface (docs/native.md).

    agent = NativeAgent(tier="standard")              # cellpick: cell picker, greedy-imitation start, PPO
    agent.pretrain(train_tasks, None, 300_000)        # on the train tasks' layouts, within the budget
    agent.adapt(test_task_or_env, 8_000)              # PPO fine-tuning on the new layout
    actions = agent.act(obs, context)                 # (B, 1, *obs) -> (B, 1)
    agent.save("ckpt/"); NativeAgent.load("ckpt/")

Learned, not privileged: they act on observations only (the grid observation for the cell
picker, the paper observation for the move policy). They build their own `BatchedSim`s from
the layouts they are handed (the harness meters every simulator step); single-UAV (K = 1).
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager
from typing import Any, Callable, Sequence

import numpy as np
import torch
from numpy.typing import NDArray

from ...core.observe import grid_obs_of_cells
from ...core.params import SystemParams
from ..base import Agent, AgentContext
from ..checkpoint import CheckpointError, library_versions, load_checkpoint_dir, save_checkpoint_dir
from ..references.discovery import ReplanTourAgent, layout_of_cells, merge_with_memory
from ..spec import builtin_preset
from ..training.sampling import sample_from_logits
from ..training.targets import hides_its_map, resolve_target
from ..training.threads import torch_threads
from .config import NativeConfig
from .controllers import CELL_FEATURES, CellController, MoveController
from .fleet import FLEET_FEATURES, FleetCellController, FleetGreedyTeacher
from .networks import CellScorer, MovePolicy
from .ppo import NativeTrainer
from . import IMITATION_NOTE
from .teachers import make_teacher

__all__ = ["NativeAgent", "FORMAT", "FORMAT_VERSION", "META_FILE"]

FORMAT = "uavbench-native"
FORMAT_VERSION = 1
META_FILE = "native.json"


class NativeAgent(Agent):
    """A policy trained by the native PPO trainer: the cell picker (default) or the paper's move MLP.

    Args:
      config: a `NativeConfig` (or a dict of its fields); default: the preset of `tier`.
      tier: name of a budget tier whose preset (the agent's spec file, uavbench/agents/specs/<name>.toml)
        changes the default configuration; an unknown tier is a ValueError listing the tiers.
      seed: seeds the network's initialisation, the rollouts' layouts and draws, and the minibatches.
      **changes: `NativeConfig` or `PPOConfig` fields overriding the base configuration.
    """

    name = "cellpick"
    privileged = False
    obs_mode = "grid"
    training_note = IMITATION_NOTE
    max_uavs = 1

    def __init__(self, config: NativeConfig | dict | None = None, *, tier: str | None = None, seed: int = 0,
                 **changes: Any) -> None:
        if isinstance(config, dict):
            config = NativeConfig.from_dict(config)
        if config is not None and not isinstance(config, NativeConfig):
            raise TypeError(f"config must be a NativeConfig, a dict or None, got {type(config).__name__}")
        base = config if config is not None else NativeConfig().replace(**self._preset(tier))
        try:
            self.config = base.replace(**changes) if changes else base
        except TypeError as exc:
            raise TypeError(f"unknown native-agent setting: {exc}; accepted: the NativeConfig and PPOConfig "
                            "fields") from None
        self.seed = int(seed)
        self.obs_mode = self.config.obs_mode
        self.params: SystemParams | None = None
        self.net: torch.nn.Module | None = None
        self.history: list[dict[str, Any]] = []
        self.learning_curve: list[dict[str, Any]] = []
        self.total_steps = 0
        self._adapt_key: bytes | None = None
        self._adapt_trainer: NativeTrainer | None = None
        self._pretrainer: NativeTrainer | None = None
        self._controller: Any = None
        self._started = False
        self._explorer: ReplanTourAgent | None = None
        """What the agent found by exploring v1 tasks (their maps), None until it has."""
        self.n_uavs = 1
        """K of the tasks trained on (the fleet controller's; 1 for the others)."""

    def __repr__(self) -> str:
        c = self.config
        return (f"{type(self).__name__}(controller={c.controller!r}, teacher={c.teacher!r}, "
                f"n_envs={c.ppo.n_envs}, seed={self.seed})")

    # ------------------------------------------------------------------ building
    def _make_controller(self, params: SystemParams, n: int, n_uavs: int | None = None):
        if self.config.controller == "fleet":
            return FleetCellController(params, n, n_uavs or self.n_uavs, self.config.max_candidates)
        if self.config.controller == "cell":
            return CellController(params, n, self.config.max_candidates)
        return MoveController(params, n)

    def _ensure_net(self, params: SystemParams, n_sensors: int) -> torch.nn.Module:
        if self.params is not None and self.params != params:
            raise ValueError("this agent was trained under other SystemParams (another grid, horizon, ...): "
                             "train one agent per task variant")
        if self.net is None:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(self.seed)
                if self.config.controller in ("cell", "fleet"):
                    features = FLEET_FEATURES if self.config.controller == "fleet" else CELL_FEATURES
                    self.net = CellScorer(len(features), self.config.width, self.config.attention)
                else:
                    self.net = MovePolicy(n_sensors + 2 * params.n_cells + 1, self.config.hidden)
            self.params = params
        elif self.config.controller == "move" and self.net.obs_dim != n_sensors + 2 * params.n_cells + 1:
            raise ValueError(f"this agent's MLP reads {self.net.obs_dim} numbers; the task's paper observation has "
                             f"{n_sensors + 2 * params.n_cells + 1} (another number of sensors?)")
        return self.net

    def _trainer(self, params: SystemParams, seed: int, lr: float | None = None, n_envs: int | None = None
                 ) -> NativeTrainer:
        ppo = self.config.ppo
        if lr is not None or n_envs is not None:
            ppo = ppo.replace(lr=lr if lr is not None else ppo.lr, n_envs=n_envs if n_envs is not None else ppo.n_envs)
        if self.config.controller == "fleet":
            if self.config.teacher not in (None, "greedy"):
                raise ValueError(f"the fleet cell picker imitates the greedy rule only, not {self.config.teacher!r}")
            teacher = FleetGreedyTeacher() if self.config.teacher else None
        else:
            teacher = make_teacher(self.config.teacher)
        return NativeTrainer(self.net, self._make_controller, params, ppo, seed=seed, teacher=teacher,
                             n_uavs=self.n_uavs)

    def _threads(self) -> AbstractContextManager[None]:
        """torch's thread count set to `config.threads` for the block (when set), then restored."""
        return torch_threads(self.config.threads)

    def _training_inputs(self, train_tasks: Sequence[Any], env_factory: Any, budget_steps: int | None
                         ) -> tuple[int, SystemParams, list[NDArray[np.float64]]]:
        """(budget, parameters, layouts of the pre-training phases) of a `pretrain` call, checked."""
        if budget_steps is None and isinstance(env_factory, (int, np.integer)) and not isinstance(env_factory, bool):
            budget_steps = int(env_factory)
        if budget_steps is None or budget_steps < 0:
            raise TypeError("pretrain needs budget_steps (env steps, >= 0)")
        tasks = list(train_tasks)
        if not tasks:
            raise ValueError("pretrain needs at least one train task")
        params = tasks[0].params
        if any(t.params != params for t in tasks[1:]):
            raise ValueError("all train tasks must share their SystemParams (one family variant)")
        self._set_uavs({int(getattr(t, "n_uavs", 1)) for t in tasks})
        layouts = [np.asarray(t.layout(phase), dtype=np.float64) for t in tasks for phase in self.config.pretrain_phases]
        return int(budget_steps), params, layouts

    # ------------------------------------------------------------------ Agent interface
    def pretrain(self, train_tasks: Sequence[Any], env_factory: Callable[..., Any] | int | None = None,
                 budget_steps: int | None = None, *, on_iteration: Callable[[dict[str, Any]], None] | None = None
                 ) -> list[dict[str, Any]]:
        """Imitation (the configured share of the budget), then PPO, on the train tasks' layouts.

        `env_factory` is accepted for the interface and unused (the agent builds its own batched
        simulators); `pretrain(tasks, budget)` also works. A second call continues the same
        training (optimiser, generator). Returns this call's per-iteration history.
        """
        budget_steps, params, layouts = self._training_inputs(train_tasks, env_factory, budget_steps)
        self._ensure_net(params, len(layouts[0]))
        if self._pretrainer is None:
            self._pretrainer = self._trainer(params, self.seed)
        trainer = self._pretrainer
        start, logged = trainer.total_steps, len(trainer.history)
        imitation = int(budget_steps * self.config.ppo.imitation_fraction) if self.config.teacher else 0
        with self._threads():
            if imitation:
                trainer.train(layouts, imitation, phase="imitation", on_iteration=on_iteration)
            trainer.train(layouts, int(budget_steps) - (trainer.total_steps - start), phase="ppo",
                          on_iteration=on_iteration)
        self.total_steps += trainer.total_steps - start
        new = trainer.history[logged:]
        self.history.extend(new)
        self._adapt_key = None
        return new

    def adapt(self, env: Any, budget_steps: int) -> list[dict[str, Any]]:
        """PPO on the new task's layout within `budget_steps` more env steps; returns this call's iterations.

        The first call on a task starts from the pre-trained policy; later calls on the same
        task continue (same optimiser state). Unused budget of a call is not carried over. Under
        the "discover" information model (a v1 task), whose map it is not given, it explores the
        task first and fine-tunes on the map it found (`_adapt_discovering`, docs/native.md).
        """
        layout, params, n_uavs, _ = resolve_target(env)
        self._set_uavs({n_uavs})
        if not self.config.adapt:
            return []
        if hides_its_map(env):
            return self._adapt_discovering(env, layout, params, n_uavs, budget_steps)
        if budget_steps < params.max_decisions * n_uavs:
            return []
        return self._fine_tune(layout, params, n_uavs, budget_steps)

    def _adapt_discovering(self, env: Any, prior: NDArray[np.float64], params: SystemParams, n_uavs: int,
                           budget_steps: int) -> list[dict[str, Any]]:
        """Under the "discover" model the map is unknown: explore (`_explore`), then fine-tune on a
        simulator of the map found with what is left of the budget (both metered)."""
        logs, known, rest = self._explore(env, prior, params, n_uavs, budget_steps)
        if known is None:
            return logs
        return logs + self._fine_tune(known, params, n_uavs, rest)

    def _explore(self, env: Any, prior: NDArray[np.float64], params: SystemParams, n_uavs: int,
                 budget_steps: int) -> tuple[list[dict[str, Any]], NDArray[np.float64] | None, int]:
        """Fly the task's env with the `tour-replan` explorer (its sweep of the cells not yet sensed) and
        remember the map found: (logs, that map's layout or None when nothing is left to learn on, budget
        left). `act` then reads its grid observation with the remembered map in place of the belief."""
        if self._explorer is None:
            self._explorer = ReplanTourAgent()
        explored = self._explorer.adapt(env, budget_steps)
        logs: list[dict[str, Any]] = [{"phase": "explore", **explored}]
        found = self._explorer.remembered(prior)
        rest = budget_steps - int(explored["steps"])
        if found is None or rest < params.max_decisions * n_uavs or not (found[0] < params.n_cells).any():
            return logs, None, rest
        return logs, np.asarray(layout_of_cells(found[0], params).positions), rest

    def _fine_tune(self, layout: NDArray[np.float64], params: SystemParams, n_uavs: int,
                   budget_steps: int) -> list[dict[str, Any]]:
        """PPO on `layout` within `budget_steps` env steps, continuing the session of the same layout."""
        self._ensure_net(params, len(layout))
        key = layout.tobytes()
        if self._adapt_key != key or self._adapt_trainer is None:
            self._adapt_trainer = self._trainer(params, self.seed + 1, lr=self.config.adapt_lr,
                                                n_envs=self.config.adapt_n_envs)
            self._adapt_key = key
        trainer = self._adapt_trainer
        before = trainer.total_steps
        with self._threads():
            logs = trainer.train([layout], int(budget_steps), phase="ppo")
        self.total_steps += trainer.total_steps - before
        self.learning_curve.extend(logs)
        return logs

    def reset(self, context: AgentContext) -> None:
        if context.obs_mode != self.obs_mode:
            raise ValueError(f"{self.name} acts on the {self.obs_mode} observation, got obs_mode={context.obs_mode!r}")
        if context.n_uavs != 1 and self.config.controller != "fleet":
            raise ValueError(f"{self.name} is a single-UAV agent; this batch has K = {context.n_uavs} UAVs")
        if self.params is None:
            raise RuntimeError(f"{self.name} has no policy yet: call pretrain, adapt or NativeAgent.load first")
        self._controller = self._make_controller(self.params, context.n_envs, context.n_uavs)
        self._started = False

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        """(B, 1, *obs) -> (B, 1) moves; new choices only for the copies whose previous one is done."""
        if self.net is None or self.params is None:
            raise RuntimeError(f"{self.name} has no policy yet: call pretrain, adapt or NativeAgent.load first")
        x = self._with_memory(np.asarray(obs, dtype=np.float32), context)
        if self.config.controller == "fleet":
            return self._act_fleet(x, context)
        if x.ndim < 3 or x.shape[1] != 1:
            raise ValueError(f"{self.name} is a single-UAV agent: expected observations (B, 1, ...), got {x.shape}")
        x = x[:, 0]
        ctrl = self._observed(x, context, self._controller is None or self._controller.n_envs != len(x))
        rows = np.flatnonzero(ctrl.needs_decision())
        if rows.size:
            ctrl.apply(rows, self._choose(ctrl.inputs(x, rows), context))
        return ctrl.moves()[:, None]

    def _with_memory(self, x: NDArray[np.float32], context: AgentContext) -> NDArray[np.float32]:
        """The grid observation with the map found while adapting in place of the belief (channels 0-2), on
        the copies whose deployment map it explored; `x` itself elsewhere (and under full information)."""
        if self._explorer is None or self.obs_mode != "grid" or context.knowledge.information != "discover":
            return x
        know = context.knowledge
        cells, any_found = [], False
        for b in range(know.n_envs):
            cell, sensed = np.array(know.sensor_cell[b]), np.array(know.sensed[b])
            found = self._explorer.remembered(know.prior[b])
            if found is not None:
                cell, any_found = merge_with_memory(cell, sensed, *found)[0], True
            cells.append(cell)
        if not any_found:
            return x
        grid = grid_obs_of_cells(know.t, know.gen_time, np.stack(cells), know.uav_cell, know.params)
        out = np.array(x, dtype=np.float32, copy=True)
        out[:, :, :3] = grid[:, :, :3]
        return out

    def _observed(self, x: NDArray[np.float32], context: AgentContext, stale: bool) -> Any:
        """The controller (a new one if `stale`), started on an episode's first observation, having read `x`."""
        if stale:
            self.reset(context)
        ctrl = self._controller
        if not self._started:
            ctrl.start(x)
            self._started = True
        ctrl.observe(x)
        return ctrl

    def _choose(self, inputs: dict[str, NDArray], context: AgentContext) -> NDArray[np.int64]:
        with torch.no_grad():
            logits, _ = self.net({k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in inputs.items()})
        logits = logits.double().numpy()
        choice = logits.argmax(-1) if self.config.act_mode == "greedy" else sample_from_logits(logits, context.rng)
        return choice.astype(np.int64)

    def _act_fleet(self, x: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        """(B, K, 6, C, C) -> (B, K) moves; the ready UAVs that have arrived choose, one after the other."""
        if x.ndim != 5:
            raise ValueError(f"{self.name} acts on grid observations (B, K, 6, C, C), got {x.shape}")
        stale = self._controller is None or self._controller.n_envs != len(x) or self._controller.n_uavs != x.shape[1]
        ctrl = self._observed(x, context, stale)
        ready = np.asarray(context.ready, dtype=bool)
        for k in range(x.shape[1]):
            rows = np.flatnonzero(ctrl.needs_decision(k) & ready[:, k])
            if rows.size:
                ctrl.apply(rows, self._choose(ctrl.inputs(x, rows, k), context), k)
        return ctrl.moves()

    def _set_uavs(self, counts: set[int]) -> None:
        """Check the K of the tasks trained on: one K; K > 1 only for the fleet controller."""
        if len(counts) != 1:
            raise ValueError(f"all tasks of one run must have the same number of UAVs, got {sorted(counts)}")
        (k,) = counts
        if k != 1 and self.config.controller != "fleet":
            raise ValueError(f"{self.name} is a single-UAV agent; the tasks have K = {k} UAVs "
                             "(cellpick-fleet drives fleets)")
        self.n_uavs = k

    @classmethod
    def _preset(cls, tier: str | None) -> dict[str, Any]:
        """The `NativeConfig` changes of `tier` in this agent's spec file ({} for None)."""
        return builtin_preset(cls, tier)

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | os.PathLike) -> None:
        """Write the agent (config, system parameters, weights, history) to the directory `path`."""
        if self.net is None or self.params is None:
            raise RuntimeError("nothing to save: call pretrain or adapt first")
        meta = {"agent": self.name, "config": self.config.to_dict(), "seed": self.seed,
                "system_params": self.params.to_dict(), "n_sensors": self._n_sensors(),
                "history": self.history, "learning_curve": self.learning_curve, "total_env_steps": self.total_steps,
                "n_uavs": self.n_uavs}
        save_checkpoint_dir(path, self.net.state_dict(), meta, format=FORMAT, format_version=FORMAT_VERSION,
                            meta_file=META_FILE, versions=library_versions())

    def _n_sensors(self) -> int | None:
        if isinstance(self.net, MovePolicy):
            return int(self.net.obs_dim - 2 * self.params.n_cells - 1)
        return None

    @classmethod
    def load(cls, path: str | os.PathLike, **changes: Any) -> "NativeAgent":
        """A new agent from a checkpoint directory (a CheckpointError if it is not a valid one).

        `changes` may override run-time settings (e.g. act_mode, adapt). An mldrl-cell checkpoint is
        `MLDRLCellAgent.load`'s (`uavbench.agents.saved.load_saved_agent` picks the loader itself).
        """
        meta, tensors = load_checkpoint_dir(path, format=FORMAT, format_version=FORMAT_VERSION,
                                            kind_name="a native-agent checkpoint", meta_file=META_FILE)
        if meta.get("agent") == "mldrl-cell":  # meta-parameters and a value network: its own loader
            raise CheckpointError(f"{path} holds an mldrl-cell agent: load it with MLDRLCellAgent.load(path) "
                                  "or uavbench.agents.saved.load_saved_agent(path)")
        try:
            config = NativeConfig.from_dict(meta["config"])
            params = SystemParams(**meta["system_params"])
            seed = int(meta.get("seed", 0))
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{path}: invalid configuration in the checkpoint: {exc}") from None
        agent_cls = _AGENT_CLASSES.get(str(meta.get("agent")), cls)
        agent = agent_cls(config, seed=seed, **changes)
        n_sensors = meta.get("n_sensors") or 0
        agent._ensure_net(params, int(n_sensors))
        try:
            agent.net.load_state_dict(tensors)
        except RuntimeError as exc:
            raise CheckpointError(f"{path}: the weights do not fit the network of its configuration: {exc}") from None
        agent.history = list(meta.get("history") or [])
        agent.learning_curve = list(meta.get("learning_curve") or [])
        agent.total_steps = int(meta.get("total_env_steps", 0))
        agent.n_uavs = int(meta.get("n_uavs", 1))
        return agent


class CellPickRLAgent(NativeAgent):
    """cellpick-rl: the cell picker trained by PPO alone (no imitation), the control of `cellpick`."""

    name = "cellpick-rl"
    training_note = ""

    def __init__(self, config: NativeConfig | dict | None = None, *, tier: str | None = None, seed: int = 0,
                 **changes: Any) -> None:
        if config is None:
            config = NativeConfig(teacher=None).replace(**self._preset(tier))
        super().__init__(config, tier=tier, seed=seed, **changes)


class NativePPOAgent(NativeAgent):
    """ppo-mlp: the paper's MLP over the paper observation, four moves (out-of-area masked), native PPO."""

    name = "ppo-mlp"
    obs_mode = "paper"
    training_note = ""

    def __init__(self, config: NativeConfig | dict | None = None, *, tier: str | None = None, seed: int = 0,
                 **changes: Any) -> None:
        if config is None:
            config = NativeConfig(controller="move", teacher=None, pretrain_phases=("before",)).replace(
                **self._preset(tier))
        super().__init__(config, tier=tier, seed=seed, **changes)


class FleetCellPickAgent(NativeAgent):
    """cellpick-fleet: the cell picker for K >= 1 UAVs (shared network, what the others do as features),
    greedy-imitation start, then PPO on the fleet's AoI-drop reward."""

    name = "cellpick-fleet"
    max_uavs = None

    def __init__(self, config: NativeConfig | dict | None = None, *, tier: str | None = None, seed: int = 0,
                 **changes: Any) -> None:
        if config is None:
            config = NativeConfig(controller="fleet").replace(**self._preset(tier))
        super().__init__(config, tier=tier, seed=seed, **changes)


_AGENT_CLASSES: dict[str, type[NativeAgent]] = {
    cls.name: cls for cls in (NativeAgent, CellPickRLAgent, NativePPOAgent, FleetCellPickAgent)
}

