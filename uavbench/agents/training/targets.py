"""What an adapt (or pretrain) target holds, for every learner: the layout, the parameters, K, the task id,
whether its map is hidden, and the harness's envs of it.

A target is a uavbench `Task` (its post-disaster layout as an agent is given it, `agent_layout`) or any
uavbench env (its scenario's layout: copy 0's for a multi-layout vector env). The agent-specific parts (how
many envs an agent builds of it, which K it drives) stay with the agents.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ...core.params import SystemParams

__all__ = ["is_task", "scenario_of", "resolve_target", "single_uav_target", "target_key", "hides_its_map",
           "discover_venv"]


def is_task(target: Any) -> bool:
    """Whether `target` is a uavbench `Task` (or quacks like one: `after`, `params`, `layout`)."""
    return hasattr(target, "after") and hasattr(target, "params") and hasattr(target, "layout")


def scenario_of(target: Any) -> Any:
    """The scenario of a uavbench env (through wrappers: its `unwrapped`), None for anything else."""
    return getattr(getattr(target, "unwrapped", target), "scenario", None)


def resolve_target(target: Any) -> tuple[NDArray[np.float64], SystemParams, int, str | None]:
    """(layout, params, K, task id) of a Task or of a uavbench env's scenario; a TypeError for anything else."""
    if is_task(target):
        return (np.asarray(target.agent_layout, dtype=np.float64), target.params, int(getattr(target, "n_uavs", 1)),
                getattr(target, "task_id", None))
    scenario = scenario_of(target)
    if scenario is None:
        raise TypeError(f"adapt takes a uavbench Task or a uavbench env (AoIEnv, AoIVectorEnv, parallel_env), "
                        f"got {type(target).__name__}")
    return np.asarray(scenario.positions, dtype=np.float64), scenario.params, int(scenario.n_uavs), scenario.task_id


def single_uav_target(target: Any, who: str, hint: str = "") -> tuple[NDArray[np.float64], SystemParams]:
    """(layout, params) of a single-UAV target; a ValueError naming `who` (then `hint`) for a fleet (K > 1)."""
    layout, params, k, _ = resolve_target(target)
    if k != 1:
        raise ValueError(f"{who} is single-UAV; the task has K = {k} UAVs{hint}")
    return layout, params


def target_key(layout: NDArray[np.float64], params: SystemParams, n_uavs: int) -> bytes:
    """Identifies an adaptation target: the layout's bytes, the parameters and K."""
    return np.ascontiguousarray(layout, dtype=np.float64).tobytes() + repr((params, n_uavs)).encode()


def hides_its_map(target: Any) -> bool:
    """Whether `target` is a Task or an env of the "discover" information model (the agent is not given the map)."""
    if getattr(target, "information", "full") == "discover":  # a Task
        return True
    return getattr(scenario_of(target), "information", "full") == "discover"


def discover_venv(target: Any) -> Callable[[int], Any] | None:
    """Under the "discover" information model the agent does not know the map it adapts to, so it cannot
    build envs of it: it trains on the target's own envs (`target.make`, the harness's adaptation env).
    None for a full-information target (the agent builds its own envs of the known map)."""
    scenario = scenario_of(target)
    if scenario is None or getattr(scenario, "information", "full") != "discover":
        return None
    if not hasattr(target, "make"):
        raise ValueError("under the 'discover' information model adapt needs the harness's env (env.make builds "
                         "envs of the hidden map); a bare env of a v1 task cannot be copied without its map")
    return lambda n: target.make(kind="vector", num_envs=n, autoreset_mode="same_step")
