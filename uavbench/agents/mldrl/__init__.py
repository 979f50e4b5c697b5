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
    agent.py       MLDRLAgent, the `Agent` interface; registered as "mldrl" (uavbench/agents/specs/mldrl.toml)

Importing this package does not import torch; the names below load on first use.
docs/mldrl.md documents the algorithm as implemented and its choices.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["MLDRLAgent", "MLDRLConfig", "MLDRLTrainer", "CheckpointError"]

_LAZY = {
    "MLDRLAgent": ".agent",
    "MLDRLConfig": ".config",
    "MLDRLTrainer": ".trainer",
    "CheckpointError": ".checkpoint",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
