"""The scores of a finished cell (docs/protocol.md, "Scores") and the adaptation chunks of a tier."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...agents.evaluate import EvalResult
from .tiers import Tier

__all__ = ["chunk_bounds", "episode_rows", "score"]

def chunk_bounds(tier: Tier) -> list[int]:
    """Cumulative adaptation allowance at the end of each chunk (curve_points - 1 chunks)."""
    if tier.curve_points < 2 or tier.adapt_steps <= 0:
        return []
    n = tier.curve_points - 1
    return [round(c * tier.adapt_steps / n) for c in range(1, n + 1)]


def episode_rows(res: EvalResult) -> list[dict[str, Any]]:
    """The per-episode metrics of an evaluation, one dict per episode (the record's `episodes`)."""
    return [{"J": float(res.J[e]), "time_avg_aoi": float(res.time_avg_aoi[e]),
             "time_max_aoi": float(res.time_max_aoi[e]), "moves": int(res.moves[e]),
             "oob_moves": int(res.oob_moves[e]), "epochs": int(res.epochs[e])}
            for e in range(res.episodes)]


def score(final: EvalResult, curve: list[list[float]], adapt_steps: int, j_bound: float | None,
          j_random: float | None) -> dict[str, float | None]:
    """The metrics of a finished cell (docs/protocol.md, "Scores")."""
    j = final.mean("J")
    if len(curve) >= 2 and adapt_steps > 0:
        xs = np.array([p[0] for p in curve], dtype=float)
        ys = np.array([p[1] for p in curve], dtype=float)
        auc = float(np.sum((xs[1:] - xs[:-1]) * (ys[1:] + ys[:-1]) / 2.0) / adapt_steps)
    else:
        auc = float(curve[0][1]) if curve else j
    gap = (j - j_bound) / j_bound if j_bound is not None and j_bound > 0 else None
    normalized = None
    if j_random is not None and j_bound is not None and j_random - j_bound > 0:
        normalized = (j_random - j) / (j_random - j_bound)
    return {"J": j, "time_avg_aoi": final.mean("time_avg_aoi"), "time_max_aoi": final.mean("time_max_aoi"),
            "moves": final.mean("moves"), "oob_moves": final.mean("oob_moves"),
            "zero_shot_J": float(curve[0][1]) if curve else j, "adapt_auc": auc, "J_bound": j_bound, "gap": gap,
            "J_random": j_random, "normalized": normalized}

