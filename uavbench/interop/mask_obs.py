"""A PettingZoo wrapper that moves each UAV's action mask from its info into its observation.

RLlib's action-masking module reads the mask from the observation, as a dict
`{"observations": obs, "action_mask": mask}` (float32 0/1); everything else is unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

__all__ = ["MaskInObservation"]


class MaskInObservation(ParallelEnv):
    """`env` with observations `{"observations": obs, "action_mask": infos[agent]["action_mask"]}`."""

    def __init__(self, env: ParallelEnv) -> None:
        self.env = env
        self.metadata = env.metadata
        self.possible_agents = list(env.possible_agents)
        self.render_mode = getattr(env, "render_mode", None)
        self._spaces = {
            a: spaces.Dict({"observations": env.observation_space(a),
                            "action_mask": spaces.Box(0.0, 1.0, (int(env.action_space(a).n),), dtype=np.float32)})
            for a in self.possible_agents
        }

    @property
    def agents(self) -> list[str]:  # type: ignore[override]
        return self.env.agents

    @property
    def unwrapped(self) -> ParallelEnv:
        return self.env.unwrapped

    def observation_space(self, agent: str) -> spaces.Dict:
        return self._spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.env.action_space(agent)

    @staticmethod
    def _with_masks(obs: dict[str, Any], infos: dict[str, Any]) -> dict[str, dict[str, np.ndarray]]:
        return {a: {"observations": o, "action_mask": np.asarray(infos[a]["action_mask"], dtype=np.float32)}
                for a, o in obs.items()}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._with_masks(obs, infos), infos

    def step(self, actions: dict[str, Any]):
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return self._with_masks(obs, infos), rewards, terms, truncs, infos

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()
