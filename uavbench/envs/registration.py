"""Gymnasium ids of uavbench. Importing `uavbench` registers them."""

from __future__ import annotations

import gymnasium as gym

__all__ = ["register_gym_ids", "GENERIC_IDS"]

_SINGLE = "uavbench.envs.single:AoIEnv"
_VECTOR = "uavbench.envs.vector:AoIVectorEnv"

#: Generic ids: a random (seeded) map or your own `sensor_positions`, the paper's parameters.
GENERIC_IDS: dict[str, dict] = {
    "uavbench/AoI-v0": {"obs_mode": "paper"},
    "uavbench/AoIGrid-v0": {"obs_mode": "grid"},
}


def _register(env_id: str, kwargs: dict) -> None:
    if env_id in gym.registry:
        raise ValueError(f"Gymnasium id {env_id!r} is already registered")
    gym.register(id=env_id, entry_point=_SINGLE, vector_entry_point=_VECTOR, kwargs=dict(kwargs))


def register_gym_ids(task_ids: list[str] | None = None) -> None:
    """Register the generic ids and one id per single-UAV task variant (kwargs `split`, `index`)."""
    for env_id, kwargs in GENERIC_IDS.items():
        _register(env_id, kwargs)
    for task_id in task_ids or []:
        _register(task_id, {"task": task_id})
