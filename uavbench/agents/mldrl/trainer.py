"""MLDRL meta-training (Algorithm 1) and adaptation to a new task, under an env-step budget.

One meta-iteration (`MLDRLTrainer.meta_iteration`):
  1. sample I tasks (layouts) from the meta-training pool;
  2. one vector env of I * W copies (task i's layout in copies i*W .. i*W + W - 1); one episode per
     copy with the meta-policy theta (training trajectories D^tr, batched inference);
  3. GAE with the value function, which is then fitted on the batch (Adam);
  4. the inner update (eq. 19) of every task at once (vmapped): theta_i;
  5. one episode per copy with each copy's adapted policy theta_i (validation trajectories D^vd,
     one vmapped forward over the I parameter sets per step); GAE, value fit;
  6. the TRPO meta step (eqs. 20-21, `meta.trpo_meta_step`).

Adaptation (`MLDRLTrainer.adapt`): from the meta-parameters, repeat the inner update rule: batches
of `adapt_batch` episodes of the new task, one (or `adapt_grad_steps`) gradient step(s) of eq. 19
with `adapt_step_size` per batch, the value function fitted on every batch; the learning curve
holds the mean return and J of every batch (the policy before that batch's update). An
`AdaptSession` carries an adaptation across calls (the harness adapts in chunks).

Budgets count env steps, `num_envs` per vector-env step (copies already finished included), and
are never exceeded: when a full meta-iteration (at most 2 I W (ceil(T / (phi + l/v)) + 1) steps) or
a full adaptation batch no longer fits, the episodes of the last one are truncated to fit (GAE
bootstraps the truncated copies with the value function); a truncated last one shorter than a
quarter of an episode is skipped when full ones came before (the first one always runs, so a
budget smaller than one iteration, e.g. the smoke tier's, still trains).
"""

from __future__ import annotations

import copy
import math
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor
from torch.func import vmap

from .config import MLDRLConfig
from .meta import MetaProblem, adapt_one, inner_path, trpo_meta_step
from .policy_kinds import Codec, forward, grouped_policy, init_net, make_codec, obs_mode_of
from .mlp_policy import Params
from .rollout import Rollout, collect, gae, max_episode_steps
from .timing import clock
from .value import ValueFunction

__all__ = ["MLDRLTrainer", "AdaptSession", "IterationLog", "CurvePoint", "TIMER_KEYS", "subsample"]

#: The parts of a meta-iteration whose time is reported.
TIMER_KEYS = ("rollout_sim", "rollout_net", "value", "inner_step", "meta_gradient", "cg_fvp", "line_search")


@dataclass
class IterationLog:
    """What one meta-iteration did."""

    iteration: int
    env_steps: int
    """Env steps of this iteration (training + validation rollouts)."""
    total_env_steps: int
    steps_per_copy: int
    """Rollout length cap (a full episode unless the budget truncated it)."""
    pre_return: float
    """Mean return of the training episodes (meta-policy, before adaptation); NaN if truncated."""
    post_return: float
    """Mean return of the validation episodes (adapted policies)."""
    pre_J: float
    post_J: float
    kl: float
    step_fraction: float
    surrogate_gain: float
    times: dict[str, float] = field(default_factory=dict)


@dataclass
class CurvePoint:
    """One adaptation batch: the policy before its update, over `episodes` episodes."""

    batch: int
    env_steps: int
    """Env steps of adaptation used before this batch."""
    episodes: int
    """Episodes of the batch that ran to their end (the others were truncated by the budget)."""
    mean_return: float
    mean_J: float
    mean_partial_return: float
    """Mean return over the batch's steps, finished or not."""

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _nanmean(x: NDArray[np.float64]) -> float:
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else math.nan


def _params_of(tasks: Sequence[Any]):
    params = tasks[0].params
    for t in tasks[1:]:
        if t.params != params:
            raise ValueError("all tasks of one MLDRL run must share their SystemParams (one family variant)")
    return params


def subsample(batch: dict[str, Tensor], keys: Sequence[str], fraction: float, gen: torch.Generator
              ) -> dict[str, Tensor]:
    """`keys` of a task batch (I, n, ...) at a random `fraction` of its n states (the Fisher-vector
    products' subsample); "weight" is rescaled by n / k so that its sums stay unbiased."""
    n = batch["act"].shape[1] if "act" in batch else next(iter(batch.values())).shape[1]
    k = max(1, int(math.ceil(fraction * n)))
    if k >= n:
        return {key: batch[key] for key in keys}
    device = next(iter(batch.values())).device
    idx = torch.randperm(n, generator=gen)[:k].to(device)
    out = {key: batch[key].index_select(1, idx) for key in keys}
    if "weight" in out:
        out["weight"] = out["weight"] * (n / k)
    return out


class MLDRLTrainer:
    """Holds the meta-parameters, the value function and the learning state of one MLDRL run."""

    def __init__(self, config: MLDRLConfig, obs_dim: int, env_params, *, codec: Codec | None = None) -> None:
        """`obs_dim`: numbers in one observation (N + 2J + 1 for the MLP, 6 C^2 for the CNN's grid)."""
        self.cfg = config
        self.device = torch.device(config.device)
        self.dtype = getattr(torch, config.dtype)
        self.env_params = env_params
        self.obs_dim = int(obs_dim)
        self.codec = codec if codec is not None else make_codec(config.network, obs_dim, env_params)
        self.codec_t = self.codec.tensors(self.device, self.dtype)
        self.obs_mode = obs_mode_of(config.network)
        """The observation mode of the rollouts' envs ("paper" for the MLP, "grid" for the CNN)."""
        self.gen = torch.Generator().manual_seed(config.seed)
        self.rng = np.random.default_rng(config.seed)
        init = dict(hidden=config.hidden, conv_channels=config.conv_channels, gen=self.gen, dtype=self.dtype,
                    device=self.device)
        self.theta: Params = init_net(self.codec, out_dim=4, out_gain=0.01, **init)
        self.value = ValueFunction(obs_dim, config.hidden, self.codec_t, lr=config.value_lr, epochs=config.value_epochs,
                                   minibatch=config.value_minibatch, gen=self.gen, dtype=self.dtype, device=self.device,
                                   initial=init_net(self.codec, out_dim=1, out_gain=1.0, **init))
        self.history: list[IterationLog] = []
        self.total_steps = 0
        """Env steps of meta-training so far."""
        self.adapt_steps_used = 0
        """Env steps of the last `adapt`."""

    # ------------------------------------------------------------------ policies for rollouts
    def _shared_policy(self, theta: Params):
        """One parameter set for every copy: the folded MLP (prepared once per rollout) or the CNN."""
        return self._grouped_policy({k: v.unsqueeze(0) for k, v in theta.items()}, 1)

    def _grouped_policy(self, stacked: Params, n_groups: int):
        """Parameters (G, ...) per group of consecutive copies (task-major): one batched forward per step."""
        return grouped_policy(stacked, self.codec_t, n_groups)

    def _env(self, layouts: Sequence[NDArray[np.float64]]):
        from ...envs import AoIVectorEnv

        return AoIVectorEnv(len(layouts), layouts=list(layouts), params=self.env_params, obs_mode=self.obs_mode,
                            autoreset_mode="same_step")

    def _collect(self, env, policy, max_steps: int) -> Rollout:
        return collect(env, self.codec, policy, max_steps=max_steps, gen=self.gen, device=self.device, dtype=self.dtype,
                       train_reward=self.cfg.train_reward, params=self.env_params)

    # ------------------------------------------------------------------ advantages, task batches
    def _advantages(self, ro: Rollout) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        t, b = ro.act.shape
        values = self.value(ro.obs.reshape(t * b, -1)).reshape(t, b)
        last = self.value(ro.last_obs)
        return gae(ro.rew, values, last, ro.length, ro.terminated, self.cfg.gamma, self.cfg.gae_lambda)

    def _fit_value(self, ro: Rollout, returns: NDArray[np.float32]) -> None:
        v = ro.valid
        if self.cfg.value_epochs > 0 and v.any():
            self.value.fit(ro.obs[v], returns[v])

    def _task_batch(self, ro: Rollout, adv: NDArray[np.float32], n_tasks: int) -> dict[str, Tensor]:
        """(T, B) arrays -> tensors with a task axis (I, W*T); weight = mask / (W m_i) (eq. 18)."""
        t, b = ro.act.shape
        w = b // n_tasks

        def tasks(x: NDArray) -> NDArray:
            x = np.ascontiguousarray(np.swapaxes(x, 0, 1))      # (B, T, ...)
            return x.reshape(n_tasks, w * t, *x.shape[2:])

        mask = tasks(ro.valid).astype(np.float64)
        adv_t = tasks(adv).astype(np.float64)
        if self.cfg.normalize_advantages:
            cnt = np.maximum(mask.sum(1, keepdims=True), 1.0)
            mean = (adv_t * mask).sum(1, keepdims=True) / cnt
            std = np.sqrt((((adv_t - mean) * mask) ** 2).sum(1, keepdims=True) / cnt)
            adv_t = (adv_t - mean) / (std + 1e-8) * mask
        m_bar = ro.length.reshape(n_tasks, w).max(1).astype(np.float64)
        weight = mask / (w * np.maximum(m_bar, 1.0))[:, None]
        dev, dt = self.device, self.dtype
        return {
            "obs": torch.from_numpy(tasks(ro.obs)).to(dev, dt),
            "act": torch.from_numpy(tasks(ro.act)).to(dev),
            "adv": torch.from_numpy(adv_t).to(dev, dt),
            "weight": torch.from_numpy(weight).to(dev, dt),
            "mask": torch.from_numpy(mask).to(dev, dt),
        }

    def _subsample(self, batch: dict[str, Tensor], keys: Sequence[str]) -> dict[str, Tensor]:
        return subsample(batch, keys, self.cfg.fvp_subsample, self.gen)

    # ------------------------------------------------------------------ meta-training
    def meta_iteration(self, layouts: Sequence[NDArray[np.float64]], max_steps: int) -> IterationLog:
        """One iteration of Algorithm 1 on the I task layouts `layouts`, rollouts capped at `max_steps`."""
        cfg = self.cfg
        n_tasks, w = len(layouts), cfg.W
        times: dict[str, float] = defaultdict(float)
        env = self._env([lay for lay in layouts for _ in range(w)])

        # Lines 3-7: training trajectories with theta, inner update.
        ro_tr = self._collect(env, self._shared_policy(self.theta), max_steps)
        times["rollout_sim"] += ro_tr.sim_time
        times["rollout_net"] += ro_tr.net_time
        t0 = clock()
        adv_tr, ret_tr = self._advantages(ro_tr)
        self._fit_value(ro_tr, ret_tr)
        tr = self._task_batch(ro_tr, adv_tr, n_tasks)
        t1 = clock()
        times["value"] += t1 - t0
        path = inner_path(self.theta, self.codec_t, tr, cfg.inner_lr, cfg.n_inner_steps)
        adapted = path[-1]
        times["inner_step"] += clock() - t1

        # Lines 8-11: validation trajectories with the adapted theta_i.
        ro_val = self._collect(env, self._grouped_policy(adapted, n_tasks), max_steps)
        times["rollout_sim"] += ro_val.sim_time
        times["rollout_net"] += ro_val.net_time
        t0 = clock()
        adv_val, ret_val = self._advantages(ro_val)
        self._fit_value(ro_val, ret_val)
        val = self._task_batch(ro_val, adv_val, n_tasks)
        t1 = clock()
        times["value"] += t1 - t0
        with torch.no_grad():
            logits_old = vmap(lambda th, d: forward(th, self.codec_t, d["obs"]))(adapted, val)
        val["logits_old"] = logits_old
        val["logp_old"] = torch.log_softmax(logits_old, -1).gather(-1, val["act"].unsqueeze(-1)).squeeze(-1)
        val["kl_weight"] = val["mask"] / val["mask"].sum(1, keepdim=True).clamp_min(1.0)
        val_sub = self._subsample(val, ("obs", "logits_old", "mask"))
        val_sub["kl_weight"] = val_sub["mask"] / val_sub["mask"].sum(1, keepdim=True).clamp_min(1.0)
        tr_sub = self._subsample(tr, ("obs", "act", "adv", "weight"))
        times["inner_step"] += clock() - t1

        # Line 12: the TRPO meta step.
        problem = MetaProblem(self.codec_t, tr, val, tr_sub, val_sub, cfg.inner_lr, cfg.n_inner_steps,
                              cfg.first_order, cfg.task_chunk)
        problem.seed_path(self.theta, path)
        self.theta, info = trpo_meta_step(self.theta, problem, max_kl=cfg.max_kl, cg_iters=cfg.cg_iters,
                                          cg_damping=cfg.cg_damping, ls_backtracks=cfg.ls_backtracks,
                                          ls_ratio=cfg.ls_ratio)
        for k, v in info.times.items():
            times[k] += v
        steps = ro_tr.env_steps + ro_val.env_steps
        self.total_steps += steps
        log = IterationLog(
            iteration=len(self.history), env_steps=steps, total_env_steps=self.total_steps, steps_per_copy=max_steps,
            pre_return=_nanmean(ro_tr.ep_return), post_return=_nanmean(ro_val.ep_return),
            pre_J=_nanmean(ro_tr.ep_J), post_J=_nanmean(ro_val.ep_J), kl=info.kl, step_fraction=info.step_fraction,
            surrogate_gain=info.surrogate_after - info.surrogate_before, times={k: times[k] for k in TIMER_KEYS},
        )
        self.history.append(log)
        return log

    def pretrain(self, layouts: Sequence[NDArray[np.float64]], budget_steps: int, *,
                 callback=None) -> list[IterationLog]:
        """Meta-train on the pool `layouts` until `budget_steps` env steps (or M iterations) are spent."""
        cfg = self.cfg
        budget = int(budget_steps)
        if budget < 0:
            raise ValueError(f"budget_steps must be >= 0, got {budget_steps!r}")
        pool = [np.asarray(lay, dtype=np.float64) for lay in layouts]
        if not pool:
            raise ValueError("no meta-training layouts given")
        full = max_episode_steps(self.env_params)
        used, logs = 0, []
        while cfg.M is None or len(logs) < cfg.M:
            cap = min(full, (budget - used) // (2 * cfg.I * cfg.W))
            if cap < 1 or (logs and cap < full // 4):
                break  # nothing fits, or only a stub of an iteration after full ones
            idx = self.rng.choice(len(pool), size=cfg.I, replace=len(pool) < cfg.I)
            log = self.meta_iteration([pool[i] for i in idx], cap)
            used += log.env_steps
            logs.append(log)
            if callback is not None:
                callback(log)
        assert used <= budget
        return logs

    # ------------------------------------------------------------------ adaptation
    def new_session(self) -> "AdaptSession":
        """An adaptation starting from the meta-parameters and the pre-trained value function."""
        return AdaptSession(theta={k: v.detach().clone() for k, v in self.theta.items()},
                            value={k: v.clone() for k, v in self.value.state().items()},
                            value_opt=copy.deepcopy(self.value.opt.state_dict()))

    def adapt(self, env, budget_steps: int,
              session: "AdaptSession | None" = None) -> tuple["AdaptSession", list[CurvePoint]]:
        """Adapt on the copies of the vector env `env` within `budget_steps` env steps.

        Continues `session` (default: a new one from the meta-parameters), so that an adaptation
        can run in several calls (the harness adapts in chunks and evaluates between them). Every
        batch is one episode in each of the env's copies (fewer steps where the budget truncates
        it), then `adapt_grad_steps` steps of eq. 19. Returns the session (its `theta` is the
        adapted policy) and this call's curve points. The meta-parameters and the pre-trained value
        function are not changed.
        """
        cfg = self.cfg
        budget = int(budget_steps)
        if budget < 0:
            raise ValueError(f"budget_steps must be >= 0, got {budget_steps!r}")
        session = self.new_session() if session is None else session
        pretrained = ({k: v.clone() for k, v in self.value.state().items()}, copy.deepcopy(self.value.opt.state_dict()))
        self.value.load_state(session.value)
        self.value.opt.load_state_dict(session.value_opt)
        theta = session.theta
        b = env.num_envs
        full = max_episode_steps(getattr(env, "unwrapped", env).params)
        used, points = 0, []
        try:
            while True:
                cap = min(full, (budget - used) // b)
                if cap < 1 or (points and cap < full // 4):
                    break  # nothing fits, or only a stub of a batch after full ones
                ro = self._collect(env, self._shared_policy(theta), cap)
                points.append(CurvePoint(len(session.curve) + len(points), session.env_steps + used,
                                         int(np.isfinite(ro.ep_return).sum()), _nanmean(ro.ep_return),
                                         _nanmean(ro.ep_J), float(ro.partial_return.mean())))
                used += ro.env_steps
                adv, ret = self._advantages(ro)
                self._fit_value(ro, ret)
                batch = {k: v[0] for k, v in self._task_batch(ro, adv, 1).items()}
                with torch.no_grad():
                    theta = adapt_one(theta, self.codec_t, batch, cfg.adapt_step_size, cfg.adapt_grad_steps, True)
        finally:
            session.value = {k: v.clone() for k, v in self.value.state().items()}
            session.value_opt = copy.deepcopy(self.value.opt.state_dict())
            self.value.load_state(pretrained[0])
            self.value.opt.load_state_dict(pretrained[1])
        assert used <= budget
        session.theta = theta
        session.env_steps += used
        session.curve.extend(points)
        self.adapt_steps_used = used
        return session, points


@dataclass
class AdaptSession:
    """The state of one adaptation (one new task), carried across `MLDRLTrainer.adapt` calls."""

    theta: Params
    """The adapted policy parameters so far."""
    value: dict[str, Tensor]
    """The value function's parameters (refitted on every adaptation batch)."""
    value_opt: dict[str, Any]
    """Its Adam state."""
    env_steps: int = 0
    """Env steps of adaptation so far."""
    curve: list[CurvePoint] = field(default_factory=list)
    """Every batch so far."""
    key: Any = None
    """What identifies the task (set by the agent)."""
    env: Any = None
    """The vector env the batches run in (set by the agent)."""
