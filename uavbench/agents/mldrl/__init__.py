"""MLDRL: the paper's meta-learning DRL (Xiao et al., Sec. III-B, Algorithm 1) on torch.func.

    config.py      MLDRLConfig: every hyperparameter, Table I defaults, per-tier presets
    mlp_policy.py  the policy / value MLPs as pure functions of a dict of tensors; the observation codec
    cnn_policy.py  the optional CNN over the grid observation (network="cnn"), pure functions likewise
    policy_kinds.py  the network kinds behind one interface: codec, init, forward, grouped rollout policy
    rollout.py     one episode in every copy of one vector env, batched inference; GAE
    value.py       the value function and its Adam fit
    meta.py        the inner update (eqs. 18-19) and the TRPO meta step (eqs. 20-21): CG, FVP, line search
    trainer.py     meta-training and adaptation under an env-step budget, timing breakdown
    checkpoint.py  pickle-free checkpoints (safetensors or torch weights_only + JSON)
    agent.py       MLDRLAgent, the `Agent` interface; registered as "mldrl"

Importing this package does not import torch; the names below load on first use.
docs/mldrl.md documents the algorithm as implemented and its choices.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["MLDRLAgent", "MLDRLConfig", "MLDRLTrainer", "CheckpointError", "TIER_PRESETS", "make_mldrl_agent"]

_LAZY = {
    "MLDRLAgent": ".agent",
    "MLDRLConfig": ".config",
    "TIER_PRESETS": ".config",
    "MLDRLTrainer": ".trainer",
    "CheckpointError": ".checkpoint",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_mldrl_agent(*, tier: str | None = None, seed: int | None = None, **config: Any):
    """MLDRL (Xiao et al.): MAML-TRPO meta-learned MLP policy, adapted to a new task by policy gradient.

    `tier` picks the preset (`MLDRLConfig.for_tier`) and `seed` the seed: the harness passes both
    by name. Other keywords are `MLDRLAgent`'s (config, param_overrides, MLDRLConfig fields).
    """
    from .agent import MLDRLAgent

    if seed is not None:
        config["seed"] = seed
    return MLDRLAgent(tier=tier, **config)


make_mldrl_agent.max_uavs = 1  # type: ignore[attr-defined]  # read by the harness before building the agent


def _register() -> None:
    try:
        from ..registry import list_agents, register_agent
    except ImportError:  # no registry in this checkout
        return
    if "mldrl" not in list_agents():
        register_agent("mldrl", make_mldrl_agent)


_register()
