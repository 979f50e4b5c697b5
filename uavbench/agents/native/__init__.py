"""The native batched trainer (PPO and imitation on `BatchedSim` directly) and the agents it trains.

    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("cellpick", tier="quick")    # imports torch now

Registered names (`make_agent(name, tier=..., seed=...)`; their specs, presets included, are
uavbench/agents/specs/<name>.toml):

    cellpick      the project's own design: a Deep-Sets pointer over the occupied cells of the grid
                  observation picks the next cell to fly to; imitation of the greedy rule (read from
                  the observation), then PPO; fine-tuned by PPO on the test task
    cellpick-rl   the same network and controller trained by PPO alone (the control of the imitation start)
    ppo-mlp       the paper's MLP over the paper observation, four moves (out-of-area masked), native PPO
    cellpick-fleet  the cell picker for K >= 1 UAVs (one shared network; what the other UAVs are doing
                  as two more features per cell; fleet.py): greedy-imitation start, then PPO on the
                  fleet's AoI-drop reward
    mldrl-cell    MLDRL (the paper's MAML-TRPO meta-learning) over the cell picker: greedy-imitation
                  start, meta-iterations on the native rollouts, inner-rule adaptation (cell_meta.py)

docs/native.md documents the trainer, the controllers, the networks and the measurements.
"""

from __future__ import annotations

from typing import Any

_LAZY = {
    "NativeAgent": ".agent", "CellPickRLAgent": ".agent", "NativePPOAgent": ".agent", "FleetCellPickAgent": ".agent",
    "MLDRLCellAgent": ".meta_agent",
    "NativeConfig": ".config", "PPOConfig": ".ppo", "NativeTrainer": ".ppo",
    "CellMetaConfig": ".cell_meta", "CellMetaTrainer": ".cell_meta",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The notes the leaderboards show beside the agents that start by imitation (their `training_note`).
IMITATION_NOTE = ("imitation start: DAgger on the paper's greedy max-AoI rule read from the observation "
                  "(a share of the pre-training budget, docs/native.md), then PPO")
META_NOTE = ("imitation start: DAgger on the paper's greedy max-AoI rule read from the observation "
             "(a share of the pre-training budget, docs/native.md), then MLDRL meta-iterations")
