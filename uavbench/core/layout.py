"""A sensor layout compiled for the simulator: which sensors each cell holds, in upload order."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .channel import upload_time_s
from .grid import cell_centres, cell_of, validate_positions
from .params import SystemParams

__all__ = ["Layout", "compile_layout", "random_positions"]


@dataclass(frozen=True)
class Layout:
    """Everything the dynamics needs to know about one sensor map, precomputed once.

    Cells are indexed 0..J-1 row-major; index J is a dummy cell without sensors, the target of
    a move that would leave the area. Sensor index N is a dummy sensor (padding).
    """

    positions: NDArray[np.float64]      # (N, 2) metres
    sensor_cell: NDArray[np.int64]      # (N,) flat cell index of each sensor
    upload_time: NDArray[np.float64]    # (N,) xi of each sensor from its cell centre, s
    cell_sensors: NDArray[np.int64]     # (J+1, cmax) sensors of each cell in upload order, N = pad
    cell_done_offset: NDArray[np.float64]   # (J+1, cmax) sum of xi up to and incl. the slot, inf = pad
    cell_start_offset: NDArray[np.float64]  # (J+1, cmax) sum of xi before the slot, inf = pad
    cell_hover: NDArray[np.float64]     # (J+1,) hover time over each cell (0 when empty), s
    cell_count: NDArray[np.int64]       # (J+1,) number of sensors of each cell

    @property
    def n_sensors(self) -> int:
        return int(self.positions.shape[0])

    @property
    def max_per_cell(self) -> int:
        return int(self.cell_sensors.shape[1])

    @property
    def occupied_cells(self) -> NDArray[np.int64]:
        """Flat indices of the effective cells (ECPs), ascending."""
        return np.flatnonzero(self.cell_count[:-1] > 0)


def compile_layout(positions: ArrayLike, params: SystemParams, *, max_per_cell: int | None = None) -> Layout:
    """Validate `positions` (N, 2) in metres and precompute the per-cell upload schedule.

    Within a cell the sensors upload one after another in ascending sensor index (TDMA).
    `max_per_cell` pads the slot dimension so layouts of one batch share a shape.
    """
    pos = validate_positions(positions, params)
    n = pos.shape[0]
    n_cells = params.n_cells
    sensor_cell = cell_of(pos, params)
    centres = cell_centres(params)
    horizontal = np.linalg.norm(pos - centres[sensor_cell], axis=1)
    xi = upload_time_s(horizontal, params)

    count = np.bincount(sensor_cell, minlength=n_cells + 1).astype(np.int64)
    cmax = int(count.max())
    if max_per_cell is not None:
        if max_per_cell < cmax:
            raise ValueError(f"max_per_cell={max_per_cell} is smaller than the fullest cell ({cmax} sensors)")
        cmax = max_per_cell
    cell_sensors = np.full((n_cells + 1, cmax), n, dtype=np.int64)
    done = np.full((n_cells + 1, cmax), np.inf)
    start = np.full((n_cells + 1, cmax), np.inf)
    order = np.argsort(sensor_cell, kind="stable")  # ascending index within each cell
    slot = np.arange(n) - np.searchsorted(sensor_cell[order], sensor_cell[order], side="left")
    cells_sorted = sensor_cell[order]
    cell_sensors[cells_sorted, slot] = order
    xi_slots = np.zeros((n_cells + 1, cmax))
    xi_slots[cells_sorted, slot] = xi[order]
    cum = np.cumsum(xi_slots, axis=1)
    filled = cell_sensors < n
    done[filled] = cum[filled]
    start[filled] = (cum - xi_slots)[filled]
    hover = cum[:, -1].copy()
    hover[n_cells] = 0.0
    for arr in (pos, sensor_cell, xi, cell_sensors, done, start, hover, count):
        arr.setflags(write=False)
    return Layout(pos, sensor_cell, xi, cell_sensors, done, start, hover, count)


def random_positions(n_sensors: int, params: SystemParams, rng: np.random.Generator) -> NDArray[np.float64]:
    """N sensors uniformly at random over the area (the paper's placement)."""
    if isinstance(n_sensors, bool) or not isinstance(n_sensors, (int, np.integer)):
        raise TypeError(f"n_sensors must be an int, got {type(n_sensors).__name__} {n_sensors!r}")
    if n_sensors < 1:
        raise ValueError(f"n_sensors must be >= 1, got {n_sensors}")
    return rng.uniform(0.0, params.area_side_m, size=(int(n_sensors), 2))
