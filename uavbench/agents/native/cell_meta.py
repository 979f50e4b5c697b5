"""MLDRL over the cell picker: the paper's meta-learning algorithm (MAML, TRPO meta step) on `CellScorer`.

The algorithm is the one of `uavbench.agents.mldrl` (Algorithm 1; the inner update and the TRPO
meta step are the same functions, `mldrl.meta`), with the decisions of the native semi-MDP
rollouts in place of the paper's moves:

  1. sample I train layouts; one `BatchedSim` of I x W copies (copy c plays layout c // W);
  2. one episode per copy with the meta-policy theta (training decisions D^tr); GAE over each
     copy's decisions (a decision of k moves discounts its successor by gamma^k); the value
     network is fitted on them (Adam);
  3. the inner update of every task at once (eq. 19, vmapped): theta_i;
  4. one episode per copy with its task's theta_i (validation decisions D^vd); GAE, value fit;
  5. the TRPO meta step (eqs. 20-21) over the I tasks.

Policy and value are two `CellScorer`s: the policy's parameters theta (its value head left out)
are what the two levels update, functionally (`torch.func.functional_call`); the value network
is fitted by Adam only, so fitting it never moves the policy. Pre-training may start by imitating
the greedy rule (DAgger, as `cellpick` does), which the leaderboard then labels. Adaptation to a
new task repeats the inner update: batches of `adapt_episodes` episodes, one step of eq. 19 each.

Budgets are env steps, never exceeded: an iteration runs only whole episodes (2 I W of them; with
fewer tasks, or fewer episodes per task, when the budget left is smaller).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor
from torch.func import functional_call, vmap

from ...core.dynamics import BatchedSim
from ...core.layout import Layout, compile_layout
from ...core.params import SystemParams
from ..mldrl.meta import MetaProblem, adapt_one, inner_path, trpo_meta_step
from ..mldrl.trainer import subsample
from ..training.sampling import sample_from_logits
from ..training.training_reward import DEFAULT_TRAIN_REWARD
from .controllers import CELL_FEATURES, CellController
from .networks import CellScorer
from .ppo import gae
from .rollout import DecisionBatch, run_episodes

__all__ = ["CellMetaConfig", "CellMetaTrainer"]


@dataclass(frozen=True)
class CellMetaConfig:
    """The meta-learning hyperparameters of `mldrl-cell` (network and imitation: the agent's `NativeConfig`)."""

    I: int = 8
    """Tasks per meta-iteration."""
    W: int = 4
    """Episodes per task and phase (training, validation)."""
    inner_lr: float = 0.05
    """alpha_1: step size of the inner update (eq. 19) and, by default, of adaptation."""
    n_inner_steps: int = 1
    first_order: bool = False
    max_kl: float = 0.01
    cg_iters: int = 10
    cg_damping: float = 0.1
    fvp_subsample: float = 0.5
    ls_backtracks: int = 10
    ls_ratio: float = 0.5
    gamma: float = 0.999
    """Discount per move (a decision of k moves: gamma^k)."""
    gae_lambda: float = 0.95
    value_lr: float = 1e-3
    value_epochs: int = 4
    value_minibatch: int = 256
    task_chunk: int = 0
    adapt_episodes: int | None = None
    """Episodes per adaptation batch (one inner update each); None: W."""
    adapt_lr: float | None = None
    """Step size of the adaptation updates; None: inner_lr."""
    train_reward: str = DEFAULT_TRAIN_REWARD

    def __post_init__(self) -> None:
        for name, low in {"I": 1, "W": 1, "n_inner_steps": 1, "cg_iters": 1, "ls_backtracks": 1,
                          "value_epochs": 0, "value_minibatch": 1, "task_chunk": 0}.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"CellMetaConfig.{name} must be an int >= {low}, got {value!r}")
        if self.adapt_episodes is not None and (not isinstance(self.adapt_episodes, int) or self.adapt_episodes < 1):
            raise ValueError(f"CellMetaConfig.adapt_episodes must be None or an int >= 1, got {self.adapt_episodes!r}")
        for name in ("inner_lr", "max_kl", "value_lr"):
            if not getattr(self, name) > 0:
                raise ValueError(f"CellMetaConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.adapt_lr is not None and not self.adapt_lr > 0:
            raise ValueError(f"CellMetaConfig.adapt_lr must be None or > 0, got {self.adapt_lr!r}")
        if not 0 < self.fvp_subsample <= 1 or not 0 < self.ls_ratio < 1:
            raise ValueError("CellMetaConfig.fvp_subsample must be in (0, 1] and ls_ratio in (0, 1)")
        for name in ("gamma", "gae_lambda"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"CellMetaConfig.{name} must be in [0, 1], got {getattr(self, name)!r}")

    @property
    def adapt_batch(self) -> int:
        return self.W if self.adapt_episodes is None else self.adapt_episodes

    @property
    def adapt_step_size(self) -> float:
        return self.inner_lr if self.adapt_lr is None else self.adapt_lr

    def replace(self, **changes: Any) -> "CellMetaConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "CellMetaConfig":
        unknown = sorted(set(data) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"unknown CellMetaConfig field(s) {unknown}")
        return cls(**data)





class _TaggedController:
    """A controller whose decision inputs also say which copy decides ("copy"), so that a policy with
    one parameter set per task can pick its rows' parameters."""

    def __init__(self, inner: CellController) -> None:
        self._inner = inner

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def inputs(self, obs: NDArray[np.float32], rows: NDArray[np.int64]) -> dict[str, NDArray]:
        out = self._inner.inputs(obs, rows)
        out["copy"] = rows.astype(np.int64)
        return out


def _pad_choices(x: Tensor, width: int) -> Tensor:
    """Pad the candidate axis (axis 2 of a task batch (I, n, P, ...)) to `width` (zeros / False: invalid)."""
    if x.shape[2] == width:
        return x
    pad = torch.zeros((*x.shape[:2], width - x.shape[2], *x.shape[3:]), dtype=x.dtype)
    return torch.cat([x, pad], dim=2)


class CellMetaTrainer:
    """Meta-parameters (theta), the value network and the learning state of one `mldrl-cell` run."""

    def __init__(self, config: CellMetaConfig, params: SystemParams, *, width: int, max_candidates: int,
                 attention: bool = False, seed: int = 0, policy: CellScorer | None = None) -> None:
        """`policy`: a network to start from (e.g. one pre-trained by imitation); default a fresh one."""
        self.cfg = config
        self.params = params
        self.max_candidates = int(max_candidates)
        self.rng = np.random.default_rng(seed)
        self.gen = torch.Generator().manual_seed(int(seed))
        if policy is None:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(seed)
                policy = CellScorer(len(CELL_FEATURES), width, attention)
        self.template = policy
        self.theta: dict[str, Tensor] = {k: v.detach().clone() for k, v in policy.named_parameters()
                                         if not k.startswith("v.")}
        self.value_net = copy.deepcopy(policy)
        self.value_opt = torch.optim.Adam(self.value_net.parameters(), lr=config.value_lr, eps=1e-5)
        self.total_steps = 0
        self.history: list[dict[str, Any]] = []
        self._compiled: dict[bytes, Layout] = {}

    # ------------------------------------------------------------------ the policy as a function
    def logits(self, theta: dict[str, Tensor], data: dict[str, Tensor]) -> Tensor:
        """Logits of the policy with parameters `theta` on the decisions of `data` ("cells", "valid")."""
        return functional_call(self.template, theta, ({"cells": data["cells"], "valid": data["valid"]},))[0]

    def _policy(self, thetas: dict[str, Tensor] | None, theta: dict[str, Tensor], w: int, sample: bool):
        """The rollout policy: `theta` for every copy, or `thetas` (I, ...) with copy c using task c // w."""
        def act(inputs: dict[str, NDArray]):
            x = {k: torch.from_numpy(np.ascontiguousarray(inputs[k])) for k in ("cells", "valid")}
            with torch.no_grad():
                if thetas is None:
                    logits = self.logits(theta, x)
                else:
                    task = inputs["copy"] // w
                    logits = torch.empty(x["valid"].shape)
                    for t in np.unique(task):
                        sel = torch.from_numpy(task == t)
                        logits[sel] = self.logits({k: v[int(t)] for k, v in thetas.items()},
                                                  {k: v[sel] for k, v in x.items()})
                value = self.value_net(x)[1]
                logp_all = torch.log_softmax(logits, dim=-1).numpy()
            choice = sample_from_logits(logp_all, self.rng) if sample else logp_all.argmax(-1)
            logp = np.take_along_axis(logp_all, choice[:, None], axis=1)[:, 0]
            return choice.astype(np.int64), logp.astype(np.float32), value.numpy().astype(np.float32)
        return act

    # ------------------------------------------------------------------ rollouts and batches
    def _compile(self, layouts: Sequence[NDArray[np.float64]]) -> list[Layout]:
        out = []
        for lay in layouts:
            key = np.asarray(lay).tobytes()
            if key not in self._compiled:
                self._compiled[key] = compile_layout(np.asarray(lay, dtype=np.float64), self.params)
            out.append(self._compiled[key])
        return out

    def rollout(self, copies: Sequence[NDArray[np.float64]], theta: dict[str, Tensor],
                thetas: dict[str, Tensor] | None = None, w: int = 1, *, meta: bool = True) -> DecisionBatch:
        """One episode on every copy (one layout each) with `theta`, or with its task's `thetas`;
        `meta`: the steps count as meta-training (`total_steps`), else as adaptation."""
        sim = BatchedSim(self._compile(copies), self.params)
        controller = _TaggedController(CellController(self.params, len(copies), self.max_candidates))
        batch = run_episodes(sim, controller, self._policy(thetas, theta, w, sample=True), gamma=self.cfg.gamma,
                             train_reward=self.cfg.train_reward)
        if meta:
            self.total_steps += batch.env_steps
        return batch

    def _fit_value(self, batch: DecisionBatch, returns: NDArray[np.float64]) -> float:
        """Adam epochs on 0.5 (v - return)^2 over the batch's decisions; returns the last loss."""
        x = {k: torch.from_numpy(np.ascontiguousarray(batch.inputs[k])) for k in ("cells", "valid")}
        ret = torch.from_numpy(returns.astype(np.float32))
        n, size, loss = len(ret), min(self.cfg.value_minibatch, len(ret)), math.nan
        for _ in range(self.cfg.value_epochs):
            perm = torch.randperm(n, generator=self.gen)
            for start in range(0, n, size):
                idx = perm[start:start + size]
                v = self.value_net({k: t[idx] for k, t in x.items()})[1]
                err = 0.5 * (v - ret[idx]).pow(2).mean()
                self.value_opt.zero_grad()
                err.backward()
                self.value_opt.step()
                loss = float(err.detach())
        return loss

    def task_batch(self, batch: DecisionBatch, adv: NDArray[np.float64], n_tasks: int, w: int) -> dict[str, Tensor]:
        """Decisions grouped by task (I, n, ...), padded (weight 0); advantages normalised per task;
        weight = mask / (W m_i), m_i the decisions of the task's longest episode (eq. 18)."""
        task = batch.env // w
        counts = np.bincount(task, minlength=n_tasks)
        n = max(int(counts.max()), 1)
        width = batch.inputs["valid"].shape[1]
        cells = np.zeros((n_tasks, n, width, batch.inputs["cells"].shape[2]), dtype=np.float32)
        valid = np.zeros((n_tasks, n, width), dtype=bool)
        act = np.zeros((n_tasks, n), dtype=np.int64)
        adv_t = np.zeros((n_tasks, n))
        mask = np.zeros((n_tasks, n))
        per_episode = np.bincount(batch.env, minlength=n_tasks * w).reshape(n_tasks, w)
        for i in range(n_tasks):
            sel = np.flatnonzero(task == i)
            k = len(sel)
            cells[i, :k] = batch.inputs["cells"][sel]
            valid[i, :k] = batch.inputs["valid"][sel]
            act[i, :k] = batch.choice[sel]
            a = adv[sel]
            adv_t[i, :k] = (a - a.mean()) / (a.std() + 1e-8) if k > 1 else a
            mask[i, :k] = 1.0
        weight = mask / (w * np.maximum(per_episode.max(1), 1))[:, None]
        return {"cells": torch.from_numpy(cells), "valid": torch.from_numpy(valid), "act": torch.from_numpy(act),
                "adv": torch.from_numpy(adv_t.astype(np.float32)), "weight": torch.from_numpy(weight.astype(np.float32)),
                "mask": torch.from_numpy(mask.astype(np.float32))}

    # ------------------------------------------------------------------ meta-training
    def shape_that_fits(self, budget_left: int) -> tuple[int, int]:
        """(tasks, episodes per task) of the largest iteration of whole episodes within `budget_left`."""
        per_episode = self.params.max_decisions
        tasks = min(self.cfg.I, budget_left // (2 * self.cfg.W * per_episode))
        if tasks >= 1:
            return int(tasks), self.cfg.W
        return (1, int(min(self.cfg.W, budget_left // (2 * per_episode))))

    def meta_iteration(self, layouts: Sequence[NDArray[np.float64]], w: int) -> dict[str, Any]:
        """One iteration of Algorithm 1 on the task layouts `layouts`, `w` episodes per task and phase."""
        cfg = self.cfg
        n_tasks = len(layouts)
        copies = [lay for lay in layouts for _ in range(w)]
        before = self.total_steps

        batch_tr = self.rollout(copies, self.theta)
        adv_tr, ret_tr = gae(batch_tr, cfg.gamma, cfg.gae_lambda)
        self._fit_value(batch_tr, ret_tr)
        tr = self.task_batch(batch_tr, adv_tr, n_tasks, w)
        path = inner_path(self.theta, self.logits, tr, cfg.inner_lr, cfg.n_inner_steps)
        adapted = path[-1]

        batch_val = self.rollout(copies, self.theta, adapted, w)
        adv_val, ret_val = gae(batch_val, cfg.gamma, cfg.gae_lambda)
        v_loss = self._fit_value(batch_val, ret_val)
        val = self.task_batch(batch_val, adv_val, n_tasks, w)
        width = max(tr["valid"].shape[2], val["valid"].shape[2])
        for data in (tr, val):  # one candidate axis for both phases
            for key in ("cells", "valid"):
                data[key] = _pad_choices(data[key], width)
        with torch.no_grad():
            logits_old = vmap(self.logits)(adapted, val)
        val["logits_old"] = logits_old
        val["logp_old"] = torch.log_softmax(logits_old, -1).gather(-1, val["act"].unsqueeze(-1)).squeeze(-1)
        val["kl_weight"] = val["mask"] / val["mask"].sum(1, keepdim=True).clamp_min(1.0)
        val_sub = subsample(val, ("cells", "valid", "logits_old", "mask"), cfg.fvp_subsample, self.gen)
        val_sub["kl_weight"] = val_sub["mask"] / val_sub["mask"].sum(1, keepdim=True).clamp_min(1.0)
        tr_sub = subsample(tr, ("cells", "valid", "act", "adv", "weight"), cfg.fvp_subsample, self.gen)

        problem = MetaProblem(self.logits, tr, val, tr_sub, val_sub, cfg.inner_lr, cfg.n_inner_steps,
                              cfg.first_order, cfg.task_chunk)
        problem.seed_path(self.theta, path)
        self.theta, info = trpo_meta_step(self.theta, problem, max_kl=cfg.max_kl, cg_iters=cfg.cg_iters,
                                          cg_damping=cfg.cg_damping, ls_backtracks=cfg.ls_backtracks,
                                          ls_ratio=cfg.ls_ratio)
        log = {"phase": "meta", "iteration": len(self.history), "tasks": n_tasks, "episodes_per_task": w,
               "env_steps": self.total_steps - before, "total_env_steps": self.total_steps,
               "pre_J": float(np.nanmean(batch_tr.episode_J)), "post_J": float(np.nanmean(batch_val.episode_J)),
               "mean_J": float(np.nanmean(batch_tr.episode_J)), "kl": info.kl, "step_fraction": info.step_fraction,
               "surrogate_gain": info.surrogate_after - info.surrogate_before, "v_loss": v_loss}
        self.history.append(log)
        return log

    def pretrain(self, layouts: Sequence[NDArray[np.float64]], budget_steps: int,
                 on_iteration: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
        """Meta-iterations on tasks drawn from `layouts` until no whole iteration fits in `budget_steps`."""
        pool = [np.asarray(lay, dtype=np.float64) for lay in layouts]
        if not pool:
            raise ValueError("no meta-training layouts given")
        used, logs = 0, []
        while True:
            n_tasks, w = self.shape_that_fits(int(budget_steps) - used)
            if w < 1:
                break
            idx = self.rng.choice(len(pool), size=n_tasks, replace=len(pool) < n_tasks)
            log = self.meta_iteration([pool[i] for i in idx], w)
            used += log["env_steps"]
            logs.append(log)
            if on_iteration is not None:
                on_iteration(log)
        assert used <= budget_steps
        return logs

    # ------------------------------------------------------------------ adaptation
    def new_session(self) -> dict[str, Any]:
        """An adaptation state: a copy of the meta-parameters and of the value network with its optimiser."""
        value = copy.deepcopy(self.value_net)
        opt = torch.optim.Adam(value.parameters(), lr=self.cfg.value_lr, eps=1e-5)
        opt.load_state_dict(self.value_opt.state_dict())
        return {"theta": {k: v.clone() for k, v in self.theta.items()}, "value_net": value, "value_opt": opt}

    def adapt(self, layout: NDArray[np.float64], budget_steps: int, session: dict[str, Any]) -> list[dict[str, Any]]:
        """Batches of `adapt_batch` episodes on `layout`, one step of eq. 19 after each, within the budget."""
        cfg = self.cfg
        used, logs = 0, []
        meta_value, meta_opt = self.value_net, self.value_opt
        self.value_net, self.value_opt = session["value_net"], session["value_opt"]
        try:
            while (n := int(min(cfg.adapt_batch, (budget_steps - used) // self.params.max_decisions))) >= 1:
                batch = self.rollout([layout] * n, session["theta"], meta=False)
                adv, ret = gae(batch, cfg.gamma, cfg.gae_lambda)
                self._fit_value(batch, ret)
                data = {k: v[0] for k, v in self.task_batch(batch, adv, 1, n).items()}
                session["theta"] = adapt_one(session["theta"], self.logits, data, cfg.adapt_step_size,
                                             cfg.n_inner_steps, True)
                used += batch.env_steps
                logs.append({"phase": "adapt", "env_steps": batch.env_steps, "episodes": n,
                             "mean_J": float(np.nanmean(batch.episode_J))})
        finally:
            self.value_net, self.value_opt = meta_value, meta_opt
        assert used <= budget_steps
        return logs
