"""`greedy-max-aoi`: the paper's AoI-based baseline, with target de-confliction for K UAVs.

Each UAV flies toward the cell of the sensor with the largest AoI by a shortest grid path,
collects on the way (every cell it enters uploads, as the simulator does) and picks a new
target only when it arrives (Xiao et al., Sec. IV, "AoI-based algorithm").

Deterministic rules:
  * Target: the sensor with the largest AoI. Ties (AoI equal within 1 ns, e.g. all sensors
    never read yet) go to the sensor whose cell is nearest in moves, then to the lowest sensor
    index (`tie_break="nearest"`, the default); `tie_break="index"` skips the distance step.
    A target in the UAV's own cell counts as 2 moves away: the UAV must leave and come back.
  * Path: x first (left/right until the column matches), then y (up/down). To leave its own
    cell the UAV takes the first in-area move of up, right, down, left.
  * Several UAVs: the ready UAVs of a copy choose in ascending UAV index, and a UAV may not
    choose a cell another UAV of the copy is heading to (unless every occupied cell is taken).
    A UAV also re-targets when its target cell was read by another UAV before it arrived.
Privileged: knows the sensor map (which cell every sensor is in) and reads the sensors' AoI.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...core.grid import manhattan, step_toward
from ..base import Agent, AgentContext

__all__ = ["GreedyMaxAoIAgent"]

_TIE_BREAKS = ("nearest", "index")
_TIE_S = 1e-9


class GreedyMaxAoIAgent(Agent):
    """Fly to the cell of the sensor with the largest AoI; re-target on arrival (see module doc).

    Args:
      tie_break: "nearest" (default: equal AoI -> nearest cell, then lowest index) or "index"
        (equal AoI -> lowest sensor index).
    """

    name = "greedy-max-aoi"
    privileged = True

    def __init__(self, *, tie_break: str = "nearest") -> None:
        if tie_break not in _TIE_BREAKS:
            raise ValueError(f"tie_break must be one of {_TIE_BREAKS}, got {tie_break!r}")
        self.tie_break = tie_break
        self._target: NDArray[np.int64] = np.zeros((0, 0), dtype=np.int64)
        self._signature: NDArray[np.float64] = np.zeros((0, 0))

    def __repr__(self) -> str:
        return f"GreedyMaxAoIAgent(tie_break={self.tie_break!r})"

    def reset(self, context: AgentContext) -> None:
        self._target = np.full((context.n_envs, context.n_uavs), -1, dtype=np.int64)
        self._signature = np.zeros((context.n_envs, context.n_uavs))

    def _cell_signature(self, gen_time: NDArray[np.float64], sensors_of_cell: NDArray[np.int64]) -> float:
        return float(gen_time[sensors_of_cell].sum())

    def view(self, context: AgentContext):
        """Where the UAVs are, which are ready, the sensors' generation times: the world (privileged)."""
        return context.world

    def sensor_cells(self, view, b: int) -> NDArray[np.int64]:
        """(N,) the cell of every sensor of copy `b` the agent plans on (J: unknown): the true map here."""
        return view.layouts[b].sensor_cell

    def _choose(self, b: int, k: int, cur: int, aoi: NDArray[np.float64], world, gen_time) -> None:
        c = world.cells_per_side
        sensor_cell = self.sensor_cells(world, b)
        others = np.delete(self._target[b], k)
        taken = others[others >= 0]
        located = sensor_cell < c * c
        if not located.any():  # nothing is known to be anywhere: leave the cell and look
            self._target[b, k] = cur
            self._signature[b, k] = 0.0
            return
        free = ~np.isin(sensor_cell, taken) & located
        if not free.any():
            free = located
        masked = np.where(free, aoi, -np.inf)
        top = masked >= masked.max() - _TIE_S
        candidates = np.flatnonzero(top)
        if self.tie_break == "nearest" and candidates.size > 1:
            cells = sensor_cell[candidates]
            dist = np.where(cells == cur, 2, manhattan(cur, cells, c))
            candidates = candidates[dist == dist.min()]
        target = int(sensor_cell[candidates[0]])
        self._target[b, k] = target
        self._signature[b, k] = self._cell_signature(gen_time[b], np.flatnonzero(sensor_cell == target))

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        world = self.view(context)
        cur = np.array(world.uav_cell)
        ready = np.array(world.ready)
        gen_time = world.gen_time
        aoi = None
        for b, k in zip(*np.nonzero(ready)):
            tgt = self._target[b, k]
            if tgt >= 0:
                sensors = np.flatnonzero(self.sensor_cells(world, b) == tgt)
                read = self._cell_signature(gen_time[b], sensors) != self._signature[b, k]
                if cur[b, k] == tgt or read:
                    self._target[b, k] = -1
            if self._target[b, k] < 0:
                if aoi is None:
                    aoi = world.aoi()
                self._choose(int(b), int(k), int(cur[b, k]), aoi[b], world, gen_time)
        # x-then-y step; a target in the UAV's own cell makes it leave first (step_toward's rule)
        return step_toward(cur, self._target, world.cells_per_side)
