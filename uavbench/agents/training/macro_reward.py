"""A J-aligned reward per macro step (cell actions): the weighted AoI a flight removed, times the time left.

J averages `eps1 avg_aoi + eps2 max_aoi` over the decision epochs; between receptions both grow with
slope 1, so a flight from t0 to t1 that removed `drop = eps1 (avg0 + dt - avg1) + eps2 (max0 + dt - max1)`
lowers every later epoch's cost by it: J falls in proportion to `drop * (T - t1)`. The reward
`drop / (eps1 + eps2) * (T - t1) / T / 10 s` therefore sums over an episode to -J up to an affine map
(exact up to the epoch count and to crediting a flight's receptions at its end, at most one flight of
2 (C - 1) moves early). The eq. 14 reward of a flight is nearly flat once the AoI is large
(docs/model.md): the per-step `aoi_drop` training reward, read per flight.

`MacroCost` is the exact decomposition instead: minus the sum of `eps1 avg_aoi + eps2 max_aoi` over
the epochs of the flight (the vector env's `objective_sum`, J's numerator), so an episode's rewards
sum to `-m J` (m, the epoch count, nearly constant). Its immediate part penalises a flight by the
time it takes at the current AoI level (short flights), where the drop reward pays for what a
flight collects (long ones); measured with the pointer policy: docs/agents.md.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from ...core.params import SystemParams

__all__ = ["MacroAoIDrop", "MacroCost", "MACRO_REWARDS", "make_macro_reward"]

#: "cost": minus the J cost of the flight's epochs (exact); "drop": the time-weighted AoI drop (shaped).
MACRO_REWARDS: tuple[str, ...] = ("cost", "drop")

_SCALE_S = 10.0


class MacroAoIDrop:
    """The reward of every copy's macro step from the vector env's infos (t, avg_aoi, max_aoi); stateful per copy."""

    def __init__(self, params: SystemParams, n_envs: int) -> None:
        self.params = params
        self._w1, self._w2 = float(params.weight_avg_aoi), float(params.weight_max_aoi)
        self._t = np.zeros(n_envs)
        self._avg = np.zeros(n_envs)
        self._max = np.zeros(n_envs)

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Episode start of the copies in `mask` (all by default): t = 0, every AoI zero."""
        m = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self._t[m] = 0.0
        self._avg[m] = 0.0
        self._max[m] = 0.0

    def __call__(self, info: Mapping[str, Any], terminated: NDArray[np.bool_]) -> NDArray[np.float32]:
        """The reward of this macro step; copies that terminated start over (autoreset in the same step)."""
        t = np.asarray(info["t"], dtype=np.float64)
        avg = np.asarray(info["avg_aoi"], dtype=np.float64)
        mx = np.asarray(info["max_aoi"], dtype=np.float64)
        dt = t - self._t
        w1, w2 = self._w1, self._w2
        drop = np.maximum(w1 * (self._avg + dt - avg) + w2 * (self._max + dt - mx), 0.0)
        horizon = self.params.horizon_s
        reward = drop / (w1 + w2) * np.clip(horizon - t, 0.0, None) / horizon / _SCALE_S
        self._t, self._avg, self._max = t.copy(), avg.copy(), mx.copy()
        self.reset(np.asarray(terminated, dtype=bool))
        return reward.astype(np.float32)


class MacroCost:
    """Minus the J cost of each macro step's epochs, scaled: episode sum = -10 m J / ((eps1 + eps2) T max_decisions)."""

    def __init__(self, params: SystemParams, n_envs: int) -> None:
        self._scale = 10.0 / ((params.weight_avg_aoi + params.weight_max_aoi) * params.horizon_s * params.max_decisions)
        self._sum = np.zeros(n_envs)

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Episode start of the copies in `mask` (all by default)."""
        self._sum[slice(None) if mask is None else np.asarray(mask, dtype=bool)] = 0.0

    def __call__(self, info: Mapping[str, Any], terminated: NDArray[np.bool_]) -> NDArray[np.float32]:
        total = np.asarray(info["objective_sum"], dtype=np.float64)
        reward = -(total - self._sum) * self._scale
        self._sum = total.copy()
        self.reset(np.asarray(terminated, dtype=bool))
        return reward.astype(np.float32)


def make_macro_reward(name: str, params: SystemParams, n_envs: int) -> MacroAoIDrop | MacroCost:
    """The macro reward `name` ("cost" or "drop") for `n_envs` copies."""
    if name == "cost":
        return MacroCost(params, n_envs)
    if name == "drop":
        return MacroAoIDrop(params, n_envs)
    raise ValueError(f"reward must be one of {MACRO_REWARDS}, got {name!r}")
