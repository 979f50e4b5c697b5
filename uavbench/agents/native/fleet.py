"""The cell picker for a fleet of K UAVs: one `CellController` per UAV, plus what the others are doing.

Each UAV picks its next occupied cell as the single-UAV cell picker does, from its own grid
observation, with two more features per candidate cell (`FLEET_FEATURES`):

* claimed: 1 if another UAV of the fleet is flying to that cell (its current target);
* others_moves: moves from the nearest other UAV's destination (its target, else its cell) to the
  cell, over the grid side C (1 for K = 1: nobody else).

The targets are the fleet controller's own state (one agent drives all K UAVs, decentralised in
execution, sharing intentions); nothing privileged is read. Ready UAVs decide one after the
other (k = 0 .. K-1), so a UAV sees the choices made before it in the same epoch. One network
(parameters shared by the UAVs) scores the cells of every UAV.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...core.params import SystemParams
from .controllers import CELL_FEATURES, CellController
from .teachers import GreedyTeacher

__all__ = ["FLEET_FEATURES", "FleetCellController", "FleetGreedyTeacher"]

FLEET_FEATURES: tuple[str, ...] = (*CELL_FEATURES, "claimed", "others_moves")
_CLAIMED = len(CELL_FEATURES)


class FleetCellController:
    """K single-UAV cell controllers over observations (B, K, 6, C, C); moves (B, K)."""

    fleet = True
    obs_mode = "grid"

    def __init__(self, params: SystemParams, n_envs: int, n_uavs: int, max_candidates: int = 16) -> None:
        self.params = params
        self.n_envs = n_envs
        self.n_uavs = int(n_uavs)
        self.c = params.cells_per_side
        self.uavs = [CellController(params, n_envs, max_candidates) for _ in range(self.n_uavs)]

    def start(self, obs: NDArray[np.float32]) -> None:
        self.n_envs = obs.shape[0]
        for k, ctrl in enumerate(self.uavs):
            ctrl.start(obs[:, k])

    def observe(self, obs: NDArray[np.float32]) -> None:
        for k, ctrl in enumerate(self.uavs):
            ctrl.observe(obs[:, k])

    def needs_decision(self, k: int) -> NDArray[np.bool_]:
        return self.uavs[k].needs_decision()

    def _destinations(self, rows: NDArray[np.int64], k: int) -> NDArray[np.int64]:
        """(n, K - 1) where the other UAVs of each copy are headed: their target, else their cell."""
        out = [np.where(u.target[rows] >= 0, u.target[rows], u.position[rows])
               for j, u in enumerate(self.uavs) if j != k]
        return np.stack(out, axis=1) if out else np.zeros((len(rows), 0), dtype=np.int64)

    def inputs(self, obs: NDArray[np.float32], rows: NDArray[np.int64], k: int) -> dict[str, NDArray]:
        base = self.uavs[k].inputs(obs[:, k], rows)
        cand = self.uavs[k].slot_cells(rows)                                          # (n, P)
        targets = [u.target[rows] for j, u in enumerate(self.uavs) if j != k]
        claimed = np.zeros(cand.shape, dtype=np.float32)
        for t in targets:
            claimed = np.maximum(claimed, (cand == t[:, None]) & (t[:, None] >= 0))
        dest = self._destinations(rows, k)
        if dest.shape[1]:
            dr = np.abs(cand[:, :, None] // self.c - dest[:, None, :] // self.c)
            dc = np.abs(cand[:, :, None] % self.c - dest[:, None, :] % self.c)
            near = (dr + dc).min(axis=2).astype(np.float32) / self.c
        else:
            near = np.ones(cand.shape, dtype=np.float32)
        valid = base["valid"]
        extra = np.stack([claimed * valid, near * valid], axis=-1).astype(np.float32)
        out = dict(base)
        out["cells"] = np.concatenate([base["cells"], extra], axis=-1)
        return out

    def apply(self, rows: NDArray[np.int64], choice: NDArray[np.int64], k: int) -> None:
        self.uavs[k].apply(rows, choice)

    def moves(self) -> NDArray[np.int64]:
        return np.stack([u.moves() for u in self.uavs], axis=1)


class FleetGreedyTeacher(GreedyTeacher):
    """The greedy rule for a fleet: the largest max-AoI among the cells no other UAV is flying to
    (all of them when every candidate is claimed); ties to the fewest moves."""

    def label(self, inputs: dict[str, NDArray]) -> NDArray[np.int64]:
        features, valid = inputs["cells"], inputs["valid"]
        free = valid & (features[..., _CLAIMED] < 0.5)
        use = np.where(free.any(axis=1, keepdims=True), free, valid)
        return super().label({"cells": features, "valid": use})
