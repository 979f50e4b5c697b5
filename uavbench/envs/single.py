"""The Gymnasium face for one UAV: `AoIEnv`, the env behind the `uavbench/...-v0` ids."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import resolve_scenario
from .session import SessionViews, SimSession, check_action

__all__ = ["AoIEnv"]


class AoIEnv(SessionViews, gym.Env):
    """One UAV collecting fresh data from a sensor network (the paper's setting).

    Same model, observation modes, reward and episode end as `uavbench.parallel_env` with
    `n_uavs=1` (see `AoIParallelEnv`), as a `gymnasium.Env`: `Discrete(4)` actions (0 up, 1 down,
    2 left, 3 right), a float32 `Box` observation, `terminated=True` at the step that reaches T,
    never truncated. `info` carries t, dt, avg_aoi, max_aoi, out_of_bounds and, at the end,
    `"episode"` with J and the time-averaged AoI.

    `action_mode="cell"`: `Discrete(C*C)` target cells flown move by move (see `AoIParallelEnv`);
    each step is one flight, its reward the sum of its moves' rewards; the mask is
    `info["action_mask"]` and `action_masks()`.

    Arguments: those of `uavbench.parallel_env` except `n_uavs`.
    Version history: v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 8}

    def __init__(self, *, trail_length: int | None = 60, **kwargs: Any) -> None:
        if kwargs.get("n_uavs", 1) != 1:
            raise ValueError("AoIEnv is the single-UAV view: use uavbench.parallel_env(n_uavs=...) for a fleet")
        kwargs.pop("n_uavs", None)
        scenario = resolve_scenario(n_uavs=1, **kwargs)
        if scenario.n_uavs != 1:
            raise ValueError(f"task {scenario.task_id!r} has {scenario.n_uavs} UAVs: use uavbench.parallel_env for it")
        self.scenario = scenario.public()
        self.params = scenario.params
        self.render_mode = scenario.render_mode
        self._session = SimSession(scenario, trail_length=trail_length)
        low, high = self._session.observer.low_high()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(self._session.n_actions)
        self._action = np.zeros(1, dtype=np.int64)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
        obs = self._session.reset()
        return obs[0].copy(), self._session.info(0)

    def step(self, action: Any):
        self._action[0] = check_action(action, "the UAV", self._session.n_actions)
        obs = self._session.step(self._action, ["the UAV"])
        reward = float(self._session.last_reward[0])
        return obs[0].copy(), reward, self._session.done, False, self._session.info(0)

    def action_masks(self) -> np.ndarray:
        """The allowed actions now (bool; sb3-contrib's `MaskablePPO` reads this method), as `info["action_mask"]`."""
        return self._session.info(0)["action_mask"].astype(bool)

    def render(self):
        return self._session.render(self.render_mode)

    def save_trajectory(self, path: str, title: str | None = None) -> None:
        """Write a PNG of the episode so far: the sensors coloured by AoI and the path flown."""
        self._session.save_trajectory(path, title)

    def close(self) -> None:
        self._session.close()
