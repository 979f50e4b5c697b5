"""mldrl-cell: MLDRL (the paper's meta-learning algorithm) over the cell picker, behind the `Agent` interface.

    agent = MLDRLCellAgent(tier="standard")        # greedy-imitation start, then MAML-TRPO meta-iterations
    agent.pretrain(train_tasks, None, 300_000)
    agent.adapt(test_task_or_env, 40_000)          # the inner update rule, repeated on the new layout
    agent.save("ckpt/"); load_saved_agent("ckpt/")

It acts like `cellpick` (the same controller and network, `NativeAgent.act`); only the learning
differs (`cell_meta.py`). Checkpoints are native ones (`native.json`, agent "mldrl-cell").
"""

from __future__ import annotations

import os
from typing import Any, Callable, Sequence

from torch import Tensor, nn
from torch.func import functional_call

from ...core.params import SystemParams
from ..checkpoint import CheckpointError, library_versions, load_checkpoint_dir, save_checkpoint_dir
from ..spec import builtin_preset
from ..training.targets import hides_its_map, single_uav_target
from . import META_NOTE
from .agent import FORMAT, FORMAT_VERSION, META_FILE, NativeAgent
from .cell_meta import CellMetaConfig, CellMetaTrainer
from .config import NativeConfig

__all__ = ["MLDRLCellAgent"]

_META_FIELDS = {f for f in CellMetaConfig.__dataclass_fields__}


class _PolicyView(nn.Module):
    """The cell picker with parameters `theta` (functional), as a module `NativeAgent.act` can call."""

    def __init__(self, template: nn.Module, theta: dict[str, Tensor]) -> None:
        super().__init__()
        self.template = template
        self.theta = theta

    def forward(self, inputs: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        return functional_call(self.template, self.theta, (inputs,))


class MLDRLCellAgent(NativeAgent):
    """MLDRL over the cell picker: imitation start (first `pretrain` call), meta-iterations, inner-rule adaptation.

    Args:
      config: the `NativeConfig` of the network, controller and imitation phase (default: `tier`'s preset).
      meta: the `CellMetaConfig` (or a dict of its fields; default: `tier`'s preset).
      **changes: fields of either configuration (or of `PPOConfig`, the imitation phase's).
    """

    name = "mldrl-cell"
    training_note = META_NOTE

    def __init__(self, config: NativeConfig | dict | None = None, *, tier: str | None = None, seed: int = 0,
                 meta: CellMetaConfig | dict | None = None, **changes: Any) -> None:
        meta_changes = {k: changes.pop(k) for k in list(changes) if k in _META_FIELDS}
        super().__init__(config, tier=tier, seed=seed, **changes)
        if self.config.controller != "cell":
            raise ValueError("mldrl-cell meta-trains the cell picker: NativeConfig.controller must be 'cell'")
        if isinstance(meta, dict):
            meta = CellMetaConfig.from_dict(meta)
        base = meta if meta is not None else CellMetaConfig(**builtin_preset(type(self), tier).get("meta", {}))
        self.meta = base.replace(**meta_changes) if meta_changes else base
        self.trainer: CellMetaTrainer | None = None
        self._session: dict[str, Any] | None = None

    @classmethod
    def _preset(cls, tier: str | None) -> dict[str, Any]:
        """The `NativeConfig` changes of `tier` (its spec's `meta` table is the `CellMetaConfig`'s)."""
        return {k: v for k, v in builtin_preset(cls, tier).items() if k != "meta"}

    def __repr__(self) -> str:
        return f"MLDRLCellAgent(I={self.meta.I}, W={self.meta.W}, teacher={self.config.teacher!r}, seed={self.seed})"

    def _make_trainer(self, params: SystemParams) -> CellMetaTrainer:
        c = self.config
        return CellMetaTrainer(self.meta, params, width=c.width, max_candidates=c.max_candidates,
                               attention=c.attention, seed=self.seed, policy=self._ensure_net(params, 0))

    def _show(self, theta: dict[str, Tensor]) -> None:
        self.net = _PolicyView(self.trainer.template, theta)

    def pretrain(self, train_tasks: Sequence[Any], env_factory: Callable[..., Any] | int | None = None,
                 budget_steps: int | None = None, *, on_iteration: Callable[[dict[str, Any]], None] | None = None
                 ) -> list[dict[str, Any]]:
        """The first call: imitation (the configured share), then meta-iterations; later calls meta-train only."""
        budget_steps, params, layouts = self._training_inputs(train_tasks, env_factory, budget_steps)
        new: list[dict[str, Any]] = []
        with self._threads():
            if self.trainer is None:
                self._ensure_net(params, len(layouts[0]))
                imitation = int(budget_steps * self.config.ppo.imitation_fraction) if self.config.teacher else 0
                if imitation:
                    teacher_trainer = self._trainer(params, self.seed)
                    new += teacher_trainer.train(layouts, imitation, phase="imitation", on_iteration=on_iteration)
                    self.total_steps += teacher_trainer.total_steps
                    budget_steps -= teacher_trainer.total_steps
                self.trainer = self._make_trainer(params)
            before = self.trainer.total_steps
            new += self.trainer.pretrain(layouts, int(budget_steps), on_iteration=on_iteration)
            self.total_steps += self.trainer.total_steps - before
        self.history.extend(new)
        self._session, self._adapt_key = None, None
        self._show(self.trainer.theta)
        return new

    def adapt(self, env: Any, budget_steps: int) -> list[dict[str, Any]]:
        """The inner update rule on the new layout (batches of `adapt_batch` episodes); a new layout starts
        again from the meta-parameters, the same one continues. Under the "discover" information model
        (a v1 task) it explores first and runs the inner rule on the map it found (docs/native.md)."""
        layout, params = single_uav_target(env, "this native agent", " (cellpick-fleet drives fleets)")
        if not self.config.adapt:
            return []
        if self.trainer is None:
            raise RuntimeError("mldrl-cell has no meta-parameters yet: call pretrain or load first")
        if self.trainer.params != params:
            raise ValueError("this agent was trained under other SystemParams: train one agent per task variant")
        logs: list[dict[str, Any]] = []
        if hides_its_map(env):
            logs, known, budget_steps = self._explore(env, layout, params, 1, budget_steps)
            if known is None:
                return logs
            layout = known
        if budget_steps < params.max_decisions:
            return logs
        key = layout.tobytes()
        if self._adapt_key != key or self._session is None:
            self._session, self._adapt_key = self.trainer.new_session(), key
        with self._threads():
            inner = self.trainer.adapt(layout, int(budget_steps), self._session)
        self.total_steps += sum(int(log["env_steps"]) for log in inner)
        self.learning_curve.extend(inner)
        self._show(self._session["theta"])
        return logs + inner

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | os.PathLike) -> None:
        """Write the meta-parameters, the value network, both configurations and the history to `path`."""
        if self.trainer is None:
            raise RuntimeError("nothing to save: call pretrain first")
        tensors = {f"policy.{k}": v for k, v in self.trainer.theta.items()}
        tensors.update({f"value.{k}": v for k, v in self.trainer.value_net.state_dict().items()})
        meta = {"agent": self.name, "config": self.config.to_dict(), "meta_config": self.meta.to_dict(),
                "seed": self.seed, "system_params": self.params.to_dict(), "n_sensors": None,
                "history": self.history, "learning_curve": self.learning_curve, "total_env_steps": self.total_steps,
                "meta_env_steps": self.trainer.total_steps}
        save_checkpoint_dir(path, tensors, meta, format=FORMAT, format_version=FORMAT_VERSION,
                            meta_file=META_FILE, versions=library_versions())

    @classmethod
    def load(cls, path: str | os.PathLike, **changes: Any) -> "MLDRLCellAgent":
        meta, tensors = load_checkpoint_dir(path, format=FORMAT, format_version=FORMAT_VERSION,
                                            kind_name="a native-agent checkpoint", meta_file=META_FILE)
        try:
            agent = cls(NativeConfig.from_dict(meta["config"]), seed=int(meta.get("seed", 0)),
                        meta=CellMetaConfig.from_dict(meta["meta_config"]), **changes)
            params = SystemParams(**meta["system_params"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{path}: invalid configuration in the checkpoint: {exc}") from None
        agent.trainer = agent._make_trainer(params)
        try:
            theta = {k[len("policy."):]: v for k, v in tensors.items() if k.startswith("policy.")}
            if set(theta) != set(agent.trainer.theta):
                raise RuntimeError(f"policy tensors {sorted(theta)} != {sorted(agent.trainer.theta)}")
            agent.trainer.theta = {k: theta[k].clone() for k in agent.trainer.theta}
            agent.trainer.value_net.load_state_dict({k[len("value."):]: v for k, v in tensors.items()
                                                     if k.startswith("value.")})
        except RuntimeError as exc:
            raise CheckpointError(f"{path}: the weights do not fit the network of its configuration: {exc}") from None
        agent.trainer.total_steps = int(meta.get("meta_env_steps", 0))
        agent.history = list(meta.get("history") or [])
        agent.learning_curve = list(meta.get("learning_curve") or [])
        agent.total_steps = int(meta.get("total_env_steps", 0))
        agent._show(agent.trainer.theta)
        return agent
