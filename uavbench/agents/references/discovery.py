"""Non-privileged references for the "discover" information model (the v1 tasks): they plan on what the
operator knows (`context.knowledge`: the deployment map and the belief), never on the true map.

  * `tour-stale`: the tour planned on the deployment map (the pre-disaster layout), flown as if
    nothing had moved. It never adapts: the price of a stale plan.
  * `greedy-belief`: the paper's greedy max-AoI heuristic on the belief: it flies to the believed
    cell of the located sensor with the largest AoI; a lost sensor is found only by chance.
  * `tour-replan`: a tour that replans as its UAVs sense and searches for lost sensors around the
    cells the prior put them in, widening the search ring each lap that leaves some lost. In
    `adapt` (episodes that are not scored) it explores instead: a tour over every cell not yet
    sensed, and it remembers the map it found, so that later episodes start from it (knowledge
    across episodes is the agent's own, as the protocol allows; `act` never learns).

Under full information (v0) the belief is the true map, so `tour-stale` and `tour-replan` fly the
tour of the true map and `greedy-belief` is the greedy heuristic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...core.grid import cell_centres
from ...core.layout import Layout, compile_layout
from ...core.params import SystemParams
from ...core.grid import manhattan, step_toward
from ..base import Agent, AgentContext
from .greedy import GreedyMaxAoIAgent
from .tour import TourAgent, choose_entries, plan_cycle
from ...tasks.tsp import solve_tour

__all__ = ["StaleTourAgent", "BeliefGreedyAgent", "ReplanTourAgent", "layout_of_cells", "merge_with_memory"]


def layout_of_cells(sensor_cell: NDArray[np.int64], params: SystemParams) -> Layout:
    """A layout with every located sensor at the centre of its believed cell (lost ones left out).

    Hover times differ from the true ones by at most a few ms per sensor (upload time from the
    centre against from its true spot), which no tour plan notices.
    """
    located = sensor_cell[sensor_cell < params.n_cells]
    return compile_layout(cell_centres(params)[located], params)


def merge_with_memory(cell: NDArray[np.int64], sensed: NDArray[np.bool_], mem_cell: NDArray[np.int64],
                      mem_sensed: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """This episode's belief (cell per sensor, sensed cells) over a remembered one.

    A sensor confirmed this episode (its believed cell is sensed) is where the episode says; else
    where the memory confirmed it; else lost (J) if either knows its prior cell empty; else at its
    prior cell.
    """
    j = sensed.size
    confirmed = (cell < j) & sensed[np.minimum(cell, j - 1)]
    remembered = (mem_cell < j) & mem_sensed[np.minimum(mem_cell, j - 1)]
    lost = (cell == j) | (mem_cell == j)
    merged = np.where(confirmed, cell, np.where(remembered, mem_cell, np.where(lost, j, cell)))
    return merged, sensed | mem_sensed


class StaleTourAgent(TourAgent):
    """The tour planned once on the deployment map (the pre-disaster layout) and never replanned."""

    name = "tour-stale"
    privileged = False

    def maps(self, context: AgentContext) -> list[Layout]:
        know = context.knowledge
        return [compile_layout(prior, know.params) for prior in know.prior]

    def view(self, context: AgentContext):
        return context.knowledge


class BeliefGreedyAgent(GreedyMaxAoIAgent):
    """The greedy max-AoI heuristic on the belief: only located sensors are targets."""

    name = "greedy-belief"
    privileged = False

    def view(self, context: AgentContext):
        return context.knowledge

    def sensor_cells(self, view, b: int) -> NDArray[np.int64]:
        return view.sensor_cell[b]


@dataclass
class _Memory:
    """What `tour-replan` learnt of one deployment map by flying it: found cells, sensed cells."""

    sensor_cell: NDArray[np.int64]   # (N,) believed cell, J = still lost
    sensed: NDArray[np.bool_]        # (J,)


@dataclass
class _CopyPlan:
    """The plan of one copy: its cycle, each UAV's next waypoint, what it was planned on."""

    cycle: NDArray[np.int64]
    pointer: NDArray[np.int64]
    key: tuple[int, ...]
    radius: int
    lap_left: set[int] = field(default_factory=set)
    since: int = 0


class ReplanTourAgent(Agent):
    """Replan a tour over the believed-occupied cells and the search cells as the UAVs sense (module doc).

    Args:
      radius: the first search ring around a lost sensor's prior cell (Chebyshev, cells).
      widen: how much the ring grows after a lap that leaves sensors lost.
      replan_every: the fewest arrivals between two replans while exploring (a removed waypoint
        is skipped at once; new cells wait): bounds the planning work.
      adapt_episodes: episodes flown per `adapt` call while some sensor is still lost.
      solver: OR-Tools options of the exploring plans; the final plan (nothing lost) is the
        `tour` reference's full search.
    """

    name = "tour-replan"
    privileged = False

    def __init__(self, *, radius: int = 2, widen: int = 2, replan_every: int = 10, adapt_episodes: int = 3,
                 solution_limit: int = 5, polish_kicks: int = 0) -> None:
        for label, value, low in (("radius", radius, 0), ("widen", widen, 1), ("replan_every", replan_every, 1),
                                  ("adapt_episodes", adapt_episodes, 1), ("solution_limit", solution_limit, 1),
                                  ("polish_kicks", polish_kicks, 0)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{label} must be an int >= {low}, got {value!r}")
        self.radius, self.widen, self.replan_every, self.adapt_episodes = radius, widen, replan_every, adapt_episodes
        self.explore_options = dict(solution_limit=solution_limit, polish_kicks=polish_kicks)
        self.final = TourAgent()
        self.memory: dict[bytes, _Memory] = {}
        self._plans: list[_CopyPlan] = []
        self._exploring = False

    def __repr__(self) -> str:
        return (f"ReplanTourAgent(radius={self.radius}, widen={self.widen}, replan_every={self.replan_every}, "
                f"adapt_episodes={self.adapt_episodes})")

    # ------------------------------------------------------------------ what is known
    @staticmethod
    def _key(prior: NDArray[np.float64]) -> bytes:
        return np.ascontiguousarray(prior, dtype=np.float64).tobytes()

    def _known(self, know, b: int) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """(believed cell of every sensor, sensed cells) of copy b: this episode's belief over the memory."""
        mem = self.memory.get(self._key(know.prior[b]))
        cell, sensed = np.array(know.sensor_cell[b]), np.array(know.sensed[b])
        if mem is None:
            return cell, sensed
        return merge_with_memory(cell, sensed, mem.sensor_cell, mem.sensed)

    def remembered(self, prior: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]] | None:
        """(believed cell of every sensor, sensed cells) remembered for the deployment map `prior`, or None."""
        mem = self.memory.get(self._key(prior))
        return None if mem is None else (mem.sensor_cell.copy(), mem.sensed.copy())

    def _targets(self, know, b: int, radius: int) -> tuple[NDArray[np.int64], bool]:
        """(cells to cover: believed-occupied and search cells, whether some sensor is lost)."""
        params = know.params
        c, j = params.cells_per_side, params.n_cells
        cell, sensed = self._known(know, b)
        if self._exploring and not sensed.all():  # adaptation: sense every cell, scores do not count
            return np.flatnonzero(~sensed), True
        occupied = np.unique(cell[cell < j])
        lost = np.flatnonzero(cell == j)
        if lost.size == 0:
            return occupied, False
        origin = know.prior_cell[b][lost]
        cols, rows = np.arange(j) % c, np.arange(j) // c
        near = ((np.abs(cols[None, :] - (origin % c)[:, None]) <= radius)
                & (np.abs(rows[None, :] - (origin // c)[:, None]) <= radius)).any(axis=0)
        search = np.flatnonzero(near & ~sensed)
        return np.union1d(occupied, search), True

    # ------------------------------------------------------------------ planning
    def _plan(self, know, b: int, cur: NDArray[np.int64], radius: int) -> _CopyPlan:
        params = know.params
        targets, lost = self._targets(know, b, radius)
        cell, sensed = self._known(know, b)
        if targets.size == 0:  # nothing located and no ring left to search: sweep every unsensed cell
            targets = np.flatnonzero(~sensed)
            if targets.size == 0:
                targets = np.arange(params.n_cells)
        located = layout_of_cells(cell, params) if (cell < params.n_cells).any() else None
        if targets.size == 1:
            cycle = plan_cycle(compile_layout(cell_centres(params)[targets], params), params)
        elif lost or located is None:
            cycle = np.asarray(solve_tour(targets, params.cells_per_side, **self.explore_options).cells, dtype=np.int64)
        else:  # every sensor located: the `tour` reference's full search over the believed map
            cycle = plan_cycle(located, params, **self.final.solver_options)
        if know.t[b] == 0.0 and located is not None:  # at the hangar: the tour's even spread of the UAVs
            pointer = choose_entries(cycle, located, params, cur.size)
        else:  # join the new cycle at its cells nearest to the UAVs
            pointer = np.argmin(manhattan(cur[:, None], cycle[None, :], params.cells_per_side), axis=1)
        key = tuple(int(x) for x in targets)
        return _CopyPlan(cycle, np.asarray(pointer, dtype=np.int64), key, radius, set(key))

    # ------------------------------------------------------------------ the Agent interface
    def reset(self, context: AgentContext) -> None:
        know = context.knowledge
        self._plans = [self._plan(know, b, np.array(know.uav_cell[b]), self.radius) for b in range(context.n_envs)]

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        know = context.knowledge
        cur_all = np.array(know.uav_cell)
        ready_all = np.array(know.ready)
        c = know.params.cells_per_side
        actions = np.zeros(cur_all.shape, dtype=np.int64)
        for b, plan in enumerate(self._plans):
            cur, ready = cur_all[b], ready_all[b]
            if ready.any():
                plan = self._update(know, b, plan, cur, ready)
                self._plans[b] = plan
            actions[b] = step_toward(cur, plan.cycle[plan.pointer], c)
        return actions

    def _update(self, know, b: int, plan: _CopyPlan, cur: NDArray[np.int64], ready: NDArray[np.bool_]) -> _CopyPlan:
        """Advance the ready UAVs' waypoints; replan when the targets changed (rate-limited) or a lap ended."""
        plan.since += int(ready.sum())
        for k in np.flatnonzero(ready):
            plan.lap_left.discard(int(cur[k]))
        targets, lost = self._targets(know, b, plan.radius)
        key = tuple(int(x) for x in targets)
        lap_done = not (plan.lap_left & set(key))
        if lap_done and lost:  # a whole lap and some sensor still lost: look further out
            return self._plan(know, b, cur, plan.radius + self.widen)
        if key != plan.key and (plan.since >= self.replan_every or not lost):
            return self._plan(know, b, cur, plan.radius)
        wanted = set(key)
        n = plan.cycle.size
        for k in np.flatnonzero(ready):
            for _ in range(n):  # next waypoint still wanted, not the cell the UAV is in
                cell = int(plan.cycle[plan.pointer[k]])
                if cell != cur[k] and (cell in wanted or not lost):
                    break
                plan.pointer[k] = (plan.pointer[k] + 1) % n
        return plan

    def adapt(self, env: Any, budget_steps: int) -> dict[str, Any]:
        """Explore the task (up to `adapt_episodes` episodes, within the budget: a tour of the cells not yet
        sensed) and remember the map found; nothing to do once every cell is known."""
        base = getattr(env, "unwrapped", env)
        if not hasattr(base, "knowledge"):
            raise TypeError(f"tour-replan adapts on a uavbench env, got {type(env).__name__}")
        context = AgentContext.from_env(env)
        know = context.knowledge
        key = self._key(know.prior[0])
        used = episodes = 0
        self._exploring = True
        try:
            used, episodes = self._explore(env, context, key, budget_steps)
        finally:
            self._exploring = False
        mem = self.memory.get(key)
        lost = int((mem.sensor_cell == know.params.n_cells).sum()) if mem is not None else -1
        unsensed = int((~mem.sensed).sum()) if mem is not None else know.params.n_cells
        return {"steps": used, "episodes": episodes, "sensors_lost": lost, "cells_unsensed": unsensed}

    def _explore(self, env: Any, context: AgentContext, key: bytes, budget_steps: int) -> tuple[int, int]:
        know = context.knowledge
        used = episodes = 0
        for _ in range(self.adapt_episodes):
            mem = self.memory.get(key)
            if mem is not None and mem.sensed.all():
                break
            env.reset()
            self.reset(context)
            agents = list(env.possible_agents)
            while env.agents:
                ready = np.array(context.ready[0])
                if used + int(ready.sum()) > budget_steps:
                    break
                actions = self.act(np.zeros((1, len(agents), 1), dtype=np.float32), context)[0]
                env.step({a: int(actions[k]) for k, a in enumerate(agents) if ready[k]})
                used += int(ready.sum())
                cell, sensed = self._known(know, 0)
                self.memory[key] = _Memory(cell.copy(), sensed.copy())
            episodes += 1
            if used >= budget_steps:
                break
        return used, episodes
