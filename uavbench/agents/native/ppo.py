"""The native batched trainer: PPO (and imitation of a teacher) on whole-episode rollouts of `BatchedSim`.

CleanRL-style PPO over the decisions of `rollout.run_episodes`: B copies run one episode each
per iteration, GAE(gamma, lambda) over each copy's decisions (semi-MDP: a decision of k moves
discounts its successor by gamma^k), then `epochs` passes of shuffled minibatches with the
clipped surrogate, advantage normalisation per minibatch, a value loss, an entropy bonus,
gradient clipping and an early stop on the approximate KL. Invalid choices (moves that leave
the area, empty cells) are masked in the logits, so they are never taken.

Imitation is DAgger: the student's own rollouts, every decision labelled by a teacher
(`teachers.py`), cross-entropy on the labels (those the student cannot choose ignored) plus the
value loss on the student's returns. Budgets are env steps (B per simulator step), never exceeded:
an iteration runs only as many copies as whole episodes fit in what is left.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from ...core.dynamics import BatchedSim
from ...core.layout import Layout, compile_layout
from ...core.params import SystemParams
from ..training.gae import gae as shared_gae
from ..training.gae import time_major
from ..training.sampling import sample_from_logits
from ..training.training_reward import DEFAULT_TRAIN_REWARD, check_train_reward
from .rollout import DecisionBatch, run_episodes
from .teachers import Teacher

__all__ = ["PPOConfig", "NativeTrainer", "gae"]


@dataclass(frozen=True)
class PPOConfig:
    """Hyperparameters of the native trainer (docs/native.md)."""

    n_envs: int = 32
    """Copies per iteration, one whole episode each."""
    gamma: float = 0.999
    """Discount per move (a decision of k moves discounts its successor by gamma^k)."""
    gae_lambda: float = 0.95
    lr: float = 3e-4
    epochs: int = 4
    minibatch: int = 256
    """Decisions per minibatch."""
    clip: float = 0.2
    ent_coef: float = 0.003
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = 0.03
    """Stop an iteration's epochs once the approximate KL passes 1.5 x this (None: never)."""
    train_reward: str = DEFAULT_TRAIN_REWARD
    """The reward trained on: "aoi_drop" (J-aligned, default) or "paper" (eq. 14)."""
    imitation_fraction: float = 0.0
    """Share of the pre-training budget spent imitating the teacher (DAgger) before PPO."""
    imitation_epochs: int = 4
    imitation_buffer: int = 60_000
    """Decisions kept in the aggregated imitation dataset (the newest)."""

    def __post_init__(self) -> None:
        check_train_reward(self.train_reward, "PPOConfig.train_reward")
        for name in ("n_envs", "epochs", "minibatch", "imitation_epochs", "imitation_buffer"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"PPOConfig.{name} must be an int >= 1, got {value!r}")
        for name in ("gamma", "gae_lambda", "imitation_fraction"):
            value = getattr(self, name)
            if not 0.0 <= float(value) <= 1.0:
                raise ValueError(f"PPOConfig.{name} must be in [0, 1], got {value!r}")
        if not self.lr > 0 or not self.clip > 0:
            raise ValueError(f"PPOConfig.lr and clip must be > 0, got lr={self.lr!r}, clip={self.clip!r}")

    def replace(self, **changes: Any) -> "PPOConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def gae(batch: DecisionBatch, gamma: float, lam: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(advantages, returns) of every decision: `uavbench.agents.training.gae` over each chain's decisions in
    order (a copy's, or a UAV's), a decision of k moves discounting its successor by gamma^k (see module doc)."""
    row, col, t_max, b = time_major(batch.env)
    moves, which = np.unique(batch.moves, return_inverse=True)
    discount = np.array([gamma ** m for m in moves], dtype=np.float64)[which]

    def grid(x: NDArray, fill: Any) -> NDArray:
        out = np.full((t_max, b), fill, dtype=x.dtype)
        out[row, col] = x
        return out

    valid = grid(np.ones(len(batch), dtype=bool), False)
    last = grid(np.asarray(batch.last, dtype=bool), False)
    last[:-1] |= valid[:-1] & ~valid[1:]  # a chain's final decision: nothing follows it
    last[-1:] |= valid[-1:]
    adv, ret = shared_gae(grid(batch.reward.astype(np.float64), 0.0), grid(batch.value.astype(np.float64), 0.0), last,
                          grid(discount, 1.0), lam, valid=valid)
    return adv[row, col], ret[row, col]


def _concat(parts: list[tuple[dict[str, NDArray], NDArray, NDArray]]) -> tuple[dict[str, NDArray], NDArray, NDArray]:
    """Join (inputs, labels, returns) of several batches; choice axes (axis 1) padded as invalid."""
    keys = parts[0][0].keys()
    inputs = {}
    for key in keys:
        arrays = [p[0][key] for p in parts]
        if arrays[0].ndim >= 2 and key in ("cells", "valid"):
            width = max(a.shape[1] for a in arrays)
            arrays = [np.pad(a, [(0, 0), (0, width - a.shape[1])] + [(0, 0)] * (a.ndim - 2)) for a in arrays]
        inputs[key] = np.concatenate(arrays)
    return inputs, np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts])


class NativeTrainer:
    """One network, its optimiser and the loops that train it on layouts of one `SystemParams`."""

    def __init__(self, net: nn.Module, make_controller: Callable[[SystemParams, int], Any], params: SystemParams,
                 config: PPOConfig, *, seed: int = 0,
                 teacher: Teacher | None = None, n_uavs: int = 1) -> None:
        """`make_controller(params, n)`: the controller of n copies (a fleet one when `n_uavs` > 1)."""
        self.net = net
        self.n_uavs = int(n_uavs)
        self.make_controller = make_controller
        self.params = params
        self.cfg = config
        self.teacher = teacher
        self.rng = np.random.default_rng(seed)
        self.torch_gen = torch.Generator().manual_seed(int(seed))
        self.optimizer = torch.optim.Adam(net.parameters(), lr=config.lr, eps=1e-5)
        self.total_steps = 0
        self.history: list[dict[str, Any]] = []
        self._compiled: dict[bytes, Layout] = {}
        self._dagger: list[tuple[dict[str, NDArray], NDArray[np.int64], NDArray[np.float32]]] = []

    # ------------------------------------------------------------------ acting
    def policy(self, sample: bool = True) -> Callable[[dict[str, NDArray]], tuple[NDArray, NDArray, NDArray]]:
        """The rollout policy: sampled (seeded by the trainer's generator) or argmax choices."""
        def act(inputs: dict[str, NDArray]):
            with torch.no_grad():
                logits, value = self.net({k: torch.from_numpy(v) for k, v in inputs.items()})
                logp_all = torch.log_softmax(logits, dim=-1).numpy()
            choice = sample_from_logits(logp_all, self.rng) if sample else logp_all.argmax(-1)
            logp = np.take_along_axis(logp_all, choice[:, None], axis=1)[:, 0]
            return choice.astype(np.int64), logp.astype(np.float32), value.numpy().astype(np.float32)
        return act

    def _layouts(self, layouts: Sequence[NDArray[np.float64]], n: int) -> list[Layout]:
        picks = self.rng.integers(len(layouts), size=n)
        compiled = []
        for i in picks:
            key = np.asarray(layouts[i]).tobytes()
            lay = self._compiled.get(key)
            if lay is None:
                lay = self._compiled[key] = compile_layout(np.asarray(layouts[i], dtype=np.float64), self.params)
            compiled.append(lay)
        return compiled

    def copies_that_fit(self, budget_left: int) -> int:
        """How many whole episodes fit in `budget_left` env steps, at most `n_envs`. A single UAV's episode
        costs at most max_decisions steps; a fleet's about K times that, plus the moves of copies that
        finished first and restarted (a quarter more is allowed; `collect` caps the steps exactly)."""
        per_copy = self.params.max_decisions if self.n_uavs == 1 else int(1.25 * self.params.max_decisions * self.n_uavs)
        return int(min(self.cfg.n_envs, budget_left // per_copy))

    def collect(self, layouts: Sequence[NDArray[np.float64]], n: int, *, label: bool = False,
                sample: bool = True, max_env_steps: int | None = None) -> DecisionBatch:
        """One episode on each of `n` copies of layouts drawn from `layouts` (at most `max_env_steps` steps)."""
        compiled = self._layouts(layouts, n)
        sim = BatchedSim(compiled, self.params, n_uavs=self.n_uavs)
        controller = self.make_controller(self.params, n)
        teacher = self.teacher if label else None
        if teacher is not None:
            teacher.prepare(controller, compiled, self.params)
        batch = run_episodes(sim, controller, self.policy(sample), gamma=self.cfg.gamma,
                             train_reward=self.cfg.train_reward, teacher=teacher.label if teacher else None,
                             max_env_steps=max_env_steps)
        self.total_steps += batch.env_steps
        return batch

    # ------------------------------------------------------------------ learning
    def _tensors(self, batch: DecisionBatch) -> dict[str, torch.Tensor]:
        return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in batch.inputs.items()}

    def _minibatches(self, n: int):
        size = min(self.cfg.minibatch, n)
        perm = torch.randperm(n, generator=self.torch_gen)
        for start in range(0, n, size):
            yield perm[start:start + size]

    def _step(self, loss: torch.Tensor) -> None:
        self.optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.net.parameters(), self.cfg.max_grad_norm)
        self.optimizer.step()

    def ppo_update(self, batch: DecisionBatch) -> dict[str, float]:
        """The PPO epochs on one batch; returns the losses and the approximate KL of the last minibatch."""
        cfg = self.cfg
        adv_np, ret_np = gae(batch, cfg.gamma, cfg.gae_lambda)
        inputs = self._tensors(batch)
        act = torch.from_numpy(batch.choice)
        old_logp = torch.from_numpy(batch.logp)
        adv_all = torch.from_numpy(adv_np.astype(np.float32))
        ret = torch.from_numpy(ret_np.astype(np.float32))
        stats = {"pg_loss": 0.0, "v_loss": 0.0, "entropy": 0.0, "approx_kl": 0.0, "epochs": 0}
        for _ in range(cfg.epochs):
            for idx in self._minibatches(len(batch)):
                logits, value = self.net({k: v[idx] for k, v in inputs.items()})
                logp_all = torch.log_softmax(logits, dim=-1)
                logp = logp_all.gather(1, act[idx, None]).squeeze(1)
                ratio = torch.exp(logp - old_logp[idx])
                adv = adv_all[idx]
                if len(idx) > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg = torch.max(-adv * ratio, -adv * ratio.clamp(1 - cfg.clip, 1 + cfg.clip)).mean()
                v_loss = 0.5 * (value - ret[idx]).pow(2).mean()
                entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
                self._step(pg + cfg.vf_coef * v_loss - cfg.ent_coef * entropy)
                with torch.no_grad():
                    kl = ((ratio - 1) - torch.log(ratio)).mean().item()
                stats.update(pg_loss=pg.item(), v_loss=v_loss.item(), entropy=entropy.item(), approx_kl=kl)
            stats["epochs"] += 1
            if cfg.target_kl is not None and stats["approx_kl"] > 1.5 * cfg.target_kl:
                break
        return stats

    def imitation_update(self, batch: DecisionBatch) -> dict[str, float]:
        """Cross-entropy on the teacher's labels, plus the value loss on the returns (aggregated DAgger).

        The batch joins the dataset of earlier imitation batches (the newest `imitation_buffer`
        decisions are kept), and the epochs run over all of it.
        """
        if batch.teacher is None:
            raise ValueError("imitation needs a batch collected with label=True and a teacher")
        _, ret_np = gae(batch, self.cfg.gamma, self.cfg.gae_lambda)
        self._dagger.append((batch.inputs, batch.teacher, ret_np.astype(np.float32)))
        while len(self._dagger) > 1 and sum(len(lab) for _, lab, _ in self._dagger) > self.cfg.imitation_buffer:
            self._dagger.pop(0)
        inputs_np, label_np, ret_np = _concat(self._dagger)
        inputs = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in inputs_np.items()}
        label = torch.from_numpy(label_np)
        ret = torch.from_numpy(ret_np)
        stats = {"ce_loss": 0.0, "v_loss": 0.0, "agreement": 0.0}
        for _ in range(self.cfg.imitation_epochs):
            for idx in self._minibatches(len(label)):
                logits, value = self.net({k: v[idx] for k, v in inputs.items()})
                ce = nn.functional.cross_entropy(logits, label[idx], ignore_index=-1)
                if not torch.isfinite(ce):  # every label of the minibatch ignored
                    ce = torch.zeros(())
                v_loss = 0.5 * (value - ret[idx]).pow(2).mean()
                self._step(ce + self.cfg.vf_coef * v_loss)
                stats.update(ce_loss=ce.item(), v_loss=v_loss.item())
        labelled = batch.teacher >= 0
        stats["agreement"] = float(np.mean(batch.choice[labelled] == batch.teacher[labelled])) if labelled.any() \
            else float("nan")
        stats["labelled"] = float(labelled.mean()) if len(batch) else float("nan")
        stats["dataset"] = int(len(label))
        return stats

    def train(self, layouts: Sequence[NDArray[np.float64]], budget_steps: int, *, phase: str = "ppo",
              on_iteration: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
        """Iterate (collect, update) until no whole episode fits in `budget_steps`; `phase` "ppo" or "imitation"."""
        if phase not in ("ppo", "imitation"):
            raise ValueError(f"phase must be 'ppo' or 'imitation', got {phase!r}")
        used = 0
        logs = []
        while (n := self.copies_that_fit(budget_steps - used)) >= 1:
            t0 = time.perf_counter()
            batch = self.collect(layouts, n, label=phase == "imitation", max_env_steps=budget_steps - used)
            t1 = time.perf_counter()
            if not len(batch):  # every copy cut short by the step cap: nothing to learn from
                used += batch.env_steps
                break
            stats = self.imitation_update(batch) if phase == "imitation" else self.ppo_update(batch)
            used += batch.env_steps
            log = {"phase": phase, "iteration": len(self.history), "env_steps": batch.env_steps,
                   "total_env_steps": self.total_steps, "copies": n, "decisions": len(batch),
                   "mean_J": float(np.nanmean(batch.episode_J)), "mean_return": float(np.nanmean(batch.episode_return)) if np.isfinite(batch.episode_return).any() else float("nan"),
                   "rollout_s": t1 - t0, "update_s": time.perf_counter() - t1, **stats}
            self.history.append(log)
            logs.append(log)
            if on_iteration is not None:
                on_iteration(log)
        return logs
