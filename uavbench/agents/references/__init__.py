"""The non-learning references: one module each, none imports torch.

    random_agent.py  `RandomAgent`: uniform moves (the J_random of the normalised score)
    greedy.py        `GreedyMaxAoIAgent`: fly to the sensor with the largest AoI (the paper's heuristic)
    tour.py          `TourAgent`: a TSP cycle over the occupied cells (OR-Tools glue: `uavbench.tasks.tsp`)
    discovery.py     the v1 references on what is known: `StaleTourAgent`, `ReplanTourAgent`, `BeliefGreedyAgent`

docs/agents.md documents them. The names below load on first use (`uavbench.agents` re-exports them), so
that an agent's code fingerprint (`bench/protocol/code_hash.py`) covers only the module it runs.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["RandomAgent", "GreedyMaxAoIAgent", "TourAgent", "StaleTourAgent", "ReplanTourAgent", "BeliefGreedyAgent"]

_LAZY = {
    "RandomAgent": ".random_agent", "GreedyMaxAoIAgent": ".greedy", "TourAgent": ".tour",
    "StaleTourAgent": ".discovery", "ReplanTourAgent": ".discovery", "BeliefGreedyAgent": ".discovery",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
