"""The fleet family as a BenchMARL task; train MAPPO / IPPO on it; a trained policy as an `Agent`.

    >>> from uavbench.interop.benchmarl_task import UavbenchTask, make_experiment, save_policy, load_policy
    >>> experiment = make_experiment("mappo", UavbenchTask.FLEET_K2, max_frames=6_000)
    >>> train(experiment)                                          # experiment.run() on one torch thread
    >>> save_policy(experiment, "runs/benchmarl/mappo")          # benchmarl.json + weights.pt
    >>> agent = load_policy("runs/benchmarl/mappo")              # a uavbench Agent
    >>> uavbench.agents.evaluate(agent, "uavbench/fleet-k2-v0", index=0, episodes=4).mean("J")

The env is `make_torchrl_env(..., num_envs=n)`, the batched TorchRL env over the compiled core
(`torchrl_batched.py`), built with BenchMARL's `n_envs_per_worker` copies as VMAS tasks are: one
group `"uav"` of K agents, the action mask at `("uav", "action_mask")`, which BenchMARL's discrete
policies apply (a busy UAV draws the placeholder action with probability 1, so a busy step has no
policy gradient). Task config `action_mode="cell"` trains on "fly to cell" actions.
A saved policy is JSON (the BenchMARL configs, classes by name) and a `weights.pt` state dict
loaded with `weights_only=True`: never a pickle. Loading rebuilds the network through BenchMARL.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
import json
import tempfile
from pathlib import Path
from typing import Any, Callable

from ._deps import require

require("benchmarl", "uavbench.interop.benchmarl_task")

from benchmarl.algorithms import algorithm_config_registry  # noqa: E402
from benchmarl.environments.common import Task, TaskClass  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models import model_config_registry  # noqa: E402

from ..agents.training.threads import torch_threads  # noqa: E402
from . import benchmarl_models  # noqa: E402,F401  (registers the "cell_pointer" model with BenchMARL)
from .torchrl_agent import TorchRLPolicyAgent  # noqa: E402
from .torchrl_env import GROUP, make_torchrl_env  # noqa: E402

__all__ = ["UavbenchTask", "UavbenchTaskClass", "make_experiment", "train", "save_policy", "load_policy",
           "FORMAT", "META_FILE", "WEIGHTS_FILE"]

FORMAT = "uavbench-benchmarl-policy-v1"
META_FILE = "benchmarl.json"
WEIGHTS_FILE = "weights.pt"

#: The task ids behind the enum members.
_TASK_IDS = {"FLEET_K2": "uavbench/fleet-k2-v0", "FLEET_K4": "uavbench/fleet-k4-v0"}


def default_task_config(name: str) -> dict[str, Any]:
    """The default config of a member: train task 0 of the variant, after its disaster, paper obs."""
    return {"task": _TASK_IDS[name], "split": "train", "index": 0, "phase": "after", "obs_mode": "paper",
            "action_mode": "step", "cell_mask": "any", "reward": "paper", "flatten_cells": True, "overrides": {}}


class UavbenchTaskClass(TaskClass):
    """A BenchMARL task over layouts of a uavbench task (config: task, split, index (an int, or a list:
    the env copies cycle over those layouts), phase, obs_mode, action_mode ("step" or "cell"), cell_mask,
    reward (a name in uavbench.REWARDS), flatten_cells (the "cells" table flattened for BenchMARL's MLP;
    False for the per-cell model of `benchmarl_models`), overrides = SystemParams field overrides such as
    {"horizon_s": 300.0}). `move_budget` (a `MoveBudget`, set by whoever trains) is shared by its envs."""

    move_budget: Any = None
    env_override: dict[str, Any] | None = None
    """When set, the `uavbench.parallel_env` keywords of the map itself (e.g. `sensor_positions`, `params`,
    `n_uavs` of a layout an agent adapts to), in place of the config's task, split, index and phase."""

    def env_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of `uavbench.parallel_env` this task builds."""
        cfg = {**default_task_config(self.name), **self.config}
        if self.env_override is not None:
            return {**dict(self.env_override), "obs_mode": cfg["obs_mode"], "action_mode": cfg["action_mode"],
                    "cell_mask": cfg["cell_mask"], "reward": cfg["reward"]}
        unknown = set(cfg) - set(default_task_config(self.name))
        if unknown:
            raise ValueError(f"unknown uavbench task config keys {sorted(unknown)}; "
                             f"known: {sorted(default_task_config(self.name))}")
        index = cfg["index"]
        index = [int(i) for i in index] if isinstance(index, (list, tuple)) else int(index)
        return {"task": cfg["task"], "split": cfg["split"], "index": index, "phase": cfg["phase"],
                "obs_mode": cfg["obs_mode"], "action_mode": cfg["action_mode"], "cell_mask": cfg["cell_mask"],
                "reward": cfg["reward"], **dict(cfg["overrides"])}

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], Any]:
        """`num_envs` copies in one batched env (`batch_size=[num_envs]`), as BenchMARL's VMAS tasks."""
        kwargs = self.env_kwargs()
        flatten = bool({**default_task_config(self.name), **self.config}["flatten_cells"])
        budget = self.move_budget
        if kwargs["obs_mode"] != "cells" or not flatten:
            return lambda: make_torchrl_env(num_envs=num_envs, seed=seed, device=str(device), move_budget=budget,
                                            **kwargs)

        def flat() -> Any:
            # BenchMARL's MLP takes one feature dimension: the (C*C, F) cell table is flattened to C*C*F
            # (the row order is the cell actions', so an MLP still sees which row is which cell).
            from torchrl.envs import FlattenObservation, TransformedEnv

            env = make_torchrl_env(num_envs=num_envs, seed=seed, device=str(device), move_budget=budget, **kwargs)
            return TransformedEnv(env, FlattenObservation(-2, -1, in_keys=[(GROUP, "observation")]))

        return flat

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def max_steps(self, env: Any) -> int:
        """An upper bound on the epochs of an episode: every UAV's move lasts at least phi + l/v."""
        import uavbench

        kwargs = self.env_kwargs()
        if self.env_override is not None:
            params = kwargs["params"]
            return int(kwargs.get("n_uavs", 1)) * params.max_decisions
        spec = uavbench.task_spec(kwargs["task"])
        overrides = {k: v for k, v in kwargs.items()
                     if k not in {"task", "split", "index", "phase", "obs_mode", "action_mode", "cell_mask", "reward"}}
        params = spec.params.with_overrides(overrides) if overrides else spec.params
        return spec.n_uavs * params.max_decisions

    def has_render(self, env: Any) -> bool:
        return False

    def group_map(self, env: Any) -> dict[str, list[str]]:
        return env.group_map

    def _only(self, env: Any, key: str):
        spec = env.full_observation_spec_unbatched.clone()   # BenchMARL's specs are per copy (as VMAS's)
        for group in self.group_map(env):
            for k in list(spec[group].keys()):
                if k != key:
                    del spec[group][k]
        return spec

    def observation_spec(self, env: Any):
        return self._only(env, "observation")

    def action_mask_spec(self, env: Any):
        return self._only(env, "action_mask")

    def info_spec(self, env: Any):
        return self._only(env, "info")

    def state_spec(self, env: Any):
        return None

    def action_spec(self, env: Any):
        return env.full_action_spec_unbatched

    @staticmethod
    def env_name() -> str:
        return "uavbench"

    @staticmethod
    def log_info(batch: Any) -> dict[str, float]:
        """J (eq. 9, lower is better) of the episodes that ended in the batch, as `uavbench/J`."""
        done = batch.get(("next", "done")).squeeze(-1)
        if not bool(done.any()):
            return {}
        j = batch.get(("next", GROUP, "info", "episode_J"))[..., 0]
        return {"uavbench/J": float(j[done].mean())}


class UavbenchTask(Task):
    """The uavbench fleet variants as BenchMARL tasks (`.get_task(config)` overrides the defaults)."""

    FLEET_K2 = None
    FLEET_K4 = None

    @staticmethod
    def associated_class():
        return UavbenchTaskClass

    def get_task(self, config: dict[str, Any] | None = None) -> UavbenchTaskClass:
        """The task with the default config updated by `config` (BenchMARL's yaml is not used)."""
        return UavbenchTaskClass(name=self.name, config={**default_task_config(self.name), **(config or {})})

    def get_from_yaml(self, path: str | None = None) -> UavbenchTaskClass:
        return self.get_task()


# ---------------------------------------------------------------------------- experiments
def _experiment_config(*, max_frames: int, frames_per_batch: int, n_envs: int, minibatch_size: int,
                       minibatch_iters: int, lr: float, folder: str, log: bool) -> ExperimentConfig:
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = max_frames
    config.on_policy_collected_frames_per_batch = frames_per_batch
    config.on_policy_n_envs_per_worker = n_envs
    config.on_policy_minibatch_size = minibatch_size
    config.on_policy_n_minibatch_iters = minibatch_iters
    config.lr = lr
    config.evaluation = False  # evaluate through uavbench.agents.evaluate instead
    config.render = False
    config.loggers = ["csv"] if log else []
    config.create_json = False
    config.checkpoint_at_end = False
    config.checkpoint_interval = 0
    config.save_folder = folder
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    return config


def make_experiment(algorithm: str = "mappo", task: UavbenchTask | UavbenchTaskClass = UavbenchTask.FLEET_K2, *,
                    task_config: dict[str, Any] | None = None, max_frames: int = 6_000, frames_per_batch: int = 2_000,
                    n_envs: int = 2, minibatch_size: int = 500, minibatch_iters: int = 4, lr: float = 3e-4,
                    num_cells: tuple[int, ...] = (64, 64), seed: int = 0, folder: str | None = None,
                    model: str = "mlp", model_kwargs: dict[str, Any] | None = None, gamma: float | None = None,
                    algorithm_kwargs: dict[str, Any] | None = None, callbacks: list[Any] | None = None) -> Experiment:
    """A BenchMARL experiment of `algorithm` ("mappo", "ippo", ...: BenchMARL's names) on a fleet task.

    A short-budget configuration (frames are env steps of one env copy, i.e. decision epochs);
    BenchMARL's own evaluation is off. `folder`: where BenchMARL writes its csv logs (None: a
    temporary folder, no logger). `model`: "mlp" (BenchMARL's, `num_cells` wide) or "cell_pointer"
    (`benchmarl_models`: per-cell logits, `model_kwargs` e.g. {"hidden": 64, "candidates": 8}; the
    task's `flatten_cells` must be False), for the policy and the critic alike. `gamma` (the
    experiment's discount), `algorithm_kwargs` (fields of the algorithm's config, e.g. `lmbda`) and
    `callbacks` (BenchMARL `Callback`s) change BenchMARL's defaults when given.
    """
    if algorithm not in algorithm_config_registry:
        raise ValueError(f"unknown BenchMARL algorithm {algorithm!r}; known: {sorted(algorithm_config_registry)}")
    task_class = task.get_task(task_config) if isinstance(task, UavbenchTask) else task
    algorithm_config = algorithm_config_registry[algorithm].get_from_yaml()
    for key, value in dict(algorithm_kwargs or {}).items():
        if not hasattr(algorithm_config, key):
            raise ValueError(f"{algorithm} has no config field {key!r}")
        setattr(algorithm_config, key, value)
    if model == "mlp":
        model_config = model_config_registry["mlp"].get_from_yaml()
        model_config.num_cells = list(num_cells)
    elif model == "cell_pointer":
        from .benchmarl_models import CellPointerConfig

        model_config = CellPointerConfig(**dict(model_kwargs or {}))
    else:
        raise ValueError(f"unknown model {model!r}; known: 'mlp', 'cell_pointer'")
    log = folder is not None  # a temporary folder gets no logger: one that wrote late would outlive its removal
    if log:
        Path(folder).mkdir(parents=True, exist_ok=True)
    else:
        folder = tempfile.mkdtemp(prefix="uavbench-benchmarl-")
    config = _experiment_config(max_frames=max_frames, frames_per_batch=frames_per_batch, n_envs=n_envs,
                                minibatch_size=minibatch_size, minibatch_iters=minibatch_iters, lr=lr, folder=folder,
                                log=log)
    if gamma is not None:
        config.gamma = float(gamma)
    return Experiment(task=task_class, algorithm_config=algorithm_config, model_config=model_config, seed=seed,
                      config=config, callbacks=list(callbacks or []))


def train(experiment: Experiment, *, threads: int | None = 1) -> Experiment:
    """Run the experiment to its frame budget on `threads` torch threads; returns it."""
    with torch_threads(threads):
        experiment.run()
    return experiment


# ---------------------------------------------------------------------------- save / load
def _plain(value: Any) -> Any:
    """A config value as JSON: classes by their import path, containers recursively."""
    if isinstance(value, type):
        return {"class": f"{value.__module__}.{value.__qualname__}"}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot save a config value of type {type(value).__name__}: {value!r}")


def _from_plain(value: Any) -> Any:
    """The inverse of `_plain`; only classes of `torch.nn` are imported."""
    if isinstance(value, dict) and set(value) == {"class"}:
        module, _, name = value["class"].rpartition(".")
        if not module.startswith("torch.nn"):
            raise ValueError(f"refusing to import {value['class']!r}: only torch.nn classes are loaded")
        return getattr(importlib.import_module(module), name)
    if isinstance(value, dict):
        return {k: _from_plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_plain(v) for v in value]
    return value


def _fields(config: Any) -> dict[str, Any]:
    return {f.name: _plain(getattr(config, f.name)) for f in dataclasses.fields(config)}


def save_policy(experiment: Experiment, folder: str | Path) -> Path:
    """Write the experiment's policy to `folder`: `benchmarl.json` (configs), `weights.pt` and
    `provenance.json` (so that `uavbench evaluate FOLDER` finds the task)."""
    import torch

    import uavbench

    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    algorithm = next(name for name, cls in algorithm_config_registry.items()
                     if isinstance(experiment.algorithm_config, cls))
    model = next(name for name, cls in model_config_registry.items() if isinstance(experiment.model_config, cls))
    meta = {
        "format": FORMAT,
        "algorithm": algorithm,
        "algorithm_config": _fields(experiment.algorithm_config),
        "model": model,
        "model_config": _fields(experiment.model_config),
        "critic_model_config": _fields(experiment.critic_model_config),
        "share_policy_params": bool(experiment.config.share_policy_params),
        "task": {"name": experiment.task.name, "config": _plain(experiment.task.config)},
        "env_kwargs": _plain(experiment.task.env_kwargs()),
        "group": GROUP,
        "seed": int(experiment.seed),
        "frames": int(experiment.total_frames),
        "versions": {"uavbench": uavbench.__version__, "benchmarl": _version("benchmarl"),
                     "torchrl": _version("torchrl"), "torch": torch.__version__},
    }
    torch.save(experiment.policy.state_dict(), root / WEIGHTS_FILE)
    (root / META_FILE).write_text(json.dumps(meta, indent=2) + "\n")
    # what `uavbench evaluate FOLDER` reads to pick the task and the evaluation seed
    provenance = {"agent": f"benchmarl-{algorithm}", "task_id": meta["env_kwargs"]["task"], "seed": meta["seed"],
                  "frames": meta["frames"], "versions": meta["versions"]}
    (root / "provenance.json").write_text(json.dumps(provenance, indent=2) + "\n")
    return root


def _version(dist: str) -> str:
    from importlib import metadata

    return metadata.version(dist)


def _checkpoint_error(message: str) -> Exception:
    from ..agents.checkpoint import CheckpointError

    return CheckpointError(message)


def load_policy(folder: str | Path, *, deterministic: bool = True) -> TorchRLPolicyAgent:
    """The policy saved by `save_policy` as a uavbench `Agent` (rebuilt by BenchMARL, weights loaded)."""
    import torch

    root = Path(folder)
    try:
        meta = json.loads((root / META_FILE).read_text())
    except (OSError, ValueError) as exc:
        raise _checkpoint_error(f"{root / META_FILE} cannot be read: {exc}") from exc
    if meta.get("format") != FORMAT:
        raise _checkpoint_error(f"{root / META_FILE} is not a {FORMAT} file (format {meta.get('format')!r})")
    algorithm_config = algorithm_config_registry[meta["algorithm"]](**_from_plain(meta["algorithm_config"]))
    model_cls = model_config_registry[meta["model"]]
    model_config = model_cls(**_from_plain(meta["model_config"]))
    critic_config = model_cls(**_from_plain(meta["critic_model_config"]))
    task = UavbenchTask[meta["task"]["name"]].get_task(copy.deepcopy(meta["task"]["config"]))
    with tempfile.TemporaryDirectory(prefix="uavbench-benchmarl-load-") as tmp:
        config = _experiment_config(max_frames=1, frames_per_batch=1, n_envs=1, minibatch_size=1, minibatch_iters=1,
                                    lr=1e-4, folder=tmp, log=False)
        config.share_policy_params = bool(meta["share_policy_params"])
        experiment = Experiment(task=task, algorithm_config=algorithm_config, model_config=model_config,
                                critic_model_config=critic_config, seed=int(meta["seed"]), config=config)
        try:
            state = torch.load(root / WEIGHTS_FILE, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises several kinds (OSError, UnpicklingError, RuntimeError)
            raise _checkpoint_error(f"{root / WEIGHTS_FILE} cannot be loaded as weights: {exc}") from exc
        try:
            experiment.policy.load_state_dict(state)
        except (RuntimeError, KeyError, TypeError) as exc:
            raise _checkpoint_error(f"{root / WEIGHTS_FILE} does not fit the saved configs: {exc}") from exc
        policy = experiment.policy
        experiment.collector.shutdown()
    env_kwargs = meta["env_kwargs"]
    agent = TorchRLPolicyAgent(policy, group=meta["group"], obs_mode=env_kwargs.get("obs_mode", "paper"),
                               deterministic=deterministic, action_mode=env_kwargs.get("action_mode", "step"),
                               cell_mask=env_kwargs.get("cell_mask", "any"))
    return agent
