"""Stable-Baselines3 baselines: the paper's TLDQN, TLA2C, TLPPO, their from-scratch controls, fleet PPO.

    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("tlppo", tier="smoke")     # imports torch and SB3 now

Registered names (`uavbench.agents.make_agent(name, tier=..., device=..., seed=...)`; their specs are
uavbench/agents/specs/<name>.toml, the algorithm and transfer fixed there, the tiers those of
configs/<algo>.toml):

    tlppo, tla2c, tldqn   pre-trained on the train tasks' pre-disaster layouts, fine-tuned on the
                          test task's post-disaster layout (the paper's transfer baselines)
    ppo, a2c, dqn         controls: trained from scratch on the test task, same adaptation budget
    tlppo-shared          parameter-shared PPO over K UAVs, pre-trained + fine-tuned (beyond the paper)
    ppo-shared            parameter-shared PPO over K UAVs, from scratch

The single-UAV agents take the option `overrides={"network": "cnn"}` (a small CNN over the grid
observation, `cnn_extractor.py`); `uavbench.agents.sb3.cnn_variants` holds them as classes for `uavbench run`.

Importing this package is cheap: torch and SB3 are imported when an agent is first made.
Everything is documented in docs/baselines.md; hyperparameters in uavbench/agents/configs/.
"""

from __future__ import annotations

from typing import Any

_LAZY = {
    "SB3Agent": ".agent", "SharedPPOAgent": ".shared", "CurvePoint": ".budget", "CheckpointError": ".checkpoint",
    "AoISB3VecEnv": ".vec_env", "make_dummy_vec_env": ".vec_env", "FleetSB3VecEnv": ".fleet",
    "load_config": ".config",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
