"""Parameter-shared PPO over a fleet: one SB3 vector-env slot per (copy, UAV), busy UAVs masked.

The fleet is event-driven (semi-Markov): at each simulator epoch only the *ready* UAVs decide;
a busy UAV's action is ignored by the simulator (`uavbench.parallel_env`). SB3 needs a
synchronous `VecEnv`, so every UAV of every copy is a slot stepped at every epoch, and a busy
slot's transition is turned into a *no-op* for learning:

* the observation carries one extra last feature, the ready flag (1 = this UAV decides now);
* `ReadyMaskedPolicy` strips that flag before the network and, for a busy slot, replaces the
  action logits by a one-hot on action 0: the sampled action is 0, its log-probability is
  exactly 0, its entropy is 0, and no gradient flows into the policy from it (PPO's ratio is 1);
* the value network still sees every epoch, so the GAE chain runs through the busy epochs:
  the reward of a move, paid at the epoch it ends, reaches the decision that started it;
* the discount is per simulator epoch; a UAV's own move spans about K epochs, so the config's
  per-move `gamma_per_move` and `gae_lambda_per_move` enter SB3 as their K-th roots.

SuperSuit's `pettingzoo_env_to_vec_env_v1` + `concat_vec_envs_v1` would instead train on the
busy UAVs' ignored actions as if they mattered (and breaks on this env, see docs/baselines.md).

`FleetSB3VecEnv` holds one `uavbench.parallel_env` per copy and cycles every copy through a
pool of layouts on its own episode ends (no truncation needed: copies are independent).
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv

from ...core.grid import N_MOVES
from ...core.params import SystemParams
from ...envs.parallel import AoIParallelEnv
from ...core.rewards import REWARDS
from ..training.training_reward import TrainingReward, check_train_reward
from .vec_env import LayoutPool

__all__ = ["FleetSB3VecEnv", "DropReadyFlag", "ReadyMaskedPolicy", "with_ready_flag"]

_BUSY_LOGIT = -1.0e8  # exp(-1e8) is exactly 0 in float32: a one-hot distribution on action 0


def with_ready_flag(obs: NDArray[np.float32], ready: NDArray[np.bool_]) -> NDArray[np.float32]:
    """Append the ready flag as a last feature: (..., D) and (...) -> (..., D + 1) float32."""
    flag = np.asarray(ready, dtype=np.float32)[..., None]
    return np.concatenate([np.asarray(obs, dtype=np.float32), flag], axis=-1)


class DropReadyFlag(BaseFeaturesExtractor):
    """Features = the observation without its last entry (the ready flag)."""

    def __init__(self, observation_space: spaces.Box) -> None:
        super().__init__(observation_space, int(observation_space.shape[0]) - 1)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return observations[:, :-1]


class ReadyMaskedPolicy(ActorCriticPolicy):
    """An `ActorCriticPolicy` whose busy slots (last feature 0) always take action 0, exactly.

    Use with `features_extractor_class=DropReadyFlag` (the default set by the agent).
    """

    def _masked(self, latent_pi: th.Tensor, obs: th.Tensor) -> Distribution:
        logits = self.action_net(latent_pi)
        ready = obs[:, -1:] > 0.5
        busy = th.full_like(logits, _BUSY_LOGIT)
        busy[:, 0] = 0.0
        return self.action_dist.proba_distribution(action_logits=th.where(ready, logits, busy))

    def _latents(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        features = self.extract_features(obs)
        if self.share_features_extractor:
            return self.mlp_extractor(features)
        pi_features, vf_features = features
        return self.mlp_extractor.forward_actor(pi_features), self.mlp_extractor.forward_critic(vf_features)

    def forward(self, obs: th.Tensor, deterministic: bool = False):
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._masked(latent_pi, obs)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        return actions.reshape((-1, *self.action_space.shape)), self.value_net(latent_vf), log_prob

    def evaluate_actions(self, obs: th.Tensor, actions: th.Tensor):
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._masked(latent_pi, obs)
        return self.value_net(latent_vf), distribution.log_prob(actions), distribution.entropy()

    def get_distribution(self, obs: th.Tensor) -> Distribution:
        features = super(ActorCriticPolicy, self).extract_features(obs, self.pi_features_extractor)
        return self._masked(self.mlp_extractor.forward_actor(features), obs)


class FleetSB3VecEnv(VecEnv):
    """`n_envs` copies of a K-UAV task as an SB3 `VecEnv` of `n_envs * K` slots (copy-major).

    Args:
      layouts: (N, 2) layouts; copy i starts on layout i of the pool, and every copy takes the
        next layout of the pool (round-robin over all copies) at each of its episode ends.
      params: `SystemParams` of the layouts.
      n_uavs: K.
      n_envs: copies (default `len(layouts)`).

    Observations are the paper observation plus the ready flag (`with_ready_flag`). Rewards:
    with `train_reward="paper"` each UAV's own eq. 14 reward (0 while busy); with "aoi_drop" the
    fleet's J-aligned AoI-drop reward of the epoch (`training/training_reward.py`), the same for every
    UAV of the copy (a team reward: the packets of an epoch cannot be told apart by UAV, and
    every UAV works for the one objective J). `decisions` counts env steps in the harness's sense
    (one per ready UAV per epoch); `max_decisions_per_step` is the most one `step` can add.
    """

    def __init__(self, layouts: Sequence[ArrayLike], params: SystemParams, *, n_uavs: int,
                 n_envs: int | None = None, train_reward: str | None = None) -> None:
        self.pool = LayoutPool(layouts)
        n = len(self.pool) if n_envs is None else int(n_envs)
        if n < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs!r}")
        if isinstance(n_uavs, bool) or not isinstance(n_uavs, (int, np.integer)) or n_uavs < 1:
            raise ValueError(f"n_uavs must be an int >= 1, got {n_uavs!r}")
        self.params = params
        self.n_uavs = k = int(n_uavs)
        self.n_copies = n
        self.envs = [self._make(layout) for layout in self.pool.next_block(n)]
        base = self.envs[0].observation_space(self.envs[0].possible_agents[0])
        obs_space = spaces.Box(np.append(base.low, 0.0).astype(np.float32),
                               np.append(base.high, 1.0).astype(np.float32), dtype=np.float32)
        super().__init__(n * k, obs_space, spaces.Discrete(N_MOVES))
        self.agents = list(self.envs[0].possible_agents)
        self._obs = np.zeros((n * k, obs_space.shape[0]), dtype=np.float32)
        self._ready = np.ones((n, k), dtype=bool)
        self._actions = np.zeros(n * k, dtype=np.int64)
        self._ret = np.zeros(n * k)
        self._epochs = np.zeros(n, dtype=np.int64)
        self.decisions = 0
        self.max_decisions_per_step = n * k
        self.train_reward = check_train_reward(train_reward)
        self._shapers = [TrainingReward(self.train_reward, params, 1) for _ in range(n)]

    def _make(self, layout: NDArray[np.float64]) -> AoIParallelEnv:
        return AoIParallelEnv(sensor_positions=layout, params=self.params, n_uavs=self.n_uavs, trail_length=1)

    def _write(self, c: int, observations: dict[str, NDArray], infos: dict[str, dict]) -> None:
        k = self.n_uavs
        for j, agent in enumerate(self.agents):
            ready = bool(infos[agent]["ready"])
            self._ready[c, j] = ready
            self._obs[c * k + j, :-1] = observations[agent]
            self._obs[c * k + j, -1] = 1.0 if ready else 0.0

    def reset(self) -> NDArray[np.float32]:
        for shaper in self._shapers:
            shaper.reset()
        for c, env in enumerate(self.envs):
            seed = self._seeds[c] if self._seeds[c] is not None else None
            observations, infos = env.reset(seed=seed)
            self._write(c, observations, infos)
        self._reset_seeds()
        self._reset_options()
        self._ret[:] = 0.0
        self._epochs[:] = 0
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions[:] = np.asarray(actions).reshape(self.num_envs)

    def step_wait(self):
        k = self.n_uavs
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for c, env in enumerate(self.envs):
            ready = self._ready[c]
            self.decisions += int(ready.sum())
            acts = {a: int(self._actions[c * k + j]) for j, a in enumerate(self.agents) if ready[j]}
            observations, rew, terms, _, step_infos = env.step(acts)
            self._epochs[c] += 1
            if self.train_reward == REWARDS.default:  # each UAV's own eq. 14
                for j, agent in enumerate(self.agents):
                    rewards[c * k + j] = rew[agent]
            else:  # the team's AoI drop of this epoch, for every UAV of the copy
                shared = step_infos[self.agents[0]]
                info = {key: np.array([shared[key]], dtype=np.float64) for key in ("avg_aoi", "max_aoi", "dt", "t")}
                rewards[c * k:(c + 1) * k] = self._shapers[c](np.zeros(1), info, np.array([any(terms.values())]))[0]
            self._ret[c * k:(c + 1) * k] += rewards[c * k:(c + 1) * k]
            if any(terms.values()):
                self._write(c, observations, step_infos)
                stats = env.episode_stats()
                for j in range(k):
                    slot = c * k + j
                    episode = {"r": float(self._ret[slot]), "l": int(self._epochs[c]), "team_r":
                               float(self._ret[c * k:(c + 1) * k].sum()), **stats}
                    infos[slot] = {"terminal_observation": self._obs[slot].copy(), "TimeLimit.truncated": False,
                                   "episode": episode}
                dones[c * k:(c + 1) * k] = True
                self._ret[c * k:(c + 1) * k] = 0.0
                self._epochs[c] = 0
                env.close()
                self.envs[c] = env = self._make(self.pool.next_block(1)[0])
                observations, step_infos = env.reset()
            self._write(c, observations, step_infos)
        return self._obs.copy(), rewards, dones, infos

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        raise AttributeError(f"FleetSB3VecEnv slots have no attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"FleetSB3VecEnv does not support setting {attr_name!r} on its slots")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"FleetSB3VecEnv slots have no per-slot methods ({method_name!r})")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
