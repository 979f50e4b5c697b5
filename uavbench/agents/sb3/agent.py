"""The SB3 baselines as uavbench agents: TLPPO/TLA2C/TLDQN and their controls (fleet PPO: shared.py).

    >>> from uavbench.agents.sb3 import SB3Agent
    >>> from uavbench import make_task
    >>> agent = SB3Agent(algo="ppo", transfer=True, tier="smoke")
    >>> agent.pretrain([make_task("uavbench/density-n40-v0", "train", i) for i in range(8)], budget_steps=3000)
    >>> curve = agent.adapt(make_task("uavbench/density-n40-v0", "test", 0), budget_steps=1500)
    >>> actions = agent.act(obs)          # (B, obs_dim) -> (B,), or (B, 1, obs_dim) -> (B, 1)

Transfer (`transfer=True`, the paper's TL* baselines): `pretrain` trains on the *pre-disaster*
layouts of the train tasks (the copies of one batched simulator hold different layouts and
cycle through all of them), then every `adapt` starts from those pre-trained weights and
trains on the test task's *post-disaster* layout. Control (`transfer=False`): `pretrain` does
nothing, `adapt` trains from a fresh, seeded initialisation with the same adaptation
hyperparameters and budget. docs/baselines.md documents every choice.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch as th
from numpy.typing import ArrayLike, NDArray
from stable_baselines3.common.policies import BasePolicy

from ...core.grid import N_MOVES
from ...core.params import SystemParams
from ...envs.vector import AoIVectorEnv
from ...tasks.types import Task
from ..base import Agent, AgentContext
from ..training.sampling import sample_from_logits
from ..training.budgets import check_budget, meters_budget, training_summary
from ..training.targets import discover_venv, resolve_target, target_key
from .budget import CurvePoint, CurveRecorder, curve_steps, train_off_policy, train_on_policy
from .checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .config import ALGOS, SB3Config, load_config
from .fleet import ReadyMaskedPolicy
from .models import ACTIVATIONS, arch_kwargs, make_model, standalone_policy
from .vec_env import AoISB3VecEnv

__all__ = ["SB3Agent", "resolve_target", "Evaluation"]

Evaluation = tuple[float, float]
"""(return, J) of one evaluation episode."""


class SB3Agent(Agent):
    """A stable-baselines3 DQN, A2C or PPO agent, with or without transfer (see module doc).

    Args:
      algo: "ppo", "a2c" or "dqn".
      transfer: True: pre-train on the train tasks, fine-tune on the test task (TL*);
        False: the from-scratch control (pretrain is a no-op).
      tier: budget tier whose hyperparameters to use ("smoke", "quick", "standard", "paper").
      device: torch device ("cpu", "cuda", "cuda:1", ...); nothing assumes a GPU.
      seed: seeds the network initialisation, SB3's sampling and exploration.
      config: a shipped config name or a TOML path (default: the algorithm's own file).
      overrides: hyperparameters replacing the file's in both phases (keys as in the file);
        {"network": "cnn"} trains a CNN over the grid observation (`obs_mode` becomes "grid").
      verbose: SB3 verbosity (0 silent).
    """

    name = "sb3"
    privileged = False
    obs_mode = "paper"
    fleet = False
    max_uavs = 1

    def __init__(self, *, algo: str = "ppo", transfer: bool = True, tier: str = "smoke", device: str = "cpu",
                 seed: int = 0, config: str | None = None, overrides: dict[str, Any] | None = None,
                 verbose: int = 0) -> None:
        if algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
        if self.fleet and algo != "ppo":
            raise ValueError(f"fleet (parameter-shared) training is implemented for PPO only, got algo={algo!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed!r}")
        try:
            self.device = th.device(device)
        except (RuntimeError, TypeError) as exc:
            raise ValueError(f"device must be a torch device such as 'cpu' or 'cuda', got {device!r}: {exc}") from None
        if self.device.type == "cuda" and not th.cuda.is_available():
            raise ValueError(f"device {device!r} asked for, but CUDA is not available here: use device='cpu'")
        self.algo = algo
        self.transfer = bool(transfer)
        self.tier = tier
        self.seed = int(seed)
        self.config_name = config if config is not None else ("ppo_shared" if self.fleet else algo)
        self.overrides = dict(overrides or {})
        self.verbose = int(verbose)
        # Resolve both phases now so that a bad tier, file or key fails at construction.
        self._configs = {phase: self._config(phase) for phase in ("pretrain", "adapt")}
        if self._configs["adapt"].algo != algo:
            raise ValueError(f"config {self.config_name!r} is for {self._configs['adapt'].algo!r}, not {algo!r}")
        networks = {c.own.get("network", "mlp") for c in self._configs.values()}
        if len(networks) != 1:
            raise ValueError(f"network must be the same in pre-training and adaptation, got {sorted(networks)}")
        self.network = networks.pop()
        if self.network == "cnn" and self.fleet:
            raise ValueError("network='cnn' is implemented for the single-UAV agents only; the fleet agents "
                             "(ppo-shared, tlppo-shared) act on the paper observation: use network='mlp'")
        self.obs_mode = "grid" if self.network == "cnn" else "paper"
        self.name = ("tl" if transfer else "") + algo + ("-shared" if self.fleet else "") + \
            ("-cnn" if self.network == "cnn" else "")
        self._policy: BasePolicy | None = None
        self._pretrained: dict[str, th.Tensor] | None = None
        self._obs_shape: tuple[int, ...] | None = None
        self._n_uavs: int | None = None
        self._session: dict[str, Any] | None = None
        self._resume: tuple[bytes, dict[str, th.Tensor]] | None = None
        self._arch: tuple[tuple[int, ...], str] = (self._configs["adapt"].net_arch, self._configs["adapt"].activation)
        self.act_mode = str(self._configs["adapt"].own["act_mode"])
        if self.act_mode == "sample" and algo == "dqn":
            raise ValueError("act_mode='sample' needs a policy distribution; DQN acts greedily on its Q-values")
        self.curve: list[CurvePoint] = []
        self.history: dict[str, Any] = {"pretrain_steps": 0, "pretrain_tasks": [], "adapt_steps": 0,
                                        "adapt_task": None}

    def __repr__(self) -> str:
        net = ", network='cnn'" if self.network == "cnn" else ""
        return (f"{type(self).__name__}(algo={self.algo!r}, transfer={self.transfer}, tier={self.tier!r}, "
                f"device={str(self.device)!r}, seed={self.seed}{net})")

    @property
    def _obs_dim(self) -> int | None:
        """Numbers in one UAV's observation (its shape's product), None before any policy."""
        return None if self._obs_shape is None else int(np.prod(self._obs_shape))

    def __deepcopy__(self, memo: dict[int, Any]) -> "SB3Agent":
        """A copy with the policy and the pre-trained weights (the harness copies the pre-trained
        agent once per test task). The copy has no adaptation session: adapting it to the task
        it was copied in the middle of resumes from the current weights, with a fresh optimiser,
        replay buffer and exploration schedule."""
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        skip = ("_policy", "_session", "_resume")
        new.__dict__.update({k: copy.deepcopy(v, memo) for k, v in self.__dict__.items() if k not in skip})
        new._session, new._resume, new._policy = None, self._resume, None
        if self._policy is not None:
            state = {k: v.detach().clone() for k, v in self._policy.state_dict().items()}
            new._policy = new._standalone_policy(self._obs_shape, *self._arch)
            new._policy.load_state_dict(state)
            new._policy.set_training_mode(False)
            if self._session is not None:
                new._resume = (self._session["key"], {k: v.cpu() for k, v in state.items()})
        return new

    # ------------------------------------------------------------------ configuration
    def _config(self, phase: str) -> SB3Config:
        return load_config(self.config_name, tier=self.tier, phase=phase, transfer=self.transfer,
                           overrides=self.overrides)

    def _policy_kwargs(self, cfg: SB3Config) -> dict[str, Any]:
        return self._arch_kwargs(cfg.net_arch, cfg.activation)

    def _arch_kwargs(self, net_arch: Sequence[int], activation: str) -> dict[str, Any]:
        """SB3 policy_kwargs of the architecture: the net_arch MLP, behind the conv stack for network "cnn"."""
        return arch_kwargs(self.network, net_arch, activation)

    def _sb3_kwargs(self, cfg: SB3Config, n_uavs: int) -> dict[str, Any]:
        return dict(cfg.sb3_kwargs)

    # ------------------------------------------------------------------ envs (fleet overrides)
    def _make_env(self, layouts: Sequence[ArrayLike], params: SystemParams, n_uavs: int, n_envs: int,
                  train_reward: str | None = None, make_venv: Callable[[int], Any] | None = None):
        if n_uavs != 1:
            raise ValueError(f"{self.name} drives one UAV; this task has K = {n_uavs}: use the parameter-shared "
                             "fleet agents 'ppo-shared' / 'tlppo-shared' (uavbench.agents.sb3.SharedPPOAgent)")
        return AoISB3VecEnv(layouts, params, n_envs=n_envs, obs_mode=self.obs_mode, train_reward=train_reward,
                            make_venv=make_venv)

    def _evaluator(self, layout: NDArray[np.float64], params: SystemParams, n_uavs: int) -> Callable[[], Evaluation]:
        """One deterministic episode of the current policy on `layout`: (return, J)."""
        env = AoIVectorEnv(1, sensor_positions=layout, params=params, obs_mode=self.obs_mode)

        def evaluate() -> tuple[float, float]:
            obs, _ = env.reset()
            rng = np.random.default_rng([self.seed, 0x5EED])  # each evaluation: a function of the policy
            total = 0.0
            while True:
                obs, reward, terminated, _, info = env.step(self._predict(obs, rng))
                total += float(reward[0])
                if terminated[0]:
                    return total, float(info["episode"]["J"][0])

        return evaluate

    def _predict(self, obs: NDArray[np.float32], rng: np.random.Generator | None = None) -> NDArray[np.int64]:
        """Actions of the current policy: its argmax, or (act_mode "sample") a draw seeded by `rng`."""
        if self.act_mode == "greedy":
            actions, _ = self._policy.predict(obs, deterministic=True)
            return np.asarray(actions, dtype=np.int64).reshape(len(obs))
        with th.no_grad():
            x = th.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
            logits = self._policy.get_distribution(x).distribution.logits.double().cpu().numpy()
        rng = np.random.default_rng(self.seed) if rng is None else rng
        return sample_from_logits(logits, rng).reshape(len(obs))

    # ------------------------------------------------------------------ models and policies
    def _make_model(self, cfg: SB3Config, env: Any, budget: int, n_uavs: int):
        """A fresh SB3 model on `env`, its rollout fitted to `budget` and DQN's epsilon in env steps."""
        return make_model(self.algo, ReadyMaskedPolicy if self.fleet else "MlpPolicy", env, cfg,
                          self._sb3_kwargs(cfg, n_uavs), budget, n_steps=self._n_steps(cfg), seed=self.seed,
                          device=self.device, verbose=self.verbose, policy_kwargs=self._policy_kwargs(cfg))

    @staticmethod
    def _n_steps(cfg: SB3Config) -> int:
        return int(cfg.sb3_kwargs.get("n_steps", 2048))

    def _train(self, model, env, budget: int, recorder: CurveRecorder | None, cfg: SB3Config):
        if self.algo == "dqn":
            return train_off_policy(model, env, budget, recorder)
        return train_on_policy(model, env, budget, recorder, n_steps=self._n_steps(cfg))

    def _standalone_policy(self, obs_shape: Sequence[int], net_arch: Sequence[int], activation: str) -> BasePolicy:
        """A policy of the trained architecture (the conv stack included) without a model or an env (for loading)."""
        return standalone_policy(self.algo, self.fleet, obs_shape, self._arch_kwargs(net_arch, activation),
                                 self.device)

    def _load_weights(self, policy: BasePolicy, state: dict[str, th.Tensor], what: str) -> None:
        try:
            policy.load_state_dict(state, strict=True)
        except RuntimeError as exc:
            raise CheckpointError(f"{what} do not fit this {self.name} network: {exc}") from None

    def _obs_shape_of(self, env: Any) -> tuple[int, ...]:
        """The shape of one UAV's observation in the training env `env`."""
        return tuple(int(s) for s in env.observation_space.shape)

    # ------------------------------------------------------------------ Agent interface
    def pretrain(self, train_tasks: Sequence[Task], env_factory: Callable[..., Any] | None = None,
                 budget_steps: int | None = None) -> dict[str, Any]:
        """Train on the pre-disaster layouts of `train_tasks` within `budget_steps` env steps.

        A no-op for the controls (`transfer=False`). `env_factory` is accepted for the `Agent`
        interface and not used: the agent builds one batched simulator from the tasks' layouts
        (the harness meters every simulator step, its own envs' or not; docs/baselines.md).
        Returns a summary (steps used, training episodes, their mean return and J).
        """
        budget = check_budget(budget_steps)
        tasks = list(train_tasks)
        if not self.transfer:
            # No pre-training; an untrained policy of the seeded initialisation acts until the
            # first adaptation, so that the zero-shot point of a control is defined (no step taken).
            if tasks and all(isinstance(t, Task) for t in tasks):
                cfg = self._configs["adapt"]
                env = self._make_env([tasks[0].before], tasks[0].params, tasks[0].n_uavs, 1,
                                     cfg.own["train_reward"])
                model = self._make_model(cfg, env, 4096, tasks[0].n_uavs)  # budget only sizes buffers
                self._policy, self._arch = model.policy, (cfg.net_arch, cfg.activation)
                self._obs_shape, self._n_uavs = self._obs_shape_of(env), tasks[0].n_uavs
                env.close()
            return {"steps": 0, "episodes": 0, "skipped": "control agents get no pre-training"}
        if not tasks or not all(isinstance(t, Task) for t in tasks):
            raise TypeError("train_tasks must be a non-empty sequence of uavbench Tasks (make_task(id, 'train', i))")
        params, n_uavs = tasks[0].params, tasks[0].n_uavs
        for t in tasks[1:]:
            if t.params != params or t.n_uavs != n_uavs or t.n_sensors != tasks[0].n_sensors:
                raise ValueError(f"train tasks must share N, K and the system parameters; {t!r} differs from "
                                 f"{tasks[0]!r}")
        cfg = self._configs["pretrain"]
        env = self._make_env([t.before for t in tasks], params, n_uavs, cfg.n_envs, cfg.own["train_reward"])
        model = self._make_model(cfg, env, budget, n_uavs)
        callback = self._train(model, env, budget, None, cfg)
        self._session, self._resume = None, None
        self._policy, self._arch = model.policy, (cfg.net_arch, cfg.activation)
        self._pretrained = {k: v.detach().cpu().clone() for k, v in model.policy.state_dict().items()}
        self._obs_shape, self._n_uavs = self._obs_shape_of(env), n_uavs
        env.close()
        self.history.update(pretrain_steps=int(env.decisions),
                            pretrain_tasks=sorted({f"{t.task_id}:{t.split}:{t.index}" for t in tasks}))
        return training_summary(env.decisions, callback.episodes)

    def adapt(self, env: Any, budget_steps: int | None = None, *, curve_points: int | None = None) -> list[CurvePoint]:
        """Train on a new task for at most `budget_steps` more env steps; return its learning curve.

        `env` is a `Task` (its post-disaster layout is used) or a uavbench env of the task (its
        layout; the harness's metered env included). The first call on a task starts an
        adaptation *session*: transfer agents from the pre-trained weights (every new task
        restarts from them, so one test task never leaks into the next), controls from a fresh
        seeded initialisation. Further calls on the same layout continue that session (the
        harness adapts in chunks and evaluates between them).

        Curve: `curve_points` deterministic evaluation episodes spread over this call, from its
        first step (step 0 of the session: the zero-shot point) to its last, plus the training
        episodes completed in between (`CurvePoint`; steps are the session's). Default: the
        tier's `curve_points`, but none for an env that meters a budget (the harness's): there
        every evaluation episode would be charged to the budget, and the harness measures the
        curve itself. Evaluation episodes never train and are not counted in `budget_steps`.
        """
        budget = check_budget(budget_steps)
        layout, params, n_uavs, task_id = resolve_target(env)
        cfg = self._configs["adapt"]
        key = target_key(layout, params, n_uavs)
        session = self._session
        if session is None or session["key"] != key:
            session = self._start_session(key, layout, params, n_uavs, task_id, budget, cfg, discover_venv(env))
        if curve_points is None:
            curve_points = 0 if meters_budget(env) else int(cfg.own.get("curve_points", 3))
        train_env, model = session["env"], session["model"]
        start = int(train_env.decisions)
        recorder = None
        if curve_points > 0:
            planned = [start + x for x in curve_steps(budget, curve_points)]
            recorder = CurveRecorder(planned, session["evaluate"])
            recorder.start(start)
        self._train(model, train_env, budget, recorder, cfg)
        points = recorder.finish(int(train_env.decisions)) if recorder is not None else []
        for point in points:
            if not self.curve or point.steps != self.curve[-1].steps:
                self.curve.append(point)
        self.history.update(adapt_steps=int(train_env.decisions), adapt_task=task_id)
        return points

    def _start_session(self, key: bytes, layout, params: SystemParams, n_uavs: int, task_id: str | None,
                       budget: int, cfg: SB3Config, make_venv: Callable[[int], Any] | None = None) -> dict[str, Any]:
        """A new adaptation: its env copies of `layout`, a model initialised as the agent kind says."""
        if self._session is not None:
            self._session["env"].close()
            self._session = None
        if self.transfer and self._pretrained is None:
            raise RuntimeError(f"{self.name} adapts pre-trained weights: call pretrain() first, or load() a "
                               "pre-trained checkpoint")
        train_env = self._make_env([layout], params, n_uavs, cfg.n_envs, cfg.own["train_reward"], make_venv)
        obs_shape = self._obs_shape_of(train_env)
        if self.transfer and obs_shape != self._obs_shape:
            train_env.close()
            raise ValueError(f"{self.name} was pre-trained on observations of shape {self._obs_shape}; this "
                             f"task's are {obs_shape} (another N, grid or K): pre-train on the same task family")
        model = self._make_model(cfg, train_env, budget, n_uavs)
        if self._resume is not None and self._resume[0] == key:
            self._load_weights(model.policy, self._resume[1], "the weights to resume from")
        elif self.transfer:
            self._load_weights(model.policy, self._pretrained, "the pre-trained weights")
        if self.algo == "dqn":  # the target network starts as the (pre-trained) online network
            model.q_net_target.load_state_dict(model.q_net.state_dict())
        self._resume = None
        self._policy, self._arch = model.policy, (cfg.net_arch, cfg.activation)
        self._obs_shape, self._n_uavs = obs_shape, n_uavs
        self.curve = []
        self._session = {"key": key, "env": train_env, "model": model,
                         "evaluate": self._evaluator(layout, params, n_uavs)}
        return self._session

    def reset(self, context: AgentContext) -> None:
        if context.obs_mode != self.obs_mode:
            raise ValueError(f"{self.name} acts on the {self.obs_mode} observation (network={self.network!r}), got "
                             f"obs_mode={context.obs_mode!r}")

    def act(self, obs: NDArray[np.float32], context: AgentContext | None = None) -> NDArray[np.int64]:
        """Actions (greedy, or sampled with `context.rng` when act_mode is "sample"): (B, obs_dim) ->
        (B,), or (B, K, obs_dim) -> (B, K) as the harness calls it."""
        self._require_policy()
        # Without a context, a sampling agent draws from a generator of its seed made afresh, so
        # that act() stays a function of the observations (the harness always passes its context).
        rng = context.rng if context is not None else np.random.default_rng(self.seed)
        x = np.asarray(obs, dtype=np.float32)
        nd = len(self._obs_shape)  # 1 for the paper observation, 3 for the grid's (6, C, C)
        if x.ndim == nd + 2:
            b, k = x.shape[:2]
            if k != 1:
                raise ValueError(f"{self.name} drives one UAV, got observations of K = {k} UAVs")
            return self._act_flat(x[:, 0], rng).reshape(b, 1)
        if x.ndim != nd + 1:
            dims = "obs_dim" if nd == 1 else ", ".join(map(str, self._obs_shape))
            raise ValueError(f"obs must be (B, {dims}) or (B, K, {dims}), got shape {x.shape}")
        return self._act_flat(x, rng)

    def _act_flat(self, x: NDArray[np.float32], rng: np.random.Generator | None = None) -> NDArray[np.int64]:
        if x.shape[1:] != self._obs_shape:
            got = x.shape[-1] if len(self._obs_shape) == 1 else x.shape[1:]
            want = self._obs_dim if len(self._obs_shape) == 1 else self._obs_shape
            raise ValueError(f"{self.name} was trained on observations of size {want}, got {got}")
        return self._predict(x, rng)

    def _require_policy(self) -> None:
        if self._policy is None:
            raise RuntimeError(f"{self.name} has no policy yet: pretrain(), adapt() or load() it first")

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path) -> Path:
        """Write the policy (and the pre-trained weights) into the checkpoint directory `path`."""
        self._require_policy()
        cfg = self._configs["adapt"]
        meta = {
            "agent": self.name, "class": type(self).__name__, "algo": self.algo, "transfer": self.transfer,
            "fleet": self.fleet, "tier": self.tier, "seed": self.seed, "obs_dim": self._obs_dim,
            "obs_shape": list(self._obs_shape), "network": self.network, "obs_mode": self.obs_mode,
            "overrides": self.overrides,
            "n_uavs": self._n_uavs, "n_actions": N_MOVES, "net_arch": list(self._arch[0]), "activation": self._arch[1],
            "config": {phase: c.to_dict() for phase, c in self._configs.items()}, "history": self.history,
            "curve": [p.to_dict() for p in self.curve],
        }
        policy = self._policy.state_dict()
        pretrained = self._pretrained or {}
        # Right after pre-training the policy *is* the pre-trained network: store it once.
        same = bool(pretrained) and pretrained.keys() == policy.keys() and all(
            th.equal(pretrained[k].cpu(), v.detach().cpu()) for k, v in policy.items())
        meta["pretrained_is_policy"] = same
        weights = {"policy": policy, "pretrained": {} if same else pretrained}
        return save_checkpoint(path, meta, weights)

    def load(self, path: str | Path) -> "SB3Agent":
        """Load a checkpoint written by `save` of the same kind of agent (same algo, fleet and network)."""
        meta, weights = load_checkpoint(path)
        stored = dict(meta, network=meta.get("network", "mlp"))  # checkpoints before the CNN hold MLPs
        for key, mine in (("algo", self.algo), ("fleet", self.fleet), ("network", self.network)):
            if stored.get(key) != mine:
                raise CheckpointError(f"{path} holds a {meta.get('agent')!r} agent ({key}={stored.get(key)!r}); this "
                                      f"is {self.name} ({key}={mine!r}): use SB3Agent.from_checkpoint(path)")
        try:
            obs_shape = tuple(int(s) for s in meta.get("obs_shape") or [meta["obs_dim"]])
            n_uavs = int(meta["n_uavs"])
            net_arch, activation = [int(u) for u in meta["net_arch"]], str(meta["activation"])
            if activation not in ACTIVATIONS:
                raise ValueError(activation)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{path}: agent.json lacks a valid obs_dim / n_uavs / net_arch / activation "
                                  f"({exc})") from None
        if "policy" not in weights:
            raise CheckpointError(f"{path}: weights.pt has no 'policy' state dict")
        try:
            policy = self._standalone_policy(obs_shape, net_arch, activation)
        except ValueError as exc:  # e.g. a conv stack over a shape that is not a grid
            raise CheckpointError(f"{path}: its obs_shape {list(obs_shape)} does not fit a {self.name} network: "
                                  f"{exc}") from None
        self._load_weights(policy, weights["policy"], f"{path}'s policy weights")
        pretrained = weights.get("pretrained") or None
        if meta.get("pretrained_is_policy"):
            pretrained = {k: v.detach().clone() for k, v in weights["policy"].items()}
        if pretrained is not None:
            self._load_weights(self._standalone_policy(obs_shape, net_arch, activation), pretrained,
                               f"{path}'s pre-trained weights")
        policy.set_training_mode(False)
        if self._session is not None:
            self._session["env"].close()
        self._session, self._resume = None, None
        self._policy, self._pretrained = policy, pretrained
        self._arch = (tuple(net_arch), activation)
        self._obs_shape, self._n_uavs = obs_shape, n_uavs
        self.history = dict(meta.get("history") or self.history)
        self.curve = [CurvePoint(**p) for p in meta.get("curve") or []]
        return self

    @classmethod
    def from_checkpoint(cls, path: str | Path, *, device: str = "cpu") -> "SB3Agent":
        """A new agent of the algo, transfer, tier, seed and overrides (network included) of the checkpoint.

        `SB3Agent.from_checkpoint` reads the single-UAV agents' checkpoints, `SharedPPOAgent.from_checkpoint`
        the fleet agents'; `uavbench.agents.saved.load_saved_agent(path)` picks the kind itself.
        """
        meta, _ = load_checkpoint(path)
        if bool(meta.get("fleet")) != cls.fleet:
            kind = "a fleet" if meta.get("fleet") else "a single-UAV"
            other = "SharedPPOAgent" if meta.get("fleet") else "SB3Agent"
            raise CheckpointError(f"{path} holds {kind} agent: load it with {other}.from_checkpoint(path) or "
                                  "uavbench.agents.saved.load_saved_agent(path)")
        kind = cls if cls.fleet else SB3Agent
        try:
            overrides = dict(meta.get("overrides") or {})
            if meta.get("network", "mlp") != "mlp":
                overrides["network"] = meta["network"]
            agent = kind(algo=meta["algo"], transfer=bool(meta["transfer"]), tier=meta["tier"], device=device,
                         seed=int(meta["seed"]), overrides=overrides or None)
        except (KeyError, ValueError, TypeError) as exc:
            raise CheckpointError(f"{path}: agent.json does not describe a valid agent ({exc})") from None
        return agent.load(path)


