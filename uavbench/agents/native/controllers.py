"""Controllers: how a policy's choices become the UAV's moves, and what the policy sees when it chooses.

A controller sits between the simulator and a policy network. At every simulator step it says
which copies take a decision now (`needs_decision`), turns their observations into the
network's inputs (`inputs`: numpy arrays, one row per deciding copy, plus a `valid` mask of the
choices), records the choices (`apply`) and emits one primitive move per copy (`moves`).

* `MoveController`: every step is a decision among the four moves (the paper's MDP); moves
  that would leave the area are masked out (they only cost time and the penalty).
* `CellController`: a decision picks the next occupied cell to fly to (a semi-MDP "option");
  the UAV then flies there by the x-then-y shortest path, collecting every cell it enters, and
  decides again on arrival. Far fewer decisions per episode, each one about *where* to go.

Both read observations only (the grid or the paper observation), never the simulator's state.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ...core.grid import N_MOVES, neighbour_table, step_toward
from ...core.params import SystemParams

__all__ = ["Controller", "MoveController", "CellController", "CELL_FEATURES", "cell_features"]

#: Names of the per-candidate features a `CellController` hands its network (last axis of "cells").
CELL_FEATURES: tuple[str, ...] = (
    "max_aoi", "mean_aoi", "max_aoi_rel", "aoi_share", "count_share", "distance", "flight_share",
    "dx", "dy", "remaining_time", "aoi_rank", "path_share",
)


class Controller(Protocol):
    """What the rollout and the agent need of a controller (see the module doc)."""

    obs_mode: str
    n_choices: int

    def start(self, obs: NDArray[np.float32]) -> None: ...

    def observe(self, obs: NDArray[np.float32]) -> None: ...

    def needs_decision(self) -> NDArray[np.bool_]: ...

    def inputs(self, obs: NDArray[np.float32], rows: NDArray[np.int64]) -> dict[str, NDArray]: ...

    def apply(self, rows: NDArray[np.int64], choice: NDArray[np.int64]) -> None: ...

    def moves(self) -> NDArray[np.int64]: ...


class MoveController:
    """One decision per step among up, down, left, right; out-of-area moves masked (paper observation).

    The UAV's cell is read from the observation: the cell whose centre offset is zero.
    """

    obs_mode = "paper"
    n_choices = N_MOVES

    def __init__(self, params: SystemParams, n_envs: int) -> None:
        self.n_cells = params.n_cells
        self.n_envs = n_envs
        self.cell = np.zeros(n_envs, dtype=np.int64)
        self.choice = np.zeros(n_envs, dtype=np.int64)
        inside = neighbour_table(params)[: params.n_cells] < params.n_cells      # (J, 4)
        inside[~inside.any(axis=1)] = True  # a 1 x 1 grid: no move stays, none is masked
        self._inside = inside

    def start(self, obs: NDArray[np.float32]) -> None:
        self.observe(obs)

    def observe(self, obs: NDArray[np.float32]) -> None:
        """Read each copy's cell from its paper observation (B, N + 2J + 1)."""
        j = self.n_cells
        n = obs.shape[1] - 2 * j - 1
        offsets = obs[:, n:n + 2 * j].reshape(len(obs), j, 2)
        self.cell = np.abs(offsets).sum(axis=2).argmin(axis=1).astype(np.int64)

    def needs_decision(self) -> NDArray[np.bool_]:
        return np.ones(self.n_envs, dtype=bool)

    def valid_moves(self, cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        """(n, 4) the moves that stay in the area from each cell (`core.grid.neighbour_table`)."""
        return self._inside[cells]

    def inputs(self, obs: NDArray[np.float32], rows: NDArray[np.int64]) -> dict[str, NDArray]:
        return {"obs": np.ascontiguousarray(obs[rows]), "valid": self.valid_moves(self.cell[rows])}

    def apply(self, rows: NDArray[np.int64], choice: NDArray[np.int64]) -> None:
        self.choice[rows] = choice

    def moves(self) -> NDArray[np.int64]:
        return self.choice.copy()


def cell_features(grid: NDArray[np.float32], candidates: NDArray[np.int64], valid: NDArray[np.bool_],
                  position: NDArray[np.int64], params: SystemParams) -> NDArray[np.float32]:
    """(n, P, F) features of each candidate cell (`CELL_FEATURES`), from grid observations (n, 6, C, C).

    `candidates` (n, P): flat cells (padding entries anything, `valid` False); `position` (n,):
    the UAV's flat cell. Distances are moves (L1 on the grid) over C; a target in the UAV's own
    cell counts 2 moves (it must leave and come back).
    """
    n = grid.shape[0]
    c = params.cells_per_side
    flat = grid.reshape(n, grid.shape[1], -1)
    cand = np.where(valid, candidates, 0)
    mean = np.take_along_axis(flat[:, 0], cand, axis=1)
    mx = np.take_along_axis(flat[:, 1], cand, axis=1)
    count = np.take_along_axis(flat[:, 2], cand, axis=1)
    remaining = flat[:, 5, 0]
    mean = np.where(valid, mean, 0.0)
    mx = np.where(valid, mx, 0.0)
    count = np.where(valid, count, 0.0)
    dcol = (cand % c - (position % c)[:, None]).astype(np.float32)
    drow = (cand // c - (position // c)[:, None]).astype(np.float32)
    moves = np.abs(dcol) + np.abs(drow)
    moves = np.where(moves == 0, 2.0, moves)
    weighted = count * mean
    out = np.empty((n, cand.shape[1], len(CELL_FEATURES)), dtype=np.float32)
    out[..., 0] = mx
    out[..., 1] = mean
    out[..., 2] = mx / np.maximum(mx.max(axis=1, keepdims=True), 1e-6)
    out[..., 3] = weighted / np.maximum(weighted.sum(axis=1, keepdims=True), 1e-6)
    out[..., 4] = count / np.maximum(count.sum(axis=1, keepdims=True), 1.0)
    out[..., 5] = moves / c
    flight = moves * (params.move_time_s / params.horizon_s)
    out[..., 6] = np.minimum(flight / np.maximum(remaining, 1e-3)[:, None], 2.0)
    out[..., 7] = dcol / c
    out[..., 8] = drow / c
    out[..., 9] = remaining[:, None]
    # rank of the cell's max-AoI among the valid candidates (0: the largest; ties share the lower
    # rank's order by fewer moves), over the number of candidates
    key = np.where(valid, -mx.astype(np.float64) + 1e-7 * moves, np.inf)
    rank = np.empty_like(key)
    np.put_along_axis(rank, np.argsort(key, axis=1, kind="stable"), np.arange(key.shape[1], dtype=np.float64)[None, :]
                      .repeat(n, 0), axis=1)
    out[..., 10] = rank / max(key.shape[1], 1)
    out[..., 11] = _path_aoi(flat[:, 0] * flat[:, 2], position, cand, c) / np.maximum(
        weighted.sum(axis=1, keepdims=True), 1e-6)
    out[~valid] = 0.0
    return out


def _path_aoi(weighted: NDArray[np.float32], position: NDArray[np.int64], target: NDArray[np.int64],
              c: int) -> NDArray[np.float64]:
    """(n, P) sum of count x mean AoI over the cells the x-then-y path from `position` to each target
    passes before the target (the cells it collects on the way), by prefix sums along rows and columns."""
    n = weighted.shape[0]
    grid = weighted.reshape(n, c, c).astype(np.float64)                      # [row, col]
    along_row = np.zeros((n, c, c + 1))
    along_row[:, :, 1:] = np.cumsum(grid, axis=2)                            # sum of cols < k in a row
    along_col = np.zeros((n, c + 1, c))
    along_col[:, 1:, :] = np.cumsum(grid, axis=1)                            # sum of rows < k in a col
    rows = np.arange(n)[:, None]
    pr, pc = (position // c)[:, None], (position % c)[:, None]
    tr, tc = target // c, target % c
    row_seg = np.where(tc > pc, along_row[rows, pr, tc + 1] - along_row[rows, pr, pc + 1],
                       along_row[rows, pr, pc] - along_row[rows, pr, tc])
    col_seg = np.where(tr > pr, along_col[rows, tr + 1, tc] - along_col[rows, pr + 1, tc],
                       along_col[rows, pr, tc] - along_col[rows, tr, tc])
    return row_seg + col_seg - grid[rows, tr, tc]


class CellController:
    """A decision picks the next occupied cell (from the grid observation's sensor counts); moves follow.

    Candidates are the occupied cells of each copy, read from the first observation of an
    episode (channel 2, sensor counts; constant during an episode). The UAV's own cell is not a
    candidate unless it is the only occupied one. Of these, the network scores the
    `max_candidates` of largest max-AoI (ties: nearest first): the cells visited longest ago,
    among which the next cell of a good cyclic tour is; the cost of a decision then does not
    grow with the number of sensors. Decisions are taken on arrival at the target.
    """

    obs_mode = "grid"

    def __init__(self, params: SystemParams, n_envs: int, max_candidates: int = 32) -> None:
        self.params = params
        self.c = params.cells_per_side
        self.n_envs = n_envs
        self.n_choices = params.n_cells
        self.max_candidates = int(max_candidates)
        self._slot_cells = np.zeros((n_envs, 1), dtype=np.int64)
        self.successor: NDArray[np.int64] | None = None
        """(B, J) a teacher's next cell from each cell (set by `teachers.TourTeacher`); None: no labels."""
        self.candidates = np.zeros((n_envs, 1), dtype=np.int64)
        self.cand_valid = np.zeros((n_envs, 1), dtype=bool)
        self.position = np.zeros(n_envs, dtype=np.int64)
        self.target = np.full(n_envs, -1, dtype=np.int64)

    def start(self, obs: NDArray[np.float32]) -> None:
        """Read the occupied cells of every copy from its first observation (B, 6, C, C)."""
        b = obs.shape[0]
        occupied = obs[:, 2].reshape(b, -1) > 0
        width = max(int(occupied.sum(axis=1).max()), 1)
        order = np.argsort(~occupied, axis=1, kind="stable")[:, :width]
        self.candidates = order.astype(np.int64)
        self.cand_valid = np.take_along_axis(occupied, order, axis=1)
        self.target = np.full(b, -1, dtype=np.int64)
        self.n_envs = b
        self.observe(obs)

    def observe(self, obs: NDArray[np.float32]) -> None:
        """Read each copy's cell from its observation (channel 3); a UAV over its target has arrived."""
        self.position = obs[:, 3].reshape(len(obs), -1).argmax(axis=1).astype(np.int64)

    def needs_decision(self) -> NDArray[np.bool_]:
        return (self.target < 0) | (self.position == self.target)

    def inputs(self, obs: NDArray[np.float32], rows: NDArray[np.int64]) -> dict[str, NDArray]:
        pos = self.position[rows]
        cand = self.candidates[rows]
        valid = self.cand_valid[rows].copy()
        own = (cand == pos[:, None]) & valid
        lone = valid.sum(axis=1) <= 1
        valid &= ~own | lone[:, None]
        feats = cell_features(obs[rows], cand, valid, pos, self.params)
        if cand.shape[1] > self.max_candidates:
            key = np.where(valid, -feats[..., 0].astype(np.float64) + 1e-7 * feats[..., 5], np.inf)
            keep = np.argsort(key, axis=1, kind="stable")[:, : self.max_candidates]
            cand = np.take_along_axis(cand, keep, axis=1)
            valid = np.take_along_axis(valid, keep, axis=1)
            feats = np.take_along_axis(feats, keep[..., None], axis=1)
            # the shares and the relative max-AoI stay relative to all cells, as computed above
        if self._slot_cells.shape != (self.n_envs, cand.shape[1]):
            self._slot_cells = np.zeros((self.n_envs, cand.shape[1]), dtype=np.int64)
        self._slot_cells[rows] = cand
        out = {"cells": feats, "valid": valid}
        if self.successor is not None:  # the teacher's choice as a slot, -1 when not among the candidates
            goal = self.successor[rows, pos]
            hit = (cand == goal[:, None]) & valid
            out["label"] = np.where(hit.any(axis=1), hit.argmax(axis=1), -1).astype(np.int64)
        return out

    def slot_cells(self, rows: NDArray[np.int64]) -> NDArray[np.int64]:
        """(n, P) the cell of each candidate slot of the last `inputs` of these copies."""
        return self._slot_cells[rows]

    def apply(self, rows: NDArray[np.int64], choice: NDArray[np.int64]) -> None:
        self.target[rows] = self._slot_cells[rows, choice]

    def moves(self) -> NDArray[np.int64]:
        """The x-then-y step toward each target (a target in the own cell: leave it first)."""
        return step_toward(self.position, np.where(self.target >= 0, self.target, self.position), self.c)
