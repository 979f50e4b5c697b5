"""`sb3-maskppo`: sb3-contrib's MaskablePPO on cell actions ("fly to cell") over the per-cell observation.

    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("sb3-maskppo", tier="smoke")     # its spec: uavbench/agents/specs/sb3-maskppo.toml

The design (observation, pointer policy, J-aligned macro reward, candidate cut) and its measured
curves: docs/agents.md, "Library learners on cell actions". Needs the learn extra (torch,
stable-baselines3, sb3-contrib); importing this package imports none of them.
"""

from __future__ import annotations

from typing import Any

__all__ = ["MaskPPOAgent"]


def __getattr__(name: str) -> Any:
    if name == "MaskPPOAgent":
        from .agent import MaskPPOAgent

        return MaskPPOAgent
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
