"""The learned router (`router`): an attention encoder-decoder trained by POMO plans the sweep of the
occupied cells; the UAVs patrol it as the tour does (agent.py; docs/router.md).

    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("router", tier="quick")    # imports torch when it trains or plans

model.py holds the network, sweeps.py the maps and their symmetries, train.py POMO and the decoding.
"""

from __future__ import annotations

from typing import Any

_LAZY = {"RouterAgent": ".agent", "RouterNet": ".model", "RouterTrainConfig": ".train", "train_router": ".train",
         "decode_sweep": ".train"}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
