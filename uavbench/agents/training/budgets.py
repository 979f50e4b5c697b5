"""The env-step budgets a learner is handed: checked, told whether the env meters them, summarised."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["check_budget", "meters_budget", "training_summary"]


def check_budget(budget: Any) -> int:
    """`budget` as an int, or a TypeError (missing) / ValueError (not an int >= 0)."""
    if budget is None:
        raise TypeError("budget_steps is required: the env-step budget of this phase (see uavbench.bench.protocol.tiers)")
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
        raise ValueError(f"budget_steps must be an int >= 0, got {budget!r}")
    return int(budget)


def meters_budget(env: Any) -> bool:
    """Whether `env` counts its steps against a budget (the harness's metered envs do)."""
    return hasattr(env, "steps_left") and hasattr(env, "budget_steps")


def training_summary(steps: int, episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """What a training phase returns: its env steps, its episodes and their mean return and J."""
    return {"steps": int(steps), "episodes": len(episodes),
            "mean_return": float(np.mean([e["r"] for e in episodes])) if episodes else math.nan,
            "mean_J": float(np.mean([e["J"] for e in episodes])) if episodes else math.nan}
