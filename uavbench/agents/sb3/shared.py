"""`SharedPPOAgent`: PPO with one policy for all K UAVs of a fleet ("ppo-shared", "tlppo-shared").

The env adaptor and the masked policy are in fleet.py; everything else (budgets, sessions,
checkpoints) is `SB3Agent`'s. docs/baselines.md, "Several UAVs", explains the choices.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from stable_baselines3.common.policies import BasePolicy

from ...core.params import SystemParams
from ...envs.parallel import AoIParallelEnv
from ..base import AgentContext
from .agent import Evaluation, SB3Agent
from .config import SB3Config
from .fleet import DropReadyFlag, FleetSB3VecEnv, with_ready_flag

__all__ = ["SharedPPOAgent"]


class SharedPPOAgent(SB3Agent):
    """PPO with one policy shared by all K UAVs of a fleet, busy UAVs masked (module fleet.py).

    Same arguments as `SB3Agent` (algo must be "ppo"); the hyperparameters default to
    `configs/ppo_shared.toml`. Works for any K, K = 1 included; a fleet's env step is one
    decision of one UAV, so budgets count ready UAVs, not simulator epochs.
    """

    fleet = True
    max_uavs = None

    def _sb3_kwargs(self, cfg: SB3Config, n_uavs: int) -> dict[str, Any]:
        kwargs = dict(cfg.sb3_kwargs)
        if "gamma_per_move" in cfg.own:
            kwargs["gamma"] = float(cfg.own["gamma_per_move"]) ** (1.0 / n_uavs)
        if "gae_lambda_per_move" in cfg.own:
            kwargs["gae_lambda"] = float(cfg.own["gae_lambda_per_move"]) ** (1.0 / n_uavs)
        return kwargs

    def _policy_kwargs(self, cfg: SB3Config) -> dict[str, Any]:
        return {**super()._policy_kwargs(cfg), "features_extractor_class": DropReadyFlag}

    def _make_env(self, layouts: Sequence[ArrayLike], params: SystemParams, n_uavs: int, n_envs: int,
                  train_reward: str | None = None, make_venv: Callable[[int], Any] | None = None):
        if make_venv is not None:
            raise NotImplementedError(f"{self.name} builds fleet envs of a known map: it cannot adapt under the "
                                      "'discover' information model yet (docs/model.md)")
        return FleetSB3VecEnv(layouts, params, n_uavs=n_uavs, n_envs=n_envs, train_reward=train_reward)

    def _obs_shape_of(self, env: Any) -> tuple[int, ...]:
        return (int(env.observation_space.shape[0]) - 1,)  # without the ready flag

    def _standalone_policy(self, obs_shape: Sequence[int], net_arch: Sequence[int], activation: str) -> BasePolicy:
        return super()._standalone_policy((int(obs_shape[0]) + 1,), net_arch, activation)

    def _evaluator(self, layout: NDArray[np.float64], params: SystemParams, n_uavs: int) -> Callable[[], Evaluation]:
        env = AoIParallelEnv(sensor_positions=layout, params=params, n_uavs=n_uavs, trail_length=1)
        agents = list(env.possible_agents)

        def evaluate() -> tuple[float, float]:
            observations, infos = env.reset()
            total = 0.0
            while True:
                obs = np.stack([observations[a] for a in agents])
                ready = np.array([infos[a]["ready"] for a in agents])
                actions = self._predict(with_ready_flag(obs, ready))
                observations, rewards, terms, _, infos = env.step(
                    {a: int(actions[j]) for j, a in enumerate(agents) if ready[j]})
                total += float(sum(rewards.values()))
                if any(terms.values()):
                    return total, float(env.episode_stats()["J"])

        return evaluate

    def act(self, obs: NDArray[np.float32], context: AgentContext | None = None) -> NDArray[np.int64]:
        """Greedy actions (B, K, obs_dim) -> (B, K); busy UAVs (context.ready False) get 0."""
        self._require_policy()
        x = np.asarray(obs, dtype=np.float32)
        flat = x.ndim == 2
        if flat:
            x = x[:, None, :]
        if x.ndim != 3:
            raise ValueError(f"obs must be (B, K, obs_dim), got shape {x.shape}")
        b, k, d = x.shape
        if d != self._obs_dim:
            raise ValueError(f"{self.name} was trained on observations of size {self._obs_dim}, got {d}")
        ready = np.ones((b, k), dtype=bool) if context is None else np.asarray(context.ready, dtype=bool)
        if ready.shape != (b, k):
            raise ValueError(f"context.ready has shape {ready.shape}, expected {(b, k)}")
        out = self._predict(with_ready_flag(x, ready).reshape(b * k, d + 1)).reshape(b, k)
        return out[:, 0] if flat else out
