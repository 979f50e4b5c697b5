"""Grid helpers the reference agents share: Manhattan distances and the x-then-y step rule.

The UAV flies one cell per move, so the number of moves between two cells is their L1 distance
on the grid: |col - col'| + |row - row'|. Every reference follows the same shortest path rule:
first along x (left/right) until the column matches, then along y (up/down).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ACTION_UP", "ACTION_DOWN", "ACTION_LEFT", "ACTION_RIGHT",
    "manhattan", "distance_matrix", "step_toward", "in_area_action",
]

ACTION_UP, ACTION_DOWN, ACTION_LEFT, ACTION_RIGHT = 0, 1, 2, 3


def manhattan(a: ArrayLike, b: ArrayLike, cells_per_side: int) -> NDArray[np.int64]:
    """Moves between flat cells `a` and `b` (broadcast): |dcol| + |drow|."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    c = cells_per_side
    return np.abs(a % c - b % c) + np.abs(a // c - b // c)


def distance_matrix(cells: ArrayLike, cells_per_side: int) -> NDArray[np.int64]:
    """(n, n) matrix of moves between the given flat cells."""
    cells = np.asarray(cells, dtype=np.int64)
    return manhattan(cells[:, None], cells[None, :], cells_per_side)


def step_toward(current: ArrayLike, target: ArrayLike, cells_per_side: int) -> NDArray[np.int64]:
    """The action of the x-then-y shortest path from `current` to `target` (broadcast).

    Right/left while the column differs, then up/down while the row differs. Where
    `current == target` the result is `in_area_action(current)` (leave the cell; coming back
    is the next step's business).
    """
    cur = np.asarray(current, dtype=np.int64)
    tgt = np.asarray(target, dtype=np.int64)
    c = cells_per_side
    dcol = tgt % c - cur % c
    drow = tgt // c - cur // c
    act = np.where(
        dcol > 0, ACTION_RIGHT,
        np.where(dcol < 0, ACTION_LEFT, np.where(drow > 0, ACTION_UP, np.where(drow < 0, ACTION_DOWN, -1))),
    )
    return np.where(act < 0, in_area_action(cur, c), act).astype(np.int64)


def in_area_action(current: ArrayLike, cells_per_side: int) -> NDArray[np.int64]:
    """The first of up, right, down, left that stays inside the area (for a 1x1 grid: up)."""
    cur = np.asarray(current, dtype=np.int64)
    c = cells_per_side
    col, row = cur % c, cur // c
    return np.where(
        row < c - 1, ACTION_UP,
        np.where(col < c - 1, ACTION_RIGHT, np.where(row > 0, ACTION_DOWN, np.where(col > 0, ACTION_LEFT, ACTION_UP))),
    ).astype(np.int64)
