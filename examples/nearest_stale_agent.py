"""A third-party agent, written the way a newcomer would: `NearestStaleAgent`.

It is *not* privileged: it never reads the sensor map, only its observations. It acts from the
paper observation (`obs_mode = "paper"`), whose row for UAV k of copy b is

    obs[b, k] = [ AoI_i / T            for the N sensors
                  (c_j - p_k) / L      x then y for each of the J = C * C cells (interleaved)
                  remaining time / T
                  (p_k' - p_k) / L     x then y for each other UAV (only when K > 1) ]

The trick: the agent does not know which sensor sits in which cell, but it can *learn* it. When
a UAV enters a cell it uploads the packets of the sensors there, so their AoI falls; every other
sensor's AoI grows by exactly the time that passed. A sensor whose AoI fell since the last
decision is therefore in the cell of a UAV that has just finished its move (with one UAV, in its
cell; with several arriving at once the agent guesses and corrects itself later).

Policy, at every decision of a ready UAV:
  * the value of a cell is the largest AoI of the sensors known to be in it; a cell never
    visited may hide sensors not located yet, so its value is the largest AoI of those;
  * the UAV flies toward the cell of highest value / (1 + moves to reach it) (stale and near),
    x first then y; a cell another UAV of the copy chose this epoch is skipped.
At t = 0 nothing is stale and nothing is known, so it first sweeps the nearest unvisited
cells: exploring and exploiting are the same rule.

Submit it (see docs/submit.md):

    uavbench submit examples/nearest_stale_agent.py:NearestStaleAgent --name nearest-stale --tier smoke
"""

from __future__ import annotations

import numpy as np

from uavbench.agents import Agent, AgentContext
from uavbench.tasks import task_spec

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3


class NearestStaleAgent(Agent):
    """Fly to the most stale cell, discounted by distance; learn the sensor map from AoI drops."""

    name = "nearest-stale"
    privileged = False  # reads observations only (never `context.world`)
    obs_mode = "paper"

    def __init__(self, explore_bonus: float = 1e-3) -> None:
        # A small value given to unvisited cells so that the t = 0 sweep goes somewhere.
        self.explore_bonus = float(explore_bonus)

    def reset(self, context: AgentContext) -> None:
        # The number of sensors and the grid size are public facts of the task (`uavbench tasks`
        # prints them); they tell us how to cut the observation vector. The positions are not used.
        spec = task_spec(context.task_id)
        self.n, self.c = spec.n_sensors, spec.cells_per_side
        self.j = self.c * self.c
        b = context.n_envs
        self.sensor_cell = np.full((b, self.n), -1, dtype=np.int64)  # learned map, -1 = unknown
        self.visited = np.zeros((b, self.j), dtype=bool)
        self.prev_aoi: np.ndarray | None = None  # (B, N) AoI / T at the previous decision
        self.prev_remaining: np.ndarray | None = None  # (B,) remaining time / T then

    def act(self, obs: np.ndarray, context: AgentContext) -> np.ndarray:
        n, j = self.n, self.j
        aoi = obs[:, 0, :n].astype(np.float64)  # every UAV sees the same AoI vector
        offsets = obs[:, :, n : n + 2 * j].reshape(obs.shape[0], obs.shape[1], j, 2)
        remaining = obs[:, 0, n + 2 * j].astype(np.float64)
        moves = np.abs(offsets).sum(axis=-1) * self.c  # (B, K, J) moves to every cell
        here = moves.argmin(axis=-1)  # (B, K) the cell each UAV is in (or flying to)
        ready = np.asarray(context.ready)

        for b in range(obs.shape[0]):
            self.visited[b, here[b]] = True
            if self.prev_aoi is not None and remaining[b] <= self.prev_remaining[b]:  # not a new episode
                elapsed = self.prev_remaining[b] - remaining[b]
                read = aoi[b] < self.prev_aoi[b] + elapsed - 1e-4  # AoI fell: uploaded just now
                arrived = here[b, ready[b]]  # the cells of the UAVs that just finished a move
                # A sensor we placed in one of those cells that was not read is not there after all.
                wrong = ~read & np.isin(self.sensor_cell[b], arrived)
                self.sensor_cell[b, wrong] = -1
                # The sensors read are in one of those cells. With one arrival that is certain; with
                # several we guess the first, and the rule above corrects a wrong guess later.
                self.sensor_cell[b, read & (self.sensor_cell[b] < 0)] = arrived[0] if arrived.size else -1
        self.prev_aoi, self.prev_remaining = aoi, remaining

        actions = np.zeros(ready.shape, dtype=np.int64)  # busy UAVs: ignored by the simulator
        chosen: dict[int, list[int]] = {}  # copy -> targets picked this epoch by other UAVs
        for b, k in zip(*np.nonzero(ready)):
            value = np.zeros(j)
            known = self.sensor_cell[b] >= 0
            np.maximum.at(value, self.sensor_cell[b, known], aoi[b, known])
            if not known.all():  # unvisited cells may hide the sensors not located yet
                hidden = aoi[b, ~known].max() + self.explore_bonus
                value[~self.visited[b]] = np.maximum(value[~self.visited[b]], hidden)
            score = value / (1.0 + moves[b, k]) - 1e-9 * moves[b, k]  # ties: the nearest cell
            score[here[b, k]] = -np.inf  # we have just read it; a move must leave anyway
            score[chosen.get(b, [])] = -np.inf  # leave the cells other UAVs chose to them
            target = int(score.argmax())
            chosen.setdefault(b, []).append(target)
            dx, dy = offsets[b, k, target]
            eps = 0.25 / self.c  # offsets are multiples of 1 / C
            actions[b, k] = RIGHT if dx > eps else LEFT if dx < -eps else UP if dy > eps else DOWN
        return actions
