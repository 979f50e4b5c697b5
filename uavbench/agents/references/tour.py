"""`tour`: repeat a short closed tour over all occupied cells until T; K UAVs share it, spread out.

Planning (at `reset`, once per sensor map, cached):
  1. The cycle: a short closed tour over the occupied cells, by `tsp.solve_tour` (OR-Tools'
     routing solver on Manhattan distances, then a deterministic 2-opt/Or-opt polish). With
     one occupied cell the cycle is that cell and its first in-area neighbour (up, right,
     down, left): the UAV must leave a cell to read it again.
  2. Entry: a UAV flies from the hangar straight to its entry cell of the cycle (x then y),
     then follows the cycle for ever. With K = 1 the entry is the cycle cell nearest to the
     hangar (ties: earliest in the solver's order).
  3. Several UAVs, the split tour: the cycle is cut into K arcs of equal duration and all K
     UAVs patrol the same cycle, one arc apart, so every cell is read every Tc / K seconds.
     Each UAV's entry cell is chosen so that, counting the flight from the hangar, the K
     UAVs are as evenly spaced along the cycle as the cells allow (search over every cell as
     the first UAV's entry; spacing error first, then the longest entry flight, then order).
Following: between consecutive cycle cells a UAV flies the x-then-y shortest path, reading
every occupied cell it passes. It never leaves the area.
Privileged: knows the sensor map.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...core.grid import HANGAR_CELL, neighbour_table
from ...core.layout import Layout
from ...core.params import SystemParams
from ...core.grid import in_area_action, manhattan, step_toward
from ..base import Agent, AgentContext
from ...tasks.tsp import solve_tour

__all__ = ["TourAgent", "plan_cycle", "choose_entries"]


def plan_cycle(layout: Layout, params: SystemParams, **solver_options) -> NDArray[np.int64]:
    """The cycle of flat cells the tour repeats (at least two distinct cells)."""
    occ = layout.occupied_cells
    c = params.cells_per_side
    if occ.size == 1:
        if c == 1:
            raise ValueError("a 1 x 1 grid has no move that stays in the area: no tour exists")
        neighbour = neighbour_table(params)[occ[0], int(in_area_action(occ[0], c))]
        return np.array([occ[0], neighbour], dtype=np.int64)
    return np.asarray(solve_tour(occ, c, **solver_options).cells, dtype=np.int64)


def _cycle_phases(cycle: NDArray[np.int64], layout: Layout, params: SystemParams) -> tuple[NDArray[np.float64], float]:
    """Time (s) at which each cycle cell is reached when the cycle is flown from its first cell."""
    c = params.cells_per_side
    legs = manhattan(cycle, np.roll(cycle, -1), c) * params.move_time_s + layout.cell_hover[np.roll(cycle, -1)]
    phases = np.concatenate([[0.0], np.cumsum(legs)[:-1]])
    return phases, float(legs.sum())


def choose_entries(cycle: NDArray[np.int64], layout: Layout, params: SystemParams, n_uavs: int) -> NDArray[np.int64]:
    """Index into `cycle` of each UAV's entry cell (see the module doc, step 3)."""
    c = params.cells_per_side
    phases, period = _cycle_phases(cycle, layout, params)
    fly_in = manhattan(HANGAR_CELL, cycle, c)
    # where a UAV entering at cell i would be on the cycle had it flown it since t = 0
    shifted = np.mod(phases - fly_in * params.move_time_s, period)
    spacing = period / n_uavs
    best_key, best = None, None
    for anchor in range(cycle.size):
        picks = [anchor]
        for k in range(1, n_uavs):
            goal = (shifted[anchor] + k * spacing) % period
            err = np.abs(shifted - goal)
            err = np.minimum(err, period - err)
            picks.append(int(np.lexsort((np.arange(cycle.size), fly_in, np.round(err, 9)))[0]))
        pos = np.sort(shifted[picks])
        gaps = np.diff(np.concatenate([pos, [pos[0] + period]]))
        key = (round(float(gaps.max()), 9), int(fly_in[picks].max()), anchor)
        if best_key is None or key < best_key:
            best_key, best = key, picks
    return np.asarray(best, dtype=np.int64)


class TourAgent(Agent):
    """Patrol a short closed tour of the occupied cells, K UAVs evenly spread (see module doc).

    Args:
      time_limit_s: safety cap on OR-Tools' search per map, seconds (a warning when it stops the
        search: the tour then depends on the machine's speed).
      solution_limit: OR-Tools stops after this many solutions (the deterministic limit).
      polish_kicks: iterated-local-search rounds of the polish after OR-Tools (0: none).
      first_solution: OR-Tools' first-solution strategy ("CHRISTOFIDES", "PATH_CHEAPEST_ARC",
        "SAVINGS").
      seed: seed of the polish's kicks (the tour is a fixed function of the map and this seed).
    """

    name = "tour"
    privileged = True

    def __init__(self, *, time_limit_s: float = 600.0, solution_limit: int = 100, polish_kicks: int = 1000,
                 first_solution: str = "CHRISTOFIDES", seed: int = 0) -> None:
        self.solver_options = dict(time_limit_s=time_limit_s, solution_limit=solution_limit,
                                   polish_kicks=polish_kicks, first_solution=first_solution, seed=seed)
        self._cycles = np.zeros((0, 0), dtype=np.int64)
        self._lengths = np.zeros(0, dtype=np.int64)
        self._pointer = np.zeros((0, 0), dtype=np.int64)

    def __repr__(self) -> str:
        return "TourAgent(" + ", ".join(f"{k}={v!r}" for k, v in self.solver_options.items()) + ")"

    def plan(self, layout: Layout, params: SystemParams, n_uavs: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(cycle cells, entry index of each UAV) for one map."""
        cycle = plan_cycle(layout, params, **self.solver_options)
        return cycle, choose_entries(cycle, layout, params, n_uavs)

    def maps(self, context: AgentContext) -> list[Layout]:
        """The sensor map of every copy the tour is planned on: the true maps (privileged)."""
        return list(context.world.layouts)

    def view(self, context: AgentContext):
        """Where the UAVs are and which are ready: the world (privileged)."""
        return context.world

    def reset(self, context: AgentContext) -> None:
        view = self.view(context)
        plans = [self.plan(lay, view.params, context.n_uavs) for lay in self.maps(context)]
        longest = max(cyc.size for cyc, _ in plans)
        self._cycles = np.zeros((context.n_envs, longest), dtype=np.int64)
        self._lengths = np.array([cyc.size for cyc, _ in plans], dtype=np.int64)
        self._pointer = np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
        for b, (cyc, entries) in enumerate(plans):
            self._cycles[b, : cyc.size] = cyc
            self._pointer[b] = entries

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        world = self.view(context)
        cur = world.uav_cell
        rows = np.arange(context.n_envs)[:, None]
        waypoint = self._cycles[rows, self._pointer]
        arrived = world.ready & (cur == waypoint)
        self._pointer = np.where(arrived, (self._pointer + 1) % self._lengths[:, None], self._pointer)
        waypoint = self._cycles[rows, self._pointer]
        return step_toward(cur, waypoint, world.cells_per_side)
