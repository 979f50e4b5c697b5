"""Stable-Baselines3 baselines: the paper's TLDQN, TLA2C, TLPPO, their from-scratch controls, fleet PPO.

    >>> import uavbench.agents.sb3            # registers the agents below (imports no torch yet)
    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("tlppo", tier="smoke")

Registered names (`uavbench.agents.make_agent(name, tier=..., device=..., seed=...)`):

    tlppo, tla2c, tldqn   pre-trained on the train tasks' pre-disaster layouts, fine-tuned on the
                          test task's post-disaster layout (the paper's transfer baselines)
    ppo, a2c, dqn         controls: trained from scratch on the test task, same adaptation budget
    tlppo-shared          parameter-shared PPO over K UAVs, pre-trained + fine-tuned (beyond the paper)
    ppo-shared            parameter-shared PPO over K UAVs, from scratch

The single-UAV agents take the option `overrides={"network": "cnn"}` (a small CNN over the grid
observation, `cnn_extractor.py`); `uavbench.agents.cnn_variants` holds them as classes for `uavbench run`.

Importing this package is cheap: torch and SB3 are imported when an agent is first made.
Everything is documented in docs/baselines.md; hyperparameters in uavbench/agents/configs/.
"""

from __future__ import annotations

from typing import Any

from ..registry import list_agents, register_agent

__all__ = ["SB3Agent", "SharedPPOAgent", "CurvePoint", "CheckpointError", "AoISB3VecEnv", "FleetSB3VecEnv",
           "make_dummy_vec_env", "load_config", "AGENTS"]

_LAZY = {
    "SB3Agent": ".agent", "SharedPPOAgent": ".shared", "CurvePoint": ".budget", "CheckpointError": ".checkpoint",
    "AoISB3VecEnv": ".vec_env", "make_dummy_vec_env": ".vec_env", "FleetSB3VecEnv": ".fleet",
    "load_config": ".config",
}

#: name -> (algo, transfer, fleet, one-line description)
AGENTS: dict[str, tuple[str, bool, bool, str]] = {
    "tlppo": ("ppo", True, False, "TLPPO: SB3 PPO pre-trained on pre-disaster train layouts, fine-tuned on the task"),
    "tla2c": ("a2c", True, False, "TLA2C: SB3 A2C pre-trained on pre-disaster train layouts, fine-tuned on the task"),
    "tldqn": ("dqn", True, False, "TLDQN: SB3 DQN pre-trained on pre-disaster train layouts, fine-tuned on the task"),
    "ppo": ("ppo", False, False, "PPO (SB3) from scratch on the task: the control of TLPPO"),
    "a2c": ("a2c", False, False, "A2C (SB3) from scratch on the task: the control of TLA2C"),
    "dqn": ("dqn", False, False, "DQN (SB3) from scratch on the task: the control of TLDQN"),
    "tlppo-shared": ("ppo", True, True, "Shared PPO over K UAVs, pre-trained + fine-tuned (busy UAVs masked)"),
    "ppo-shared": ("ppo", False, True, "Parameter-shared PPO over K UAVs from scratch (busy UAVs masked)"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _factory(algo: str, transfer: bool, fleet: bool):
    def make(*, tier: str = "smoke", device: str = "cpu", seed: int = 0, config: str | None = None,
             overrides: dict[str, Any] | None = None, verbose: int = 0):
        try:
            from .agent import SB3Agent
            from .shared import SharedPPOAgent
        except ImportError as exc:  # the optional "learn" extras are missing
            raise ImportError(f"the SB3 baselines need torch and stable-baselines3: pip install 'uavbench[learn]' "
                              f"({exc})") from exc
        cls = SharedPPOAgent if fleet else SB3Agent
        return cls(algo=algo, transfer=transfer, tier=tier, device=device, seed=seed, config=config,
                   overrides=overrides, verbose=verbose)

    make.max_uavs = None if fleet else 1  # type: ignore[attr-defined]  # read by the harness before building
    return make


def _register() -> None:
    known = set(list_agents())
    for name, (algo, transfer, fleet, description) in AGENTS.items():
        if name not in known:
            register_agent(name, _factory(algo, transfer, fleet), description=description)


_register()
