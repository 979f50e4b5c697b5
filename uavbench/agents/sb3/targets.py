"""What the SB3 baselines are given to learn on: the key of an adaptation target (the target itself is read by
`uavbench.agents.training.targets`), and the env-step budgets they are handed (checked, metered, summarised)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...core.params import SystemParams

__all__ = ["target_key", "meters_budget", "check_budget", "training_summary"]


def target_key(layout: NDArray[np.float64], params: SystemParams, n_uavs: int) -> bytes:
    """Identifies an adaptation target: the layout's bytes, the parameters and K."""
    return np.ascontiguousarray(layout, dtype=np.float64).tobytes() + repr((params, n_uavs)).encode()


def meters_budget(env: Any) -> bool:
    """Whether `env` counts its steps against a budget (the harness's metered envs do)."""
    return hasattr(env, "steps_left") and hasattr(env, "budget_steps")


def check_budget(budget: Any) -> int:
    """`budget` as an int, or a TypeError (missing) / ValueError (not an int >= 0)."""
    if budget is None:
        raise TypeError("budget_steps is required: the env-step budget of this phase (see uavbench.bench.protocol.tiers)")
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
        raise ValueError(f"budget_steps must be an int >= 0, got {budget!r}")
    return int(budget)


def training_summary(steps: int, episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """What a training phase returns: its env steps, its episodes and their mean return and J."""
    return {"steps": int(steps), "episodes": len(episodes),
            "mean_return": float(np.mean([e["r"] for e in episodes])) if episodes else math.nan,
            "mean_J": float(np.mean([e["J"] for e in episodes])) if episodes else math.nan}
