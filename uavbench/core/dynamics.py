"""The state of B environments x K UAVs, and the step of MODEL.md's dynamics over all of them.

Every face of the simulator (PettingZoo, Gymnasium, the vector env) steps this class. The
state is a set of NumPy arrays; `step` advances every environment to its next decision epoch,
the end of the earliest move in progress, applying every packet received on the way and
integrating the average and maximum AoI exactly over the elapsed time (`kernel.step_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .grid import HANGAR_CELL, neighbour_table
from .kernel import step_kernel
from .layout import Layout, compile_layout
from .params import SystemParams

__all__ = ["BatchedSim", "StepResult"]


@dataclass
class StepResult:
    """What one batched step returns; arrays are views into buffers reused by the next step."""

    reward: NDArray[np.float64]        # (B, K) reward of each UAV (0 for a UAV still busy)
    terminated: NDArray[np.bool_]      # (B,) the epoch reached or passed T
    dt: NDArray[np.float64]            # (B,) duration of the step, s
    out_of_bounds: NDArray[np.bool_]   # (B, K) the move that ended now would have left the area


class BatchedSim:
    """B independent copies of the AoI collection problem with K UAVs each.

    All copies share the system parameters and the number of sensors N; each has its own
    sensor layout. Decisions are event-driven: a UAV is *ready* when its previous move has
    ended; `step` applies the actions of ready UAVs only and advances each copy to its next
    decision epoch (the earliest end of a move in progress). With K = 1 every step is one move.
    """

    def __init__(self, layouts: Sequence[ArrayLike | Layout], params: SystemParams, n_uavs: int = 1) -> None:
        if isinstance(n_uavs, bool) or not isinstance(n_uavs, (int, np.integer)):
            raise TypeError(f"n_uavs must be an int, got {type(n_uavs).__name__} {n_uavs!r}")
        if n_uavs < 1:
            raise ValueError(f"n_uavs must be >= 1, got {n_uavs}")
        if not isinstance(params, SystemParams):
            raise TypeError(f"params must be a SystemParams, got {type(params).__name__}")
        if len(layouts) == 0:
            raise ValueError("at least one layout is needed (B >= 1)")
        self.params = params
        self.n_uavs = int(n_uavs)
        self.cells_per_side = params.cells_per_side
        self.n_cells = params.n_cells
        self._neighbour = neighbour_table(params)
        self._compile(layouts)
        self._allocate()

    # ------------------------------------------------------------------ layouts
    def _compile(self, layouts: Sequence[ArrayLike | Layout]) -> None:
        compiled = [lay if isinstance(lay, Layout) else compile_layout(lay, self.params) for lay in layouts]
        n = {lay.n_sensors for lay in compiled}
        if len(n) != 1:
            raise ValueError(f"all layouts of a batch must have the same number of sensors, got {sorted(n)}")
        cmax = max(lay.max_per_cell for lay in compiled)
        compiled = [
            lay if lay.max_per_cell == cmax else compile_layout(lay.positions, self.params, max_per_cell=cmax)
            for lay in compiled
        ]
        self.layouts: list[Layout] = compiled
        self.n_envs = len(compiled)
        self.n_sensors = compiled[0].n_sensors
        self.max_per_cell = cmax
        self._cell_sensors = np.stack([lay.cell_sensors for lay in compiled])          # (B, J+1, c)
        self._cell_done = np.stack([lay.cell_done_offset for lay in compiled])         # (B, J+1, c)
        self._cell_start = np.stack([lay.cell_start_offset for lay in compiled])       # (B, J+1, c)
        self._cell_hover = np.stack([lay.cell_hover for lay in compiled])              # (B, J+1)
        self.cell_count = np.stack([lay.cell_count for lay in compiled])               # (B, J+1)

    def set_layouts(self, layouts: Sequence[ArrayLike | Layout]) -> None:
        """Replace the layouts (same B and N); takes effect now: call `reset` afterwards."""
        if len(layouts) != self.n_envs:
            raise ValueError(f"expected {self.n_envs} layouts, got {len(layouts)}")
        n_before = self.n_sensors
        self._compile(layouts)
        if self.n_sensors != n_before:
            raise ValueError(f"layouts must keep N = {n_before} sensors, got {self.n_sensors}")
        self._allocate()

    def _allocate(self) -> None:
        b, k, n = self.n_envs, self.n_uavs, self.n_sensors
        self.t = np.zeros(b)                              # clock at the current epoch, s
        self.gen_time = np.zeros((b, n + 1))              # g_i; column N is the padding sensor
        self.gen_time[:, n] = np.inf
        self.sum_gen_time = np.zeros(b)                   # sum of g_i over the N sensors
        self.min_gen_time = np.zeros(b)                   # min of g_i over the N sensors
        self.uav_cell = np.full((b, k), HANGAR_CELL, dtype=np.int64)  # cell at the end of the move
        self.move_end = np.zeros((b, k))
        self.move_arrive = np.zeros((b, k))
        self.move_collect = np.full((b, k), self.n_cells, dtype=np.int64)  # J = collects nothing
        self.move_oob = np.zeros((b, k), dtype=bool)
        self.ready = np.ones((b, k), dtype=bool)
        self.terminated = np.zeros(b, dtype=bool)
        self.needs_reset = np.ones(b, dtype=bool)
        # episode statistics
        self.objective_sum = np.zeros(b)
        self.objective_epochs = np.zeros(b, dtype=np.int64)
        self.avg_aoi_integral = np.zeros(b)
        self.max_aoi_integral = np.zeros(b)
        self.moves = np.zeros((b, k), dtype=np.int64)
        self.oob_moves = np.zeros((b, k), dtype=np.int64)
        self.steps = np.zeros(b, dtype=np.int64)
        # step outputs, reused by every step
        self._reward = np.zeros((b, k))
        self._dt = np.zeros(b)
        self._oob_out = np.zeros((b, k), dtype=bool)
        self._result = StepResult(self._reward, self.terminated, self._dt, self._oob_out)

    # ------------------------------------------------------------------ reset
    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Put the copies selected by `mask` (all by default) back at t = 0, UAVs at the hangar."""
        m = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        n = self.n_sensors
        self.t[m] = 0.0
        self.gen_time[m, :n] = 0.0
        self.sum_gen_time[m] = 0.0
        self.min_gen_time[m] = 0.0
        self.uav_cell[m] = HANGAR_CELL
        self.move_end[m] = 0.0
        self.move_arrive[m] = 0.0
        self.move_collect[m] = self.n_cells
        self.move_oob[m] = False
        self.ready[m] = True
        self.terminated[m] = False
        self.needs_reset[m] = False
        for arr in (self.objective_sum, self.objective_epochs, self.avg_aoi_integral,
                    self.max_aoi_integral, self.moves, self.oob_moves, self.steps):
            arr[m] = 0

    # ------------------------------------------------------------------ metrics
    @property
    def avg_aoi(self) -> NDArray[np.float64]:
        """(B,) mean AoI over all sensors at the current epoch, s."""
        return self.t - self.sum_gen_time / self.n_sensors

    @property
    def max_aoi(self) -> NDArray[np.float64]:
        """(B,) maximum AoI over all sensors at the current epoch, s."""
        return self.t - self.min_gen_time

    def aoi(self) -> NDArray[np.float64]:
        """(B, N) AoI of every sensor at the current epoch, s (a new array)."""
        return self.t[:, None] - self.gen_time[:, : self.n_sensors]

    @property
    def objective(self) -> NDArray[np.float64]:
        """(B,) paper objective J (eq. 9) over the epochs so far with t_z <= T."""
        return self.objective_sum / np.maximum(self.objective_epochs, 1)

    @property
    def time_avg_aoi(self) -> NDArray[np.float64]:
        """(B,) (1/T) * integral of the average AoI over [0, min(t, T)]."""
        return self.avg_aoi_integral / self.params.horizon_s

    @property
    def time_max_aoi(self) -> NDArray[np.float64]:
        """(B,) (1/T) * integral of the maximum AoI over [0, min(t, T)]."""
        return self.max_aoi_integral / self.params.horizon_s

    # ------------------------------------------------------------------ step
    def validate_actions(self, actions: ArrayLike) -> NDArray[np.int64]:
        """Check an action array of shape (B, K) for the ready UAVs; entries of busy UAVs are ignored."""
        a = np.asarray(actions)
        if a.shape != (self.n_envs, self.n_uavs):
            raise ValueError(f"actions must have shape (B, K) = {(self.n_envs, self.n_uavs)}, got {a.shape}")
        if a.dtype.kind not in "iu":
            if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
                pass
            else:
                raise TypeError(f"actions must be integers in 0..3, got dtype {a.dtype}")
        a = a.astype(np.int64, copy=False)
        bad = self.ready & ((a < 0) | (a > 3))
        if bad.any():
            b, k = np.argwhere(bad)[0]
            raise ValueError(f"action of UAV {k} in env {b} must be in 0..3, got {a[b, k]}")
        return a

    def step(self, actions: ArrayLike, *, validate: bool = True) -> StepResult:
        """Apply the actions (B, K) of ready UAVs and advance every copy to its next epoch."""
        if self.needs_reset.any():
            raise RuntimeError(
                f"step() called on env(s) {np.flatnonzero(self.needs_reset).tolist()[:8]} that need reset(): "
                "call reset() first, and again after an episode has terminated"
            )
        a = self.validate_actions(actions) if validate else np.asarray(actions, dtype=np.int64)
        p = self.params
        step_kernel(
            a, self._neighbour, self._cell_sensors, self._cell_done, self._cell_start, self._cell_hover,
            self.gen_time, self.t, self.sum_gen_time, self.min_gen_time,
            self.uav_cell, self.move_collect, self.move_oob, self.move_arrive, self.move_end, self.ready,
            self.moves, self.oob_moves,
            self.objective_sum, self.objective_epochs, self.avg_aoi_integral, self.max_aoi_integral, self.steps,
            self._reward, self._dt, self._oob_out, self.terminated, self.needs_reset,
            self.n_sensors, self.n_cells, p.move_time_s, p.horizon_s,
            p.weight_avg_aoi, p.weight_max_aoi, p.out_of_area_penalty,
        )
        return self._result

