"""The dynamics of MODEL.md for B environments x K UAVs at once: the only implementation.

Every face of the simulator (PettingZoo, Gymnasium, the vector env) steps this class. The
state is a set of NumPy arrays; `step` advances every environment to its next decision epoch,
the end of the earliest move in progress, applying every packet received on the way and
integrating the average and maximum AoI exactly over the elapsed time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .grid import HANGAR_CELL, neighbour_table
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
        e = k * self.max_per_cell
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
        # step buffers
        self._rows = np.arange(b)
        self._rows_e = np.repeat(self._rows[:, None], e, axis=1)
        self._rows_k = np.repeat(self._rows[:, None], k, axis=1)
        self._scratch = np.empty((b, n + 1))
        self._reward = np.zeros((b, k))
        self._dt = np.zeros(b)
        self._oob_out = np.zeros((b, k), dtype=bool)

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
        ready = self.ready
        t0 = self.t

        # 1. Start the moves of the ready UAVs (a move off the grid "targets" the dummy cell J).
        arrive = t0 + p.move_time_s
        if self.n_uavs == 1:  # every UAV is ready at every epoch
            target = self._neighbour[self.uav_cell[:, 0], a[:, 0]][:, None]
            oob = target == self.n_cells
            self.uav_cell = np.where(oob, self.uav_cell, target)
            self.move_collect = target
            self.move_oob = oob
            self.move_arrive = arrive[:, None]
            self.move_end = self.move_arrive + self._cell_hover[self._rows_k, target]
        else:
            target = self._neighbour[self.uav_cell, np.where(ready, a, 0)]
            oob = ready & (target == self.n_cells)
            self.uav_cell = np.where(ready & ~oob, target, self.uav_cell)
            self.move_collect = np.where(ready, target, self.move_collect)
            self.move_oob = np.where(ready, oob, self.move_oob)
            self.move_arrive = np.where(ready, arrive[:, None], self.move_arrive)
            hover = self._cell_hover[self._rows_k, self.move_collect]
            self.move_end = np.where(ready, self.move_arrive + hover, self.move_end)
        self.moves += ready
        self.oob_moves += oob

        # 2. The next epoch is the earliest end of a move in progress.
        t1 = self.move_end.min(axis=1)

        # 3. Packets received in (t0, t1], in time order, and the exact AoI integrals.
        self._advance_aoi(t0, t1)

        # 4. Rewards of the UAVs whose move ends now, objective, termination.
        self.t = t1
        self.ready = self.move_end <= t1[:, None]
        avg, mx = self.avg_aoi, self.max_aoi
        state_reward = p.weight_avg_aoi / (1.0 + avg) + p.weight_max_aoi / (1.0 + mx)
        np.copyto(self._oob_out, self.ready & self.move_oob)
        np.copyto(
            self._reward,
            np.where(self.ready, np.where(self._oob_out, -p.out_of_area_penalty, state_reward[:, None]), 0.0),
        )
        counted = t1 <= p.horizon_s
        self.objective_sum += np.where(counted, p.weight_avg_aoi * avg + p.weight_max_aoi * mx, 0.0)
        self.objective_epochs += counted
        self.steps += 1
        np.copyto(self.terminated, t1 >= p.horizon_s)
        self.needs_reset |= self.terminated
        np.subtract(t1, t0, out=self._dt)
        return StepResult(self._reward, self.terminated, self._dt, self._oob_out)

    def _advance_aoi(self, t0: NDArray[np.float64], t1: NDArray[np.float64]) -> None:
        """Apply the receptions in (t0, t1] and add the exact AoI integrals over [t0, min(t1, T)].

        Each move in progress collects its cell's sensors in upload order: sensor slot s is
        sampled at arrive + start[s] and received at arrive + done[s]. Between receptions the
        minimum generation time is constant, so the integral of the maximum AoI is a sum over
        the segments between the sorted reception times.
        """
        n = self.n_sensors
        b, k = self.n_envs, self.n_uavs
        cells = self.move_collect
        sensors = self._cell_sensors[self._rows_k, cells].reshape(b, -1)                      # (B, E)
        tau = (self.move_arrive[..., None] + self._cell_done[self._rows_k, cells]).reshape(b, -1)
        g_new = (self.move_arrive[..., None] + self._cell_start[self._rows_k, cells]).reshape(b, -1)
        inside = (tau > t0[:, None]) & (tau <= t1[:, None])
        tau = np.where(inside, tau, np.inf)
        if k > 1:  # several moves may overlap: sort their receptions by time
            order = np.argsort(tau, axis=1, kind="stable")
            sensors = np.take_along_axis(sensors, order, axis=1)
            tau = np.take_along_axis(tau, order, axis=1)
            g_new = np.take_along_axis(g_new, order, axis=1)
            inside = np.take_along_axis(inside, order, axis=1)
        g_old = self.gen_time[self._rows_e, sensors]
        g_after = g_new
        g_seg_new = np.where(inside, g_new, np.inf)
        superseded = None
        if k > 1:  # a sensor received twice in one interval (two UAVs over one cell)
            same = (sensors[:, :, None] == sensors[:, None, :]) & inside[:, :, None] & inside[:, None, :]
            earlier = same & np.tri(sensors.shape[1], k=-1, dtype=bool)[None]          # e' < e
            later = same & ~np.tri(sensors.shape[1], dtype=bool)[None]                  # e' > e
            prev_new = np.where(earlier, g_new[:, None, :], -np.inf).max(axis=2)
            g_old = np.where(prev_new > -np.inf, np.maximum(g_old, prev_new), g_old)
            superseded = later.any(axis=2)
            g_seg_new = np.where(superseded, np.inf, g_seg_new)
            g_after = np.maximum(g_new, g_old)
        drop = np.where(inside, np.maximum(g_after - g_old, 0.0), 0.0)                   # (B, E)

        # Minimum generation time of the sensors that receive nothing in this interval.
        scratch = self._scratch
        np.copyto(scratch, self.gen_time)
        scratch[self._rows_e, sensors] = np.inf
        rest_min = scratch[:, :n].min(axis=1)

        # Segment m (m = 0..E) lies between the m-th and (m+1)-th reception.
        horizon = self.params.horizon_s
        lo = np.minimum(t0, horizon)
        hi = np.minimum(t1, horizon)
        suffix_old = np.minimum.accumulate(g_old[:, ::-1], axis=1)[:, ::-1]
        prefix_new = np.minimum.accumulate(g_seg_new, axis=1)
        inf_col = np.full((b, 1), np.inf)
        seg_min = np.minimum(
            rest_min[:, None],
            np.minimum(np.concatenate([suffix_old, inf_col], axis=1), np.concatenate([inf_col, prefix_new], axis=1)),
        )                                                                                 # (B, E+1)
        bounds = np.concatenate([lo[:, None], np.clip(tau, lo[:, None], hi[:, None]), hi[:, None]], axis=1)
        seg_len = np.diff(bounds, axis=1)
        span = hi - lo
        mid = 0.5 * (hi + lo)
        self.max_aoi_integral += span * mid - (seg_len * np.where(seg_len > 0, seg_min, 0.0)).sum(axis=1)
        late = np.maximum(hi[:, None] - np.where(inside, tau, hi[:, None]), 0.0)
        self.avg_aoi_integral += span * (mid - self.sum_gen_time / n) - (drop * late).sum(axis=1) / n

        # Commit the receptions.
        self.sum_gen_time += drop.sum(axis=1)
        write = np.where(inside, g_after, g_old)
        final = write if superseded is None else np.where(superseded, np.inf, write)
        self.min_gen_time = np.minimum(rest_min, final.min(axis=1))
        if k > 1:
            np.maximum.at(self.gen_time, (self._rows_e, sensors), write)
        else:
            self.gen_time[self._rows_e, sensors] = write
        self.gen_time[:, n] = np.inf
