"""Whole-episode rollouts of B copies on one `BatchedSim`, recorded decision by decision.

One call runs every copy from t = 0 to the end of its episode. At each simulator step the
controller says which copies decide (with K UAVs: UAV by UAV, k = 0 .. K-1, only ready UAVs,
each seeing the choices made before it); their inputs go through `policy` in one batch per UAV;
every ready UAV then makes one move. A fleet's decisions form one chain per (copy, UAV): `env`
of a decision is copy * K + k, and every decision in progress earns the fleet's reward. The training reward of each step (the AoI-drop reward of
`uavbench.agents.training.training_reward`, or eq. 14) is added, discounted within the decision, to the
decision in progress, so a decision that lasts k moves gets R = sum_i gamma^i r_i and its
successor is discounted by gamma^k (a semi-MDP; with one move per decision, the usual MDP).

A copy whose episode has ended is reset and stepped with a dummy move until the slowest copy
ends (its steps count against the budget like any other: the waste is a few steps per copy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ...core.dynamics import BatchedSim
from ...core.observe import make_observer
from ..training.training_reward import DEFAULT_TRAIN_REWARD, TrainingReward
from .controllers import Controller

__all__ = ["DecisionBatch", "PolicyFn", "run_episodes", "SingleUAV"]

#: policy(inputs) -> (choice (n,), log-probability (n,), value (n,)) for a batch of decisions.
PolicyFn = Callable[[dict[str, NDArray]], tuple[NDArray[np.int64], NDArray[np.float32], NDArray[np.float32]]]


@dataclass
class DecisionBatch:
    """Every decision of one rollout, in the order taken; `env` and `last` tie them to their copy."""

    inputs: dict[str, NDArray]
    """The policy's inputs, one row per decision."""
    choice: NDArray[np.int64]
    logp: NDArray[np.float32]
    value: NDArray[np.float32]
    reward: NDArray[np.float64]
    """Discounted sum of the training rewards of the decision's moves."""
    moves: NDArray[np.int64]
    """Moves the decision lasted (k: its successor is discounted by gamma^k)."""
    env: NDArray[np.int64]
    """The decision's chain: its copy (K = 1), or copy * K + UAV."""
    last: NDArray[np.bool_]
    """True for the last decision of a copy's episode (terminal: nothing follows)."""
    teacher: NDArray[np.int64] | None
    episode_J: NDArray[np.float64]
    """(B,) the objective J of every copy's episode."""
    episode_return: NDArray[np.float64]
    """(B,) undiscounted sum of the training rewards of every copy's episode."""
    env_steps: int

    def __len__(self) -> int:
        return len(self.choice)


class SingleUAV:
    """A single-UAV controller (observations (B, ...), moves (B,)) behind the fleet interface of
    `run_episodes` (observations (B, K, ...), UAV index k, moves (B, K)), for K = 1."""

    def __init__(self, controller: Controller) -> None:
        self.inner = controller
        self.obs_mode = controller.obs_mode

    def start(self, obs: NDArray[np.float32]) -> None:
        self.inner.start(obs[:, 0])

    def observe(self, obs: NDArray[np.float32]) -> None:
        self.inner.observe(obs[:, 0])

    def needs_decision(self, k: int) -> NDArray[np.bool_]:
        return self.inner.needs_decision()

    def inputs(self, obs: NDArray[np.float32], rows: NDArray[np.int64], k: int) -> dict[str, NDArray]:
        return self.inner.inputs(obs[:, 0], rows)

    def apply(self, rows: NDArray[np.int64], choice: NDArray[np.int64], k: int) -> None:
        self.inner.apply(rows, choice)

    def moves(self) -> NDArray[np.int64]:
        return self.inner.moves()[:, None]


def run_episodes(sim: BatchedSim, controller: Any, policy: PolicyFn, *, gamma: float,
                 train_reward: str = DEFAULT_TRAIN_REWARD,
                 teacher: Callable[[dict[str, NDArray]], NDArray[np.int64]] | None = None,
                 max_env_steps: int | None = None) -> DecisionBatch:
    """One episode of every copy of `sim`, recorded as a `DecisionBatch` (see the module doc).

    `controller`: a single-UAV `Controller` (K = 1) or a fleet controller (`fleet.FleetCellController`:
    `needs_decision(k)`, `inputs(obs, rows, k)`, `apply(rows, choice, k)`, moves (B, K)).
    `max_env_steps`: a hard cap; a step that would pass it is not taken, and the decisions of the
    copies that had not finished are dropped (a fleet's episode length varies, so a budget can be
    met exactly only this way; callers size their batches so that it rarely happens).
    """
    k_uavs = sim.n_uavs
    fleet = controller if getattr(controller, "fleet", False) else SingleUAV(controller)
    if k_uavs != 1 and not getattr(controller, "fleet", False):
        raise ValueError(f"a single-UAV controller cannot drive K = {k_uavs} UAVs: use a fleet controller")
    b = sim.n_envs
    max_steps = sim.params.max_decisions * k_uavs
    observer = make_observer(sim, controller.obs_mode)
    reward_fn = TrainingReward(train_reward, sim.params, b)
    sim.reset()
    obs = observer()
    fleet.start(obs)
    cap = b * max_steps
    reward = np.zeros(cap)
    moves = np.zeros(cap, dtype=np.int64)
    last = np.zeros(cap, dtype=bool)
    open_id = np.full((b, k_uavs), -1, dtype=np.int64)
    discount = np.ones((b, k_uavs))
    done = np.zeros(b, dtype=bool)
    episode_j = np.full(b, np.nan)
    episode_ret = np.zeros(b)
    chunks: dict[str, list[NDArray]] = {}
    choices, logps, values, envs, teach = [], [], [], [], []
    n_dec = 0
    steps = 0
    for _ in range(max_steps):
        if done.all():
            break
        fleet.observe(obs)
        for k in range(k_uavs):
            rows = np.flatnonzero(fleet.needs_decision(k) & sim.ready[:, k] & ~done)
            if not rows.size:
                continue
            inputs = fleet.inputs(obs, rows, k)
            choice, logp, value = policy(inputs)
            fleet.apply(rows, choice, k)
            for key, arr in inputs.items():
                chunks.setdefault(key, []).append(arr)
            choices.append(choice)
            logps.append(logp)
            values.append(value)
            envs.append(rows * k_uavs + k)
            if teacher is not None:
                teach.append(teacher(inputs))
            open_id[rows, k] = np.arange(n_dec, n_dec + rows.size)
            discount[rows, k] = 1.0
            n_dec += rows.size
        cost = int(np.count_nonzero(sim.ready))  # env steps: the UAVs that decide (docs/protocol.md)
        if max_env_steps is not None and steps + cost > max_env_steps:
            break
        steps += cost
        res = sim.step(fleet.moves(), validate=False)
        info = {"avg_aoi": sim.avg_aoi, "max_aoi": sim.max_aoi, "dt": sim.dt, "t": sim.t}
        team = res.reward[:, 0] if k_uavs == 1 else res.reward.sum(axis=1)
        r = reward_fn(team, info, res.terminated).astype(np.float64)
        alive = ~done[:, None] & (open_id >= 0)
        ids = open_id[alive]
        copy_of = np.nonzero(alive)[0]
        reward[ids] += discount[alive] * r[copy_of]
        moves[ids] += 1
        discount[alive] *= gamma
        deciding = alive.any(axis=1)
        episode_ret[deciding] += r[deciding]
        ended = res.terminated & ~done
        if ended.any():
            episode_j[ended] = sim.objective[ended]
            closing = open_id[ended]
            last[closing[closing >= 0]] = True
            done |= ended
        if sim.needs_reset.any():
            sim.reset(sim.needs_reset.copy())  # the training reward resets its ended copies itself
        obs = observer()

    def cat(parts: list[NDArray], dtype) -> NDArray:
        return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype=dtype)

    batch = DecisionBatch(
        inputs={key: np.concatenate(parts) for key, parts in chunks.items()},
        choice=cat(choices, np.int64), logp=cat(logps, np.float32), value=cat(values, np.float32),
        reward=reward[:n_dec].copy(), moves=moves[:n_dec].copy(), env=cat(envs, np.int64), last=last[:n_dec].copy(),
        teacher=cat(teach, np.int64) if teacher is not None else None,
        episode_J=episode_j, episode_return=episode_ret, env_steps=steps,
    )
    return batch if done.all() else _finished_only(batch, done, k_uavs)


def _finished_only(batch: DecisionBatch, done: NDArray[np.bool_], k_uavs: int) -> DecisionBatch:
    """The decisions of the copies that finished their episode (a rollout cut short by its step cap)."""
    keep = done[batch.env // k_uavs]
    return DecisionBatch(
        inputs={key: arr[keep] for key, arr in batch.inputs.items()}, choice=batch.choice[keep],
        logp=batch.logp[keep], value=batch.value[keep], reward=batch.reward[keep], moves=batch.moves[keep],
        env=batch.env[keep], last=batch.last[keep], teacher=None if batch.teacher is None else batch.teacher[keep],
        episode_J=batch.episode_J, episode_return=np.where(done, batch.episode_return, np.nan),
        env_steps=batch.env_steps)
