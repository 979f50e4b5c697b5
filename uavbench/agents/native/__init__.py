"""The native batched trainer (PPO and imitation on `BatchedSim` directly) and the agents it trains.

    >>> import uavbench.agents.native        # registers the agents below (imports no torch yet)
    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("cellpick", tier="quick")

Registered names (`make_agent(name, tier=..., seed=...)`, single-UAV):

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

from ..registry import list_agents, register_agent

__all__ = ["NativeAgent", "CellPickRLAgent", "NativePPOAgent", "FleetCellPickAgent", "MLDRLCellAgent", "NativeConfig", "PPOConfig",
           "NativeTrainer", "CellMetaConfig", "CellMetaTrainer", "AGENTS"]

_LAZY = {
    "NativeAgent": ".agent", "CellPickRLAgent": ".agent", "NativePPOAgent": ".agent", "FleetCellPickAgent": ".agent",
    "MLDRLCellAgent": ".meta_agent",
    "NativeConfig": ".config", "PPOConfig": ".ppo", "NativeTrainer": ".ppo",
    "CellMetaConfig": ".cell_meta", "CellMetaTrainer": ".cell_meta",
}

#: name -> (class name, one-line description)
AGENTS: dict[str, tuple[str, str]] = {
    "cellpick": ("NativeAgent", "Cell picker (Deep-Sets pointer, grid obs): greedy-imitation start, then PPO "
                                "(native trainer); beyond the paper"),
    "cellpick-rl": ("CellPickRLAgent", "Cell picker trained by PPO alone (native trainer): the control of cellpick"),
    "ppo-mlp": ("NativePPOAgent", "The paper's MLP, four masked moves, PPO on the native trainer (pre-trained, "
                                  "fine-tuned)"),
    "cellpick-fleet": ("FleetCellPickAgent", "Cell picker for fleets of K >= 1 UAVs (shared network, the other "
                                             "UAVs' targets as features): greedy-imitation start, then PPO"),
    "mldrl-cell": ("MLDRLCellAgent", "MLDRL (MAML-TRPO meta-learning) over the cell picker: greedy-imitation "
                                     "start, meta-iterations, inner-rule adaptation; beyond the paper"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _factory(class_name: str):
    def make(*, tier: str | None = None, seed: int = 0, config: dict | None = None, **changes: Any):
        import importlib

        try:
            module = importlib.import_module(_LAZY[class_name], __name__)
        except ImportError as exc:  # the optional "learn" extras are missing
            raise ImportError(f"the native agents need torch: pip install 'uavbench[learn]' ({exc})") from exc
        return getattr(module, class_name)(config, tier=tier, seed=seed, **changes)

    make.__doc__ = AGENTS_DOC.get(class_name, "")
    make.training_note = TRAINING_NOTES.get(class_name, "")  # type: ignore[attr-defined]
    make.max_uavs = None if class_name == "FleetCellPickAgent" else 1  # type: ignore[attr-defined]
    return make


AGENTS_DOC = {cls: desc for cls, desc in AGENTS.values()}

#: class name -> the note the leaderboards show beside the agent (its `training_note`).
IMITATION_NOTE = ("imitation start: DAgger on the paper's greedy max-AoI rule read from the observation "
                  "(a share of the pre-training budget, docs/native.md), then PPO")
META_NOTE = ("imitation start: DAgger on the paper's greedy max-AoI rule read from the observation "
             "(a share of the pre-training budget, docs/native.md), then MLDRL meta-iterations")
TRAINING_NOTES = {"NativeAgent": IMITATION_NOTE, "FleetCellPickAgent": IMITATION_NOTE, "MLDRLCellAgent": META_NOTE}


def _register() -> None:
    known = set(list_agents())
    for name, (class_name, description) in AGENTS.items():
        if name not in known:
            register_agent(name, _factory(class_name), description=description)


_register()
