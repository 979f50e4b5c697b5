"""Grid geometry: cells, their centres, sensor-to-cell assignment, the hangar, the four moves.

The four moves are defined here once (`ACTION_NAMES`, `ACTION_DELTAS`, `ACTION_UP` ... `ACTION_RIGHT`,
`N_MOVES`): the env faces, the references and the learners read them from here. The UAV flies one cell
per move, so the number of moves between two cells is their L1 distance on the grid:
|col - col'| + |row - row'| (`manhattan`, `distance_matrix`). Every reference follows the same
shortest path rule (`step_toward`): first along x (left/right) until the column matches, then along y.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import SystemParams

__all__ = [
    "ACTION_NAMES",
    "ACTION_DELTAS",
    "ACTION_UP", "ACTION_DOWN", "ACTION_LEFT", "ACTION_RIGHT",
    "N_MOVES",
    "HANGAR_CELL",
    "cell_centres",
    "cell_of",
    "neighbour_table",
    "validate_positions",
    "manhattan", "distance_matrix", "step_toward", "in_area_action",
]

#: The paper's action order: 0 = up (+y), 1 = down (-y), 2 = left (-x), 3 = right (+x).
ACTION_NAMES: tuple[str, ...] = ("up", "down", "left", "right")
#: (d_col, d_row) of each action.
ACTION_DELTAS: NDArray[np.int64] = np.array([[0, 1], [0, -1], [-1, 0], [1, 0]], dtype=np.int64)
ACTION_UP, ACTION_DOWN, ACTION_LEFT, ACTION_RIGHT = range(len(ACTION_NAMES))
#: The number of moves: the size of the "step" action space.
N_MOVES: int = len(ACTION_NAMES)
#: The hangar is the centre of cell (0, 0), flat index 0.
HANGAR_CELL: int = 0


def cell_centres(params: SystemParams) -> NDArray[np.float64]:
    """(J, 2) centres of all cells, row-major from the lower-left corner: index = row * C + col."""
    c = params.cells_per_side
    col, row = np.meshgrid(np.arange(c), np.arange(c), indexing="xy")
    centres = np.stack([(col.ravel() + 0.5), (row.ravel() + 0.5)], axis=1)
    return centres * params.cell_side_m


def validate_positions(positions: ArrayLike, params: SystemParams, *, name: str = "sensor_positions") -> NDArray[np.float64]:
    """Check an (N, 2) array of sensor positions in metres; return it as float64."""
    try:
        arr = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an (N, 2) array of numbers in metres: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} holds no sensors: at least one is needed")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}[{i}] = {arr[i].tolist()} is not finite")
    outside = ((arr < 0.0) | (arr > params.area_side_m)).any(axis=1)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise ValueError(
            f"{name}[{i}] = {arr[i].tolist()} lies outside the area [0, {params.area_side_m}]^2 m "
            f"({int(outside.sum())} sensor(s) outside)"
        )
    return arr


def cell_of(positions: ArrayLike, params: SystemParams) -> NDArray[np.int64]:
    """Flat cell index of each position: (min(floor(x/l), C-1), min(floor(y/l), C-1))."""
    arr = np.asarray(positions, dtype=np.float64)
    c = params.cells_per_side
    col = np.minimum(np.floor(arr[..., 0] / params.cell_side_m).astype(np.int64), c - 1)
    row = np.minimum(np.floor(arr[..., 1] / params.cell_side_m).astype(np.int64), c - 1)
    return row * c + col


def neighbour_table(params: SystemParams) -> NDArray[np.int64]:
    """(J+1, 4) cell reached from each cell by each action; J (the dummy cell) when it leaves the area."""
    c = params.cells_per_side
    cells = np.arange(c * c)
    col = cells[:, None] % c + ACTION_DELTAS[None, :, 0]
    row = cells[:, None] // c + ACTION_DELTAS[None, :, 1]
    inside = (col >= 0) & (col < c) & (row >= 0) & (row < c)
    table = np.where(inside, row * c + col, c * c)
    return np.vstack([table, np.full((1, N_MOVES), c * c)]).astype(np.int64)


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
