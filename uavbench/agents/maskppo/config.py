"""Hyperparameters of `sb3-maskppo` (one set for every tier; the tier sets only the budgets)."""

from __future__ import annotations

from typing import Any

__all__ = ["MASKPPO_DEFAULTS", "sb3_kwargs"]

#: n_envs copies step together; a rollout is n_envs * n_steps macro decisions.
MASKPPO_DEFAULTS: dict[str, Any] = {
    "n_envs": 16, "n_steps": 32, "batch_size": 256, "n_epochs": 10, "learning_rate": 1e-3, "gamma": 0.99,
    "gae_lambda": 0.95, "ent_coef": 0.0, "clip_range": 0.2, "hidden": 64, "cell_mask": "occupied",
    "candidates": 8, "reward": "cost",
}


def sb3_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """The MaskablePPO keyword arguments of a resolved config."""
    keys = ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda", "ent_coef", "clip_range")
    return {k: config[k] for k in keys}
