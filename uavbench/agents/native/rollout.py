"""Whole-episode rollouts of B copies on one `BatchedSim`, recorded decision by decision.

One call runs every copy from t = 0 to the end of its episode (single UAV). At each simulator
step the controller says which copies decide; their inputs go through `policy` in one batch;
every copy then makes one move. The training reward of each step (the AoI-drop reward of
`uavbench.agents.training_reward`, or eq. 14) is added, discounted within the decision, to the
decision in progress, so a decision that lasts k moves gets R = sum_i gamma^i r_i and its
successor is discounted by gamma^k (a semi-MDP; with one move per decision, the usual MDP).

A copy whose episode has ended is reset and stepped with a dummy move until the slowest copy
ends (its steps count against the budget like any other: the waste is a few steps per copy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from ...core.dynamics import BatchedSim
from ...core.observe import make_observer
from ..training_reward import TrainingReward
from .controllers import Controller

__all__ = ["DecisionBatch", "PolicyFn", "run_episodes"]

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


def run_episodes(sim: BatchedSim, controller: Controller, policy: PolicyFn, *, gamma: float,
                 train_reward: str = "aoi_drop",
                 teacher: Callable[[dict[str, NDArray]], NDArray[np.int64]] | None = None) -> DecisionBatch:
    """One episode of every copy of `sim` (K = 1), recorded as a `DecisionBatch` (see the module doc)."""
    if sim.n_uavs != 1:
        raise ValueError(f"the native trainer drives single-UAV sims; this one has K = {sim.n_uavs}")
    b = sim.n_envs
    max_steps = sim.params.max_decisions
    observer = make_observer(sim, controller.obs_mode)
    reward_fn = TrainingReward(train_reward, sim.params, b)
    sim.reset()
    obs = observer()[:, 0]
    controller.start(obs)
    cap = b * max_steps
    reward = np.zeros(cap)
    moves = np.zeros(cap, dtype=np.int64)
    last = np.zeros(cap, dtype=bool)
    open_id = np.full(b, -1, dtype=np.int64)
    discount = np.ones(b)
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
        controller.observe(obs)
        rows = np.flatnonzero(controller.needs_decision() & ~done)
        if rows.size:
            inputs = controller.inputs(obs, rows)
            choice, logp, value = policy(inputs)
            controller.apply(rows, choice)
            for key, arr in inputs.items():
                chunks.setdefault(key, []).append(arr)
            choices.append(choice)
            logps.append(logp)
            values.append(value)
            envs.append(rows)
            if teacher is not None:
                teach.append(teacher(inputs))
            open_id[rows] = np.arange(n_dec, n_dec + rows.size)
            discount[rows] = 1.0
            n_dec += rows.size
        res = sim.step(controller.moves()[:, None], validate=False)
        steps += b
        info = {"avg_aoi": sim.avg_aoi, "max_aoi": sim.max_aoi, "dt": sim.dt, "t": sim.t}
        r = reward_fn(res.reward[:, 0], info, res.terminated).astype(np.float64)
        alive = np.flatnonzero(~done & (open_id >= 0))
        ids = open_id[alive]
        reward[ids] += discount[alive] * r[alive]
        moves[ids] += 1
        discount[alive] *= gamma
        episode_ret[alive] += r[alive]
        ended = res.terminated & ~done
        if ended.any():
            episode_j[ended] = sim.objective[ended]
            last[open_id[ended & (open_id >= 0)]] = True
            done |= ended
        if sim.needs_reset.any():
            sim.reset(sim.needs_reset.copy())  # the training reward resets its ended copies itself
        obs = observer()[:, 0]

    def cat(parts: list[NDArray], dtype) -> NDArray:
        return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype=dtype)

    return DecisionBatch(
        inputs={key: np.concatenate(parts) for key, parts in chunks.items()},
        choice=cat(choices, np.int64), logp=cat(logps, np.float32), value=cat(values, np.float32),
        reward=reward[:n_dec].copy(), moves=moves[:n_dec].copy(), env=cat(envs, np.int64), last=last[:n_dec].copy(),
        teacher=cat(teach, np.int64) if teacher is not None else None,
        episode_J=episode_j, episode_return=episode_ret, env_steps=steps,
    )
