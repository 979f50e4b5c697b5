"""An SB3 `VecEnv` of cell actions over one `AoIVectorEnv`: per-cell observations, masks, the macro reward.

MaskablePPO reads the masks through `env_method("action_masks")`. `moves` counts the simulator moves
of the flights stepped (the Manhattan length of each flight; the budget currency, docs/protocol.md),
so a trainer can stop before a budget is spent; the harness meters the same moves itself.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray
from stable_baselines3.common.vec_env import VecEnv

from ...core.params import SystemParams
from ...envs.vector import AoIVectorEnv
from ..training.macro_reward import make_macro_reward
from .candidates import candidate_mask

__all__ = ["CellSB3VecEnv"]


class CellSB3VecEnv(VecEnv):
    """`len(layouts)` single-UAV copies flown by cell actions, observed as per-cell tables (obs_mode "cells").

    `make_venv(n)`, when given, builds the vector env instead (the harness's metered env under the
    "discover" model, whose map the agent does not hold); it must take obs_mode/action_mode/cell_mask.
    Episode ends follow SB3: `dones`, `infos[i]["terminal_observation"]`, `infos[i]["episode"]` with
    `r`, `l` and uavbench's `J`.
    """

    def __init__(self, layouts: Sequence[ArrayLike], params: SystemParams, *, cell_mask: str = "occupied",
                 candidates: int = 0, reward: str = "cost", make_venv: Callable[..., Any] | None = None) -> None:
        n = len(layouts)
        kwargs = dict(obs_mode="cells", action_mode="cell", cell_mask=cell_mask, autoreset_mode="same_step")
        if make_venv is not None:
            self.venv = make_venv(n, **kwargs)
        else:
            self.venv = AoIVectorEnv(n, layouts=[np.asarray(x) for x in layouts], params=params, **kwargs)
        self.render_mode = None
        super().__init__(n, self.venv.single_observation_space, self.venv.single_action_space)
        self.params = params
        self.cells_per_side = params.cells_per_side
        self.reward_fn = make_macro_reward(reward, params, n)
        self.candidates = int(candidates)
        self.moves = 0
        self.max_moves_per_step = n * 2 * (self.cells_per_side - 1)
        self._masks = np.ones((n, params.n_cells), dtype=bool)
        self._actions = np.zeros(n, dtype=np.int64)
        self._ret = np.zeros(n)
        self._len = np.zeros(n, dtype=np.int64)

    def _knowledge(self) -> Any:
        return getattr(self.venv, "unwrapped", self.venv).knowledge

    def reset(self) -> NDArray[np.float32]:
        obs, infos = self.venv.reset()
        self._masks = candidate_mask(obs, infos["action_mask"], self.candidates)
        self.reward_fn.reset()
        self._ret[:] = 0.0
        self._len[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def step_wait(self):
        c = self.cells_per_side
        cell = np.asarray(self._knowledge().uav_cell)[:, 0]
        a = self._actions
        self.moves += int(np.sum(np.abs(a % c - cell % c) + np.abs(a // c - cell // c)))
        obs, _, terminated, truncated, infos = self.venv.step(a)
        final = infos.get("final_info", infos)
        rewards = self.reward_fn(final, terminated)
        self._masks = candidate_mask(obs, infos["action_mask"], self.candidates)
        self._ret += rewards
        self._len += 1
        dones = terminated | truncated
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            stats = infos["episode"]
            out[i] = {"terminal_observation": infos["final_obs"][i],
                      "episode": {"r": float(self._ret[i]), "l": int(self._len[i]), "J": float(stats["J"][i])}}
            self._ret[i], self._len[i] = 0.0, 0
        return obs, rewards, dones, out

    def action_masks(self) -> NDArray[np.bool_]:
        """(n, J) the current masks: the env's (occupied cells but the UAV's own, by default), cut to the candidates."""
        return self._masks.copy()

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        if method_name == "action_masks":
            idx = self._indices(indices)
            return [self._masks[i] for i in idx]
        raise NotImplementedError(f"CellSB3VecEnv has no per-copy method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [int(indices)] if isinstance(indices, (int, np.integer)) else list(indices)
