"""`random`: uniform actions, the floor every agent must beat."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..base import Agent, AgentContext

__all__ = ["RandomAgent"]


class RandomAgent(Agent):
    """Each ready UAV picks one of the four actions uniformly at random.

    Not privileged: it reads nothing but the batch shape. Actions that would leave the area
    are drawn like any other (they leave the UAV in place for one move), so its episodes have
    out-of-area moves; the randomness comes from `context.rng` (seeded by the harness).
    """

    name = "random"
    privileged = False

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        return context.rng.integers(0, 4, size=(context.n_envs, context.n_uavs), dtype=np.int64)
