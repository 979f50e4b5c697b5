"""`sb3-maskppo`: sb3-contrib's MaskablePPO on cell actions ("fly to cell") over the per-cell observation.

    >>> import uavbench.agents.maskppo      # registers "sb3-maskppo" (imports no torch yet)
    >>> from uavbench.agents import make_agent
    >>> agent = make_agent("sb3-maskppo", tier="smoke")

The design (observation, pointer policy, J-aligned macro reward) and its measured curve: docs/agents.md,
"Library learners on cell actions". Needs the learn extra (torch, stable-baselines3, sb3-contrib).
"""

from __future__ import annotations

from typing import Any

from ..registry import list_agents, register_agent

__all__ = ["MaskPPOAgent", "make_maskppo"]


def make_maskppo(*, tier: str = "smoke", seed: int = 0, device: str = "cpu", threads: int | None = 1,
                 overrides: dict[str, Any] | None = None):
    """MaskablePPO (sb3-contrib) with a per-cell pointer policy, flying cell actions (single UAV)."""
    try:
        from .agent import MaskPPOAgent
    except ImportError as exc:
        raise ImportError(f"sb3-maskppo needs torch, stable-baselines3 and sb3-contrib: pip install 'uavbench[learn]' "
                          f"({exc})") from exc
    return MaskPPOAgent(tier=tier, seed=seed, device=device, threads=threads, overrides=overrides)


make_maskppo.max_uavs = 1  # type: ignore[attr-defined]  # read by the harness before building
make_maskppo.obs_mode = "cells"  # type: ignore[attr-defined]


def __getattr__(name: str) -> Any:
    if name == "MaskPPOAgent":
        from .agent import MaskPPOAgent

        return MaskPPOAgent
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


if "sb3-maskppo" not in list_agents():
    register_agent("sb3-maskppo", make_maskppo)
