"""Generalised advantage estimation, once for every learner: time-major (T, B) data, one episode end mask.

    >>> adv, ret = gae(reward, value, last, gamma, lam, valid=valid, bootstrap=last_values)

Column b of the (T, B) arrays is one chain of steps in order (a copy's episode for MLDRL's rollouts; a copy's
or a UAV's decisions for the native trainer, episodes one after another). For every valid step t:

    next_t  = bootstrap[b]  where last[t] (the episode ends: 0 if it terminated, the value of the state
              after it if a budget truncated it), else value[t + 1]
    delta_t = reward_t + discount_t * next_t - value_t
    adv_t   = delta_t + (discount_t * lam) * (0 where last[t] else adv_{t+1})

`discount` is gamma (a number) or one discount per step (a semi-MDP: a decision of k moves discounts its
successor by gamma^k). The arithmetic runs in `value`'s dtype, the discounts (and discount * lam, formed in
float64) cast to it once; invalid steps (padding) get advantage 0 and return 0.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["gae", "time_major"]


def gae(reward: NDArray[np.floating], value: NDArray[np.floating], last: NDArray[np.bool_], discount: ArrayLike,
        lam: float, *, valid: NDArray[np.bool_] | None = None, bootstrap: ArrayLike = 0.0
        ) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
    """(advantages, returns = advantage + value) of every step of the (T, B) chains (see the module doc)."""
    dtype = value.dtype
    t_max, b = value.shape
    reward = reward.astype(dtype, copy=False)
    valid = np.ones((t_max, b), dtype=bool) if valid is None else valid
    disc64 = np.asarray(discount, dtype=np.float64)
    disc = disc64.astype(dtype)
    disc_lam = (disc64 * lam).astype(dtype)
    per_step = disc.ndim == 2
    boot = np.broadcast_to(np.asarray(bootstrap, dtype=dtype), (b,))
    adv = np.zeros((t_max, b), dtype=dtype)
    nxt_adv = np.zeros(b, dtype=dtype)
    for t in range(t_max - 1, -1, -1):
        v_next = np.where(last[t], boot, value[t + 1] if t + 1 < t_max else 0.0)
        d, dl = (disc[t], disc_lam[t]) if per_step else (disc, disc_lam)
        delta = reward[t] + d * v_next - value[t]
        a = delta + dl * np.where(last[t], 0.0, nxt_adv)
        adv[t] = np.where(valid[t], a, 0.0)
        nxt_adv = adv[t]
    return adv, adv + np.where(valid, value, 0.0).astype(dtype)


def time_major(chain: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64], int, int]:
    """(row, column, T, B) placing flat steps into (T, B) chains: steps of one `chain` id in one column, in
    their order; T the longest chain, B the number of chains."""
    n = len(chain)
    order = np.lexsort((np.arange(n), chain))
    ids, col_sorted, counts = np.unique(chain[order], return_inverse=True, return_counts=True)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    row, col = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    row[order] = np.arange(n) - starts[col_sorted]
    col[order] = col_sorted
    return row, col, int(counts.max()) if n else 0, len(ids)
