"""What the SB3 baselines are given to learn on: the adaptation target (layout, parameters, K, task id),
its key, and the env-step budgets they are handed (checked, metered, summarised)."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ...core.params import SystemParams
from ...tasks.types import Task

__all__ = ["discover_venv", "resolve_target", "target_key", "meters_budget", "check_budget", "training_summary"]


def resolve_target(target: Any) -> tuple[NDArray[np.float64], SystemParams, int, str | None]:
    """(layout, params, K, task id) of what `adapt` is given: a `Task` (its post-disaster
    layout) or any uavbench env (its scenario's layout: copy 0's for a multi-layout vector env)."""
    if isinstance(target, Task):
        return np.asarray(target.agent_layout), target.params, target.n_uavs, target.task_id
    base = getattr(target, "unwrapped", target)
    scenario = getattr(base, "scenario", None)
    if scenario is None:
        raise TypeError(f"adapt() needs a uavbench Task or a uavbench env (AoIEnv, AoIVectorEnv, parallel_env), "
                        f"got {type(target).__name__}")
    return np.asarray(scenario.positions), scenario.params, scenario.n_uavs, scenario.task_id


def discover_venv(target: Any) -> Callable[[int], Any] | None:
    """Under the "discover" information model the agent does not know the map it adapts to, so it cannot
    build envs of it: it trains on the target's own envs (`target.make`, the harness's adaptation env).
    None for a full-information target (the agent builds its own envs of the known map)."""
    base = getattr(target, "unwrapped", target)
    scenario = getattr(base, "scenario", None)
    if scenario is None or getattr(scenario, "information", "full") != "discover":
        return None
    if not hasattr(target, "make"):
        raise ValueError("under the 'discover' information model adapt needs the harness's env (env.make builds "
                         "envs of the hidden map); a bare env of a v1 task cannot be copied without its map")
    return lambda n: target.make(kind="vector", num_envs=n, autoreset_mode="same_step")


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
