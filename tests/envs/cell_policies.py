"""Macro ("fly to cell") policies of the cell-action tests: greedy max-AoI and a masked random one."""

from __future__ import annotations

import numpy as np

_TIE_S = 1e-9


def _in_area_neighbour(cur: int, c: int) -> int:
    """The cell reached by the first of up, right, down, left that stays in the area."""
    col, row = cur % c, cur // c
    if row < c - 1:
        return cur + c
    if col < c - 1:
        return cur + 1
    if row > 0:
        return cur - c
    return cur - 1


class MacroGreedy:
    """greedy-max-aoi (uavbench/agents/references/greedy.py, K = 1) as cell actions: the cell of the sensor with the
    largest AoI (ties: nearest cell, own cell counting 2 moves, then lowest index); a target in its own
    cell is reached by a flight to the first in-area neighbour and back. Privileged: reads `env.sim`."""

    def __init__(self) -> None:
        self.pending: int | None = None

    def __call__(self, env) -> int:
        sim = env.sim
        c = sim.cells_per_side
        cur = int(sim.uav_cell[0, 0])
        if self.pending is not None:
            target, self.pending = self.pending, None
            return target
        sensor_cell = sim.layouts[0].sensor_cell
        aoi = sim.aoi()[0]
        candidates = np.flatnonzero(aoi >= aoi.max() - _TIE_S)
        if candidates.size > 1:
            cells = sensor_cell[candidates]
            dist = np.abs(cells % c - cur % c) + np.abs(cells // c - cur // c)
            dist = np.where(cells == cur, 2, dist)
            candidates = candidates[dist == dist.min()]
        target = int(sensor_cell[candidates[0]])
        if target == cur:
            self.pending = target
            return _in_area_neighbour(cur, c)
        return target


def masked_random(mask: np.ndarray, rng: np.random.Generator) -> int:
    """A cell drawn uniformly among those `mask` allows."""
    return int(rng.choice(np.flatnonzero(mask)))
