"""Observation builders over a `BatchedSim`: the paper's state vector and an image-like grid.

Both write float32 arrays of shape (B, K, ...) : one observation per UAV of every copy.

Paper mode (docs/model.md, Sec. III-A-1), per UAV k, length N + 2J + 1 + 2(K-1):
    [ AoI_i / T              for the N sensors            (>= 0)
      (c_j - p_k) / L        x then y, for the J cells     (in [-1, 1])
      max(T - t, 0) / T      remaining time                (in [0, 1])
      (p_k' - p_k) / L       x then y, for the other UAVs  (in [-1, 1], only when K > 1) ]
where p_k is the centre of the cell UAV k occupies at its next decision (for a busy UAV, the
cell it is flying to).

Grid mode, per UAV k, shape (6, C, C) indexed [channel, row (y), col (x)], row 0 at the bottom:
    0: mean AoI / T of the cell's sensors (0 for an empty cell)
    1: max AoI / T of the cell's sensors (0 for an empty cell)
    2: number of sensors in the cell
    3: 1 at the cell of this UAV
    4: number of other UAVs at each cell
    5: remaining time / T, everywhere
Its size does not depend on N, so one network can serve every sensor density.

Cells mode (for cell actions, "fly to cell"), per UAV k, shape (J, F): one row per cell (flat index
row * C + col, the cell action's index), the `CELL_FEATURES` columns:
    0 count      believed sensors in the cell * J / N     (1 = the mean density)
    1 sum_aoi    sum of their AoI / T * J / N              (what collecting it removes from avg AoI)
    2 max_aoi    max of their AoI / T
    3 max_share  max_aoi / the largest AoI of all believed-placed sensors (1 where the oldest is)
    4 dist       Manhattan distance in cells from UAV k / (2 (C - 1))
    5 dx, 6 dy   (col, row) of the cell minus UAV k's / (C - 1)
    7 own        1 at UAV k's cell
    8 others     other UAVs at (or ending their move in) the cell
    9 nearest    Manhattan distance of the nearest other UAV / (2 (C - 1)); 1 when K = 1
   10 remaining  max(T - t, 0) / T, every row
   11 reach      min(1, flight time to the cell / remaining time)
   12 path_aoi   sum_aoi of every cell the x-then-y flight to the cell enters, itself included (what it collects)
   13 rank       1 - (cells of larger max_aoi) / J: 1 at the cell of the oldest sensor
A per-cell model (one shared MLP per row, one logit per cell) reads it as a set, whatever C.
Like the grid's channels 0-2, columns 0-3 come from the belief, never the true map under "discover".
Channels 0-2 show the *belief* (core/belief.py): under full information (v0) that is the true
map; under the "discover" model (v1) a sensor counts in the cell the belief puts it in (its prior
cell until a UAV senses otherwise) and a lost sensor (location unknown) counts in no cell. The
paper observation holds no positions, so it is the same under both models.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .channel import upload_time_s
from .dynamics import BatchedSim
from .grid import cell_centres

__all__ = ["OBS_MODES", "GRID_CHANNELS", "CELL_FEATURES", "CellObserver", "paper_obs_size", "aoi_obs_high", "PaperObserver", "GridObserver", "make_observer",
           "grid_obs_of_cells"]

OBS_MODES: tuple[str, ...] = ("paper", "grid", "cells")
GRID_CHANNELS: tuple[str, ...] = ("mean_aoi", "max_aoi", "sensor_count", "self", "others", "remaining_time")
CELL_FEATURES: tuple[str, ...] = ("count", "sum_aoi", "max_aoi", "max_share", "dist", "dx", "dy", "own", "others",
                                  "nearest", "remaining", "reach", "path_aoi", "rank")


def paper_obs_size(n_sensors: int, n_cells: int, n_uavs: int) -> int:
    """Length of the paper observation vector."""
    return n_sensors + 2 * n_cells + 1 + 2 * (n_uavs - 1)


def aoi_obs_high(sim: BatchedSim) -> float:
    """Upper bound of AoI / T: no AoI exceeds the clock, which stops at most one move past T."""
    p = sim.params
    corner = upload_time_s(np.hypot(p.cell_side_m / 2, p.cell_side_m / 2), p)
    longest_move = p.move_time_s + sim.n_sensors * float(corner) * 1.01
    return float(np.float32(1.0 + longest_move / p.horizon_s) * np.float32(1.0001))


@njit(cache=True, nogil=True)
def _write_paper_obs(t, gen_time, uav_cell, offsets, centres, horizon, out):
    n_envs, n_uavs, size = out.shape
    n_sensors = gen_time.shape[1] - 1
    width = offsets.shape[1]
    inv_t = 1.0 / horizon
    base = n_sensors + width
    for b in range(n_envs):
        remaining = max(horizon - t[b], 0.0) * inv_t
        for k in range(n_uavs):
            row = out[b, k]
            for i in range(n_sensors):
                row[i] = (t[b] - gen_time[b, i]) * inv_t
            cell = uav_cell[b, k]
            for j in range(width):
                row[n_sensors + j] = offsets[cell, j]
            row[base] = remaining
            slot = base + 1
            for other in range(n_uavs):
                if other != k:
                    row[slot] = centres[uav_cell[b, other], 0] - centres[cell, 0]
                    row[slot + 1] = centres[uav_cell[b, other], 1] - centres[cell, 1]
                    slot += 2


class PaperObserver:
    """Writes the paper observation of every UAV of every copy into a reused buffer."""

    def __init__(self, sim: BatchedSim) -> None:
        self.sim = sim
        p = sim.params
        b, k, n, j = sim.n_envs, sim.n_uavs, sim.n_sensors, sim.n_cells
        self.size = paper_obs_size(n, j, k)
        self.shape = (self.size,)
        self.high_aoi = aoi_obs_high(sim)
        centres = cell_centres(p)
        # offsets[c] = (centres - centre of c) / L, flattened x,y per cell: (J, 2J)
        self._offsets = ((centres[None, :, :] - centres[:, None, :]) / p.area_side_m).reshape(j, 2 * j).astype(np.float32)
        self._centres = (centres / p.area_side_m).astype(np.float32)
        self._buf = np.zeros((b, k, self.size), dtype=np.float32)

    def low_high(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        sim = self.sim
        n, j = sim.n_sensors, sim.n_cells
        low = np.full(self.size, -1.0, dtype=np.float32)
        high = np.ones(self.size, dtype=np.float32)
        low[:n] = 0.0
        high[:n] = self.high_aoi
        low[n + 2 * j] = 0.0
        return low, high

    def __call__(self) -> NDArray[np.float32]:
        sim = self.sim
        _write_paper_obs(sim.t, sim.gen_time, sim.uav_cell, self._offsets, self._centres, sim.params.horizon_s, self._buf)
        return self._buf


class GridObserver:
    """Writes the (6, C, C) grid observation of every UAV of every copy into a reused buffer."""

    def __init__(self, sim: BatchedSim) -> None:
        self.sim = sim
        c = sim.cells_per_side
        b, k = sim.n_envs, sim.n_uavs
        self.shape = (len(GRID_CHANNELS), c, c)
        self.high_aoi = aoi_obs_high(sim)
        self._buf = np.zeros((b, k) + self.shape, dtype=np.float32)
        self._count = sim.cell_count[:, :-1].astype(np.float32)                     # (B, J)

    def low_high(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        low = np.zeros(self.shape, dtype=np.float32)
        high = np.ones(self.shape, dtype=np.float32)
        high[0:2] = self.high_aoi
        high[2] = float(self.sim.n_sensors)
        high[4] = float(max(self.sim.n_uavs - 1, 0)) or 1.0
        return low, high

    def __call__(self) -> NDArray[np.float32]:
        sim = self.sim
        out = self._buf.reshape(sim.n_envs, sim.n_uavs, len(GRID_CHANNELS), sim.n_cells)
        if sim.belief.full:
            _write_grid_obs(sim.t, sim.gen_time, sim.cell_sensors, self._count, sim.uav_cell, sim.params.horizon_s, out)
        else:
            _write_grid_obs_belief(sim.t, sim.gen_time, sim.belief.cell, sim.uav_cell, sim.params.horizon_s, out)
        return self._buf


@njit(cache=True, nogil=True)
def _fill_copy(out, b, total, top, count, remaining, uav_cell):
    """Write copy b's channels from its per-cell AoI sums, maxima and sensor counts (J,)."""
    n_uavs, n_cells = out.shape[1], out.shape[3]
    for j in range(n_cells):
        mean = total[j] / max(count[j], 1.0)
        for k in range(n_uavs):
            out[b, k, 0, j] = mean
            out[b, k, 1, j] = top[j]
            out[b, k, 2, j] = count[j]
            out[b, k, 3, j] = 0.0
            out[b, k, 4, j] = 0.0
            out[b, k, 5, j] = remaining
    for k in range(n_uavs):
        out[b, k, 3, uav_cell[b, k]] = 1.0
        for other in range(n_uavs):
            if other != k:
                out[b, k, 4, uav_cell[b, other]] += 1.0


@njit(cache=True, nogil=True)
def _write_grid_obs(t, gen_time, cell_sensors, count, uav_cell, horizon, out):
    """Fill out (B, K, 6, J): the grid channels of the module doc, cell by cell, from the true map."""
    n_envs, n_cells = out.shape[0], out.shape[3]
    cmax = cell_sensors.shape[2]
    inv_t = 1.0 / horizon
    total = np.zeros(n_cells)
    top = np.zeros(n_cells)
    for b in range(n_envs):
        for j in range(n_cells):
            total[j] = 0.0
            top[j] = 0.0
            for s in range(cmax):
                g = gen_time[b, cell_sensors[b, j, s]]
                if np.isfinite(g):
                    age = (t[b] - g) * inv_t
                    total[j] += age
                    if age > top[j]:
                        top[j] = age
        _fill_copy(out, b, total, top, count[b], max(horizon - t[b], 0.0) * inv_t, uav_cell)


@njit(cache=True, nogil=True)
def _write_grid_obs_belief(t, gen_time, belief_cell, uav_cell, horizon, out):
    """Fill out (B, K, 6, J) as `_write_grid_obs`, each sensor counted in its believed cell (none when lost)."""
    n_envs, n_cells = out.shape[0], out.shape[3]
    inv_t = 1.0 / horizon
    total = np.zeros(n_cells)
    top = np.zeros(n_cells)
    count = np.zeros(n_cells)
    for b in range(n_envs):
        _believed_cell_ages(b, t, gen_time, belief_cell, inv_t, total, top, count)
        _fill_copy(out, b, total, top, count, max(horizon - t[b], 0.0) * inv_t, uav_cell)


@njit(cache=True, nogil=True)
def _believed_cell_ages(b, t, gen_time, belief_cell, inv_t, total, top, count):
    """Copy `b`'s AoI (in horizons) per believed cell: `total`, `top` (largest) and `count` of its sensors,
    overwritten; returns the largest AoI of all. Lost sensors (cell J) count nowhere."""
    n_cells = total.shape[0]
    total[:] = 0.0
    top[:] = 0.0
    count[:] = 0.0
    oldest = 0.0
    for i in range(belief_cell.shape[1]):
        j = belief_cell[b, i]
        if j < n_cells:
            age = (t[b] - gen_time[b, i]) * inv_t
            total[j] += age
            count[j] += 1.0
            if age > top[j]:
                top[j] = age
            if age > oldest:
                oldest = age
    return oldest


class CellObserver:
    """Writes the (J, F) per-cell feature table of every UAV of every copy (module doc) into a reused buffer."""

    def __init__(self, sim: BatchedSim) -> None:
        self.sim = sim
        self.shape = (sim.n_cells, len(CELL_FEATURES))
        self.high_aoi = aoi_obs_high(sim)
        self._buf = np.zeros((sim.n_envs, sim.n_uavs) + self.shape, dtype=np.float32)

    def low_high(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        sim = self.sim
        j, n = sim.n_cells, max(sim.n_sensors, 1)
        low = np.zeros(self.shape, dtype=np.float32)
        high = np.ones(self.shape, dtype=np.float32)
        low[:, 5:7] = -1.0
        high[:, 0] = j * sim.n_sensors / n
        high[:, 1] = j * self.high_aoi
        high[:, 2] = self.high_aoi
        high[:, 8] = float(max(sim.n_uavs - 1, 1))
        high[:, 12] = j * self.high_aoi
        return low, high

    def __call__(self) -> NDArray[np.float32]:
        sim = self.sim
        p = sim.params
        _write_cell_obs(sim.t, sim.gen_time, sim.belief.cell, sim.uav_cell, float(p.horizon_s), float(p.move_time_s),
                        sim.cells_per_side, self._buf)
        return self._buf


@njit(cache=True, nogil=True)
def _write_cell_obs(t, gen_time, belief_cell, uav_cell, horizon, move_time, c, out):
    """Fill out (B, K, J, F) with the per-cell features of the module doc, each sensor in its believed cell."""
    n_envs, n_uavs, n_cells = out.shape[0], out.shape[1], out.shape[2]
    n_sensors = belief_cell.shape[1]
    inv_t = 1.0 / horizon
    density = n_cells / max(n_sensors, 1)
    span = max(c - 1, 1)
    total = np.zeros(n_cells)
    top = np.zeros(n_cells)
    count = np.zeros(n_cells)
    for b in range(n_envs):
        oldest = _believed_cell_ages(b, t, gen_time, belief_cell, inv_t, total, top, count)
        left = max(horizon - t[b], 0.0)
        for k in range(n_uavs):
            uc, ur = uav_cell[b, k] % c, uav_cell[b, k] // c
            for j in range(n_cells):
                col, row = j % c, j // c
                cells = abs(col - uc) + abs(row - ur)
                f = out[b, k, j]
                f[0] = count[j] * density
                f[1] = total[j] * density
                f[2] = top[j]
                f[3] = top[j] / oldest if oldest > 0.0 else 0.0
                f[4] = cells / (2.0 * span)
                f[5] = (col - uc) / span
                f[6] = (row - ur) / span
                f[7] = 1.0 if j == uav_cell[b, k] else 0.0
                others = 0.0
                nearest = 2 * span
                for o in range(n_uavs):
                    if o != k:
                        oc, orow = uav_cell[b, o] % c, uav_cell[b, o] // c
                        d = abs(col - oc) + abs(row - orow)
                        if d == 0:
                            others += 1.0
                        if d < nearest:
                            nearest = d
                f[8] = others
                f[9] = nearest / (2.0 * span)
                f[10] = left * inv_t
                f[11] = min(1.0, cells * move_time / left) if left > 0.0 else 1.0
                gain = 0.0                                   # the x-then-y path: columns first, then rows
                step = 1 if col > uc else -1
                for x in range(uc + step, col + step, step) if col != uc else range(0):
                    gain += total[ur * c + x]
                step = 1 if row > ur else -1
                for y in range(ur + step, row + step, step) if row != ur else range(0):
                    gain += total[y * c + col]
                f[12] = gain * density
                larger = 0
                for o in range(n_cells):
                    if top[o] > top[j]:
                        larger += 1
                f[13] = 1.0 - larger / n_cells


def grid_obs_of_cells(t: NDArray[np.float64], gen_time: NDArray[np.float64], sensor_cell: NDArray[np.int64],
                      uav_cell: NDArray[np.int64], params) -> NDArray[np.float32]:
    """The (B, K, 6, C, C) grid observation with each sensor counted in `sensor_cell` (B, N; J: nowhere): what
    an agent that remembers a map of its own sees, built as the env's own observation is."""
    b, k = uav_cell.shape
    c = params.cells_per_side
    out = np.zeros((b, k, len(GRID_CHANNELS), c * c), dtype=np.float32)
    _write_grid_obs_belief(np.ascontiguousarray(t, dtype=np.float64), np.ascontiguousarray(gen_time, dtype=np.float64),
                           np.ascontiguousarray(sensor_cell, dtype=np.int64), np.ascontiguousarray(uav_cell),
                           float(params.horizon_s), out)
    return out.reshape(b, k, len(GRID_CHANNELS), c, c)


def make_observer(sim: BatchedSim, mode: str) -> PaperObserver | GridObserver | CellObserver:
    """The observation builder of `mode` ("paper", "grid" or "cells") over `sim`."""
    if mode == "paper":
        return PaperObserver(sim)
    if mode == "grid":
        return GridObserver(sim)
    if mode == "cells":
        return CellObserver(sim)
    raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {mode!r}")
