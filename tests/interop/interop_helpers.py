"""Helpers of the interop tests: the skip reason, and a native replay of recorded actions."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

import uavbench

INSTALL_HINT = "install the interop extra: pip install -e '.[interop]' (scripts/setup.sh does)"


def native_episode(actions: Sequence[Sequence[int]], **env_kwargs: Any) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Step `uavbench.parallel_env(**env_kwargs)` with `actions[t][k]` for UAV k at epoch t, only the
    ready UAVs' actions given (the native way); returns the episode statistics and the ready flags."""
    env = uavbench.parallel_env(**env_kwargs)
    _, infos = env.reset(seed=0)
    readies = []
    for step_actions in actions:
        ready = np.array([infos[a]["ready"] for a in env.possible_agents])
        readies.append(ready)
        acts = {a: int(step_actions[k]) for k, a in enumerate(env.possible_agents) if ready[k]}
        _, _, _, _, infos = env.step(acts)
        if not env.agents:
            break
    assert not env.agents, "the recorded actions did not end the native episode"
    return infos[env.possible_agents[0]]["episode"], readies
