"""Seeded sampling of discrete actions from logits, shared by the learned agents' act()."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["sample_from_logits"]


def sample_from_logits(logits: NDArray[np.floating], rng: np.random.Generator) -> NDArray[np.int64]:
    """One action per row of `logits` (..., n_actions), drawn from their softmax by the Gumbel-max trick."""
    gumbel = -np.log(-np.log(np.clip(rng.random(logits.shape), 1e-300, 1.0)))
    return (logits + gumbel).argmax(-1).astype(np.int64)
