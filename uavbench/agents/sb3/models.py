"""Building the SB3 models and policies of the baselines: the algorithm classes, the policy keyword
arguments of an architecture (the net_arch MLP, behind the conv stack for network "cnn"), a fresh model
fitted to a budget, and a standalone policy of a trained architecture (for loading)."""

from __future__ import annotations

import warnings
from typing import Any, Sequence

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C, DQN, PPO
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.vec_env import VecNormalize
from stable_baselines3.dqn.policies import DQNPolicy

from ...core.grid import N_MOVES
from .budget import StepsExploration, fit_rollout
from .cnn_extractor import GridCNN
from .config import SB3Config
from .fleet import DropReadyFlag, ReadyMaskedPolicy

__all__ = ["ALGO_CLASSES", "ACTIVATIONS", "arch_kwargs", "make_model", "standalone_policy"]

ALGO_CLASSES = {"ppo": PPO, "a2c": A2C, "dqn": DQN}
ACTIVATIONS = {"tanh": th.nn.Tanh, "relu": th.nn.ReLU}


def arch_kwargs(network: str, net_arch: Sequence[int], activation: str) -> dict[str, Any]:
    """SB3 policy_kwargs of the architecture: the net_arch MLP, behind the conv stack for network "cnn"."""
    kwargs: dict[str, Any] = {"net_arch": list(net_arch), "activation_fn": ACTIVATIONS[activation]}
    if network == "cnn":
        kwargs["features_extractor_class"] = GridCNN
    return kwargs


def make_model(algo: str, policy: Any, env: Any, cfg: SB3Config, sb3_kwargs: dict[str, Any], budget: int, *,
               n_steps: int, seed: int, device: th.device, verbose: int, policy_kwargs: dict[str, Any]):
    """A fresh SB3 `algo` model of `policy` on `env`, its rollout fitted to `budget` and DQN's epsilon in env steps.

    `sb3_kwargs`: the configuration's SB3 keyword arguments (not changed); `n_steps`: the configured rollout
    length of PPO and A2C.
    """
    kwargs = dict(sb3_kwargs)
    if algo in ("ppo", "a2c"):
        kwargs["n_steps"] = max(1, fit_rollout(budget, env.max_decisions_per_step, n_steps))
        if algo == "ppo":
            kwargs["batch_size"] = min(int(kwargs.get("batch_size", 64)), env.num_envs * kwargs["n_steps"])
    else:
        kwargs["buffer_size"] = max(1, min(int(kwargs.get("buffer_size", 1_000_000)), budget))
    with warnings.catch_warnings():
        # PPO warns when the rollout is not a multiple of the minibatch: the last one is smaller.
        warnings.filterwarnings("ignore", message=".*mini-batch size.*")
        warnings.filterwarnings("ignore", message=".*not a multiple of.*")
        model_env = VecNormalize(env, norm_obs=False, norm_reward=True, gamma=float(kwargs.get("gamma", 0.99))) \
            if cfg.own["normalize_reward"] else env
        model = ALGO_CLASSES[algo](policy, model_env, seed=seed, device=device, verbose=verbose,
                                   policy_kwargs=policy_kwargs, **kwargs)
    if algo == "dqn":
        steps = cfg.own.get("exploration_steps")
        if steps is None:
            steps = float(kwargs.get("exploration_fraction", 0.1)) * budget
        model.exploration_schedule = StepsExploration(model, kwargs.get("exploration_initial_eps", 1.0),
                                                      kwargs.get("exploration_final_eps", 0.05), int(steps))
    return model


def standalone_policy(algo: str, fleet: bool, obs_shape: Sequence[int], kwargs: dict[str, Any],
                      device: th.device) -> BasePolicy:
    """A policy of the architecture `kwargs` (`arch_kwargs`) without a model or an env (for loading)."""
    obs_space = spaces.Box(-np.inf, np.inf, shape=tuple(int(s) for s in obs_shape), dtype=np.float32)
    lr = lambda _: 0.0  # noqa: E731 - never trained through this policy's optimiser
    if algo == "dqn":
        policy = DQNPolicy(obs_space, spaces.Discrete(N_MOVES), lr, **kwargs)
    elif fleet:
        policy = ReadyMaskedPolicy(obs_space, spaces.Discrete(N_MOVES), lr, features_extractor_class=DropReadyFlag,
                                   **kwargs)
    else:
        policy = ActorCriticPolicy(obs_space, spaces.Discrete(N_MOVES), lr, **kwargs)
    return policy.to(device)
