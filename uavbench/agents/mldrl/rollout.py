"""Batched rollouts: one full episode in every copy of one `AoIVectorEnv`, one policy forward per step.

All I x W trajectories of a meta-iteration run in ONE vector env (copy c belongs to task c // W)
and every step makes one batched forward over all copies (with one parameter set per task when
the tasks' policies differ: batched matmuls, `network.grouped_mlp`). Copies end at different
steps: a copy that terminated is masked out (the env resets it and keeps stepping it, its data
is ignored) until the last copy ends, so every copy contributes exactly one episode. Every step
of the vector env counts `num_envs` env steps (the tier convention), masked copies included;
`max_steps` truncates the rollout early so that a budget is never exceeded (truncated copies are
bootstrapped by the value function in GAE).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from ..training.gae import gae as shared_gae
from ..training.training_reward import TrainingReward
from .mlp_policy import ObsCodec
from .timing import clock

__all__ = ["Rollout", "collect", "max_episode_steps", "gae"]


def max_episode_steps(params) -> int:
    """Upper bound on the decisions of one episode: every move lasts at least phi + l/v."""
    return params.max_decisions


@dataclass
class Rollout:
    """Trajectories of B copies, time-major (T, B, ...); entries with valid == False are padding."""

    obs: NDArray[np.float32]
    """(T, B, code_dim) observation codes (see ObsCodec)."""
    act: NDArray[np.int64]
    logp: NDArray[np.float32]
    """(T, B) log pi(a|s) of the action taken, under the behaviour policy."""
    rew: NDArray[np.float32]
    valid: NDArray[np.bool_]
    length: NDArray[np.int64]
    """(B,) steps of each copy's episode in the rollout."""
    terminated: NDArray[np.bool_]
    """(B,) whether the copy's episode ended (else it was truncated by `max_steps`)."""
    last_obs: NDArray[np.float32]
    """(B, code_dim) the observation code after the last step, for bootstrapping truncated copies."""
    ep_return: NDArray[np.float64]
    """(B,) undiscounted return of each copy's episode (NaN where truncated)."""
    ep_J: NDArray[np.float64]
    """(B,) the paper objective J of each copy's episode (NaN where truncated)."""
    env_steps: int
    """Env steps consumed: num_envs per vector-env step."""
    sim_time: float
    """Seconds in env.step (simulator + observation)."""
    net_time: float
    """Seconds in encoding, the policy forward and sampling."""

    @property
    def partial_return(self) -> NDArray[np.float64]:
        return (self.rew * self.valid).sum(0).astype(np.float64)


def collect(env, codec: ObsCodec, policy: Callable[[Tensor], Tensor], *, max_steps: int,
            gen: torch.Generator, device: torch.device, dtype: torch.dtype, greedy: bool = False,
            train_reward: str | None = None, params=None) -> Rollout:
    """Run every copy of `env` (an AoIVectorEnv, autoreset "same_step") for one episode.

    `policy(codes (B, code_dim)) -> logits (B, 4)` is called once per step under no_grad.
    `rew` holds the `train_reward` (`uavbench.agents.training.training_reward`); `ep_return` is always
    the env's eq. 14 return and `ep_J` its J. `params`: the env's SystemParams (default: its own).
    Stops when every copy has terminated or after `max_steps` steps.
    """
    b = env.num_envs
    codes = np.zeros((max_steps, b, codec.code_dim), dtype=np.float32)
    act = np.zeros((max_steps, b), dtype=np.int64)
    logp = np.zeros((max_steps, b), dtype=np.float32)
    rew = np.zeros((max_steps, b), dtype=np.float32)
    valid = np.zeros((max_steps, b), dtype=bool)
    active = np.ones(b, dtype=bool)
    length = np.zeros(b, dtype=np.int64)
    ep_return = np.full(b, np.nan)
    ep_j = np.full(b, np.nan)
    ret = np.zeros(b)
    shaper = TrainingReward(train_reward, params if params is not None else env.unwrapped.params, b)
    sim_time = net_time = 0.0
    t0 = clock()
    obs, _ = env.reset()
    sim_time += clock() - t0
    steps = 0
    x = codec.encode(obs)
    for t in range(max_steps):
        t0 = clock()
        codes[t] = x
        with torch.no_grad():
            logits = policy(torch.from_numpy(x).to(device=device, dtype=dtype))
            logl = torch.log_softmax(logits.float(), dim=-1)
            if greedy:
                a = logl.argmax(-1)
            else:
                u = torch.rand(logl.shape, generator=gen, device=gen.device).to(device)
                a = (logl - torch.log(-torch.log(u.clamp_min(1e-12)))).argmax(-1)  # Gumbel-max sampling
            lp = logl.gather(-1, a.unsqueeze(-1)).squeeze(-1)
        a_np = a.cpu().numpy()
        act[t] = a_np
        logp[t] = lp.cpu().numpy()
        t1 = clock()
        obs, r, term, _, info = env.step(a_np)
        t2 = clock()
        steps += 1
        valid[t] = active
        rew[t] = np.where(active, shaper(r, info, term), 0.0)
        ret += np.where(active, r, 0.0)
        length += active
        ended = term & active
        if ended.any():
            ep_return[ended] = ret[ended]
            ep_j[ended] = info["episode"]["J"][ended]
            active &= ~term
        # with same_step autoreset `obs` of an ended copy is its reset observation: never used.
        x = codec.encode(obs, check=False)
        net_time += (t1 - t0) + (clock() - t2)
        sim_time += t2 - t1
        if not active.any():
            break
    n = steps
    return Rollout(codes[:n], act[:n], logp[:n], rew[:n], valid[:n], length, ~active, x, ep_return, ep_j,
                   steps * b, sim_time, net_time)


def gae(rew: NDArray[np.float32], values: NDArray[np.float32], last_values: NDArray[np.float32],
        length: NDArray[np.int64], terminated: NDArray[np.bool_], gamma: float, lam: float
        ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Generalised advantage estimates (T, B) and returns (advantage + value), zero past each copy's end.

    `uavbench.agents.training.gae` over the rollout's copies, one episode each: a copy's step
    `length - 1` is its last, the next value 0 if it terminated, else its bootstrap value
    `last_values` (truncated by the budget).
    """
    t_max = rew.shape[0]
    steps = np.arange(t_max)[:, None]
    return shared_gae(rew, values, steps == length[None, :] - 1, gamma, lam, valid=steps < length[None, :],
                      bootstrap=np.where(terminated, 0.0, last_values))
