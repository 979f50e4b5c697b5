"""What an adapt (or pretrain) target holds for the native agents: the layout, the parameters and K.

A target is a uavbench `Task` or a uavbench env (its `scenario`); `NativeAgent` drives any K,
the single-UAV agents (`MLDRLCellAgent`) use `layout_and_params`, which refuses K > 1.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...core.params import SystemParams

__all__ = ["hides_its_map", "layout_params_uavs", "layout_and_params"]


def layout_params_uavs(target: Any) -> tuple[NDArray[np.float64], SystemParams, int]:
    """The post-disaster layout, parameters and K of a Task, or of a uavbench env's scenario."""
    if hasattr(target, "after") and hasattr(target, "params") and hasattr(target, "layout"):
        return np.asarray(target.agent_layout, dtype=np.float64), target.params, int(getattr(target, "n_uavs", 1))
    base = getattr(target, "unwrapped", target)
    scenario = getattr(base, "scenario", None)
    if scenario is None:
        raise TypeError(f"adapt takes a uavbench Task or a uavbench env, got {type(target).__name__}")
    return np.asarray(scenario.positions, dtype=np.float64), scenario.params, int(scenario.n_uavs)


def layout_and_params(target: Any) -> tuple[NDArray[np.float64], SystemParams]:
    """The post-disaster layout and parameters of a single-UAV Task or uavbench env."""
    layout, params, k = layout_params_uavs(target)
    if k != 1:
        raise ValueError(f"this native agent is single-UAV; the task has K = {k} UAVs (cellpick-fleet drives fleets)")
    return layout, params


def hides_its_map(target: Any) -> bool:
    """Whether `target` is an env (or a Task) of the "discover" information model."""
    if getattr(target, "information", "full") == "discover":  # a Task
        return True
    scenario = getattr(getattr(target, "unwrapped", target), "scenario", None)
    return getattr(scenario, "information", "full") == "discover"
