"""SB3 vector envs over the single-UAV faces: the batched adaptor and the DummyVecEnv reference.

`AoISB3VecEnv` is a Stable-Baselines3 `VecEnv` over one `uavbench.AoIVectorEnv`: all copies are
stepped by one batched simulator call. Its copies may hold different layouts (several train
tasks of one family), and it can cycle through a larger pool of layouts (`LayoutPool`): when
every copy has finished an episode since the last rotation, all copies move to the next
layouts of the pool together (see `AoISB3VecEnv` for the one-step truncation this implies).

`make_dummy_vec_env` builds SB3's `DummyVecEnv` of `uavbench.AoIEnv`s, one Python env per copy,
for comparison (benchmarks/sb3_throughput.py); both report episodes the SB3 way.

SB3 conventions both follow: `dones = terminated | truncated`; the copy is reset in the step
that ends it, the last observation is in `infos[i]["terminal_observation"]`; `infos[i]
["episode"]` holds SB3's `r` (return) and `l` (length) plus uavbench's statistics (`J`,
`time_avg_aoi`, `time_max_aoi`, ...), so SB3's logger and our learning curves read the same dict.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from ...core.params import SystemParams
from ...envs.single import AoIEnv
from ...envs.vector import AoIVectorEnv
from ..training.training_reward import TrainingReward

__all__ = ["LayoutPool", "AoISB3VecEnv", "EpisodeStatsWrapper", "make_dummy_vec_env"]

_EPISODE_KEYS = ("J", "time_avg_aoi", "time_max_aoi", "moves", "out_of_area_moves", "decision_epochs")


class LayoutPool:
    """An ordered pool of sensor layouts (same N) handed out `n` at a time, round-robin.

    `next_block(n)` returns the next `n` layouts, wrapping around the pool, so that over many
    rotations every layout is used equally often (when the pool size is not a multiple of
    `n`, consecutive blocks straddle the wrap).
    """

    def __init__(self, layouts: Sequence[ArrayLike]) -> None:
        if len(layouts) == 0:
            raise ValueError("a LayoutPool needs at least one layout")
        self.layouts = [np.asarray(lay, dtype=np.float64) for lay in layouts]
        sizes = {lay.shape for lay in self.layouts}
        if len(sizes) != 1:
            raise ValueError(f"all layouts of a pool must have the same shape (same N), got {sorted(sizes)}")
        self._cursor = 0

    def __len__(self) -> int:
        return len(self.layouts)

    def next_block(self, n: int) -> list[NDArray[np.float64]]:
        block = [self.layouts[(self._cursor + i) % len(self.layouts)] for i in range(n)]
        self._cursor = (self._cursor + n) % len(self.layouts)
        return block


class AoISB3VecEnv(VecEnv):
    """`n_envs` single-UAV copies as an SB3 `VecEnv`, stepped by one `AoIVectorEnv`.

    Args:
      layouts: a sequence of (N, 2) layouts. With `len(layouts) == n_envs` (the default
        `n_envs`) copy i always holds layout i. With more layouts than copies, the copies cycle
        through them (`LayoutPool`): when every copy has terminated at least once since the
        last rotation, the next `n_envs` layouts are loaded into all copies at once. Copies
        that had already started their next episode on the old layouts (a few steps: all
        episodes of a round start together and last about the same number of steps) end it
        there as a *truncation* (`TimeLimit.truncated=True`, with `terminal_observation`), so
        SB3 bootstraps their value instead of treating it as a terminal.
      params: the `SystemParams` of the layouts (e.g. `task.params`).
      n_envs: number of copies (default: `len(layouts)`).
      obs_mode: "paper" (default) or "grid".
      train_reward: the reward handed to SB3, a name in `uavbench.REWARDS`: None or "paper" (the env's eq. 14) or
        "aoi_drop" (`uavbench.agents.training.training_reward`). Episode returns `r` in the infos are
        always the env's eq. 14 returns, whatever the agent trains on.

    `decisions` counts env steps (one per copy per `step`: every copy's UAV decides at every
    epoch); `max_decisions_per_step` (= `n_envs`) is what one `step` adds.
    """

    def __init__(
        self,
        layouts: Sequence[ArrayLike],
        params: SystemParams,
        *,
        n_envs: int | None = None,
        obs_mode: str = "paper",
        train_reward: str | None = None,
        make_venv: Callable[[int], Any] | None = None,
    ) -> None:
        self._make_venv = make_venv
        self.pool = LayoutPool(layouts)
        n = len(self.pool) if n_envs is None else int(n_envs)
        if n < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs!r}")
        if n > len(self.pool):
            # Fewer layouts than copies: repeat them (copy i holds layout i mod len).
            self.pool = LayoutPool([self.pool.layouts[i % len(self.pool)] for i in range(n)])
        self.cycling = len(self.pool) > n
        self.params = params
        self.obs_mode = obs_mode
        self.rotations = 0
        self._build(self.pool.next_block(n))
        super().__init__(n, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions = np.zeros(n, dtype=np.int64)
        self._ret = np.zeros(n)
        self._len = np.zeros(n, dtype=np.int64)
        self._finished = np.zeros(n, dtype=bool)  # copies that terminated since the last rotation
        self.training_reward = TrainingReward(train_reward, params, n)
        self.decisions = 0
        self.max_decisions_per_step = n

    def _build(self, block: list[NDArray[np.float64]]) -> None:
        self.current_layouts = block
        if self._make_venv is not None:  # envs someone else builds (the harness's, under the "discover" model)
            self.venv = self._make_venv(len(block))
            return
        self.venv = AoIVectorEnv(len(block), layouts=block, params=self.params, obs_mode=self.obs_mode,
                                 autoreset_mode="same_step")

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> NDArray[np.float32]:
        obs, _ = self.venv.reset(seed=self._seeds[0] if self._seeds[0] is not None else None)
        self._reset_seeds()
        self._reset_options()
        self._ret[:] = 0.0
        self._len[:] = 0
        self._finished[:] = False
        self.training_reward.reset()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions[:] = np.asarray(actions).reshape(self.num_envs)

    def step_wait(self):
        obs, rewards, terminated, _, info = self.venv.step(self._actions)
        self.decisions += self.num_envs
        self._ret += rewards
        train_rewards = self.training_reward(rewards, info, terminated)
        self._len += 1
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        dones = terminated.copy()
        if terminated.any():
            episode = info["episode"]
            for i in np.flatnonzero(terminated):
                infos[i] = {"terminal_observation": info["final_obs"][i].copy(), "TimeLimit.truncated": False,
                            "episode": self._episode(i, {key: episode[key][i] for key in _EPISODE_KEYS})}
            self._finished |= terminated
            if self.cycling and self._finished.all():
                obs = self._rotate(obs, terminated, infos, dones)
        return obs, train_rewards, dones, infos

    def _episode(self, i: int, stats: dict[str, Any]) -> dict[str, Any]:
        out = {"r": float(self._ret[i]), "l": int(self._len[i])}
        out.update({key: float(value) if key.startswith(("J", "time")) else int(value) for key, value in stats.items()})
        self._ret[i] = 0.0
        self._len[i] = 0
        return out

    def _rotate(self, obs, terminated, infos, dones):
        """Load the next block of layouts; copies mid-episode on the old ones are truncated."""
        for i in np.flatnonzero(~terminated):
            infos[i] = {"terminal_observation": obs[i].copy(), "TimeLimit.truncated": True}
            self._ret[i] = 0.0
            self._len[i] = 0
        dones[:] = True
        self.venv.close()
        self._build(self.pool.next_block(self.num_envs))
        self._finished[:] = False
        self.training_reward.reset()
        self.rotations += 1
        new_obs, _ = self.venv.reset()
        return new_obs

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"AoISB3VecEnv does not support setting {attr_name!r} on its copies")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"AoISB3VecEnv copies have no per-copy methods ({method_name!r})")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class EpisodeStatsWrapper(gym.Wrapper):
    """Adds SB3's `r` and `l` to the `info["episode"]` of `AoIEnv` (instead of SB3's `Monitor`,
    which would replace the dict and lose `J`)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._ret = 0.0
        self._len = 0

    def reset(self, **kwargs):
        self._ret, self._len = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._ret += reward
        self._len += 1
        if "episode" in info:
            info["episode"] = {"r": self._ret, "l": self._len, **info["episode"]}
        return obs, reward, terminated, truncated, info


def make_dummy_vec_env(layouts: Sequence[ArrayLike], params: SystemParams, *, obs_mode: str = "paper") -> DummyVecEnv:
    """SB3's `DummyVecEnv` of one `AoIEnv` per layout (fixed layouts; the slower reference)."""

    def factory(layout: ArrayLike) -> Callable[[], gym.Env]:
        return lambda: EpisodeStatsWrapper(AoIEnv(sensor_positions=layout, params=params, obs_mode=obs_mode))

    return DummyVecEnv([factory(lay) for lay in layouts])
