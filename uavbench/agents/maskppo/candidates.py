"""The agent's candidate cut: of the allowed cells, only the `k` of largest max-AoI (ties kept) may be picked.

Read from the "cells" observation (column `max_aoi`), so it is the same in training and acting and
knows only what the observation shows. The cut makes the oldest cell one of k choices instead of one
of ~100 (a policy that samples finds it k/100 times as often); random choice among the top 4-16 cells
scores like random (13,200-13,450 on paper-v0 test tasks 0-4, against 7,525 for always the oldest),
so the cut narrows the search without choosing for the learner (docs/agents.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...core.observe import CELL_FEATURES

__all__ = ["candidate_mask"]

_MAX_AOI = CELL_FEATURES.index("max_aoi")


def candidate_mask(obs: NDArray[np.float32], mask: NDArray[np.bool_], k: int) -> NDArray[np.bool_]:
    """(n, J) `mask` restricted to its k cells of largest max-AoI in `obs` (n, J, F); k <= 0: `mask` itself."""
    mask = np.asarray(mask, dtype=bool)
    if k <= 0:
        return mask
    score = np.where(mask, np.asarray(obs)[..., _MAX_AOI], -np.inf)
    kth = -np.partition(-score, min(k, score.shape[1]) - 1, axis=1)[:, min(k, score.shape[1]) - 1]
    return mask & (score >= kth[:, None])
