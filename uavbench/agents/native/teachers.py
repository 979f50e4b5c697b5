"""Teachers of the imitation phase: rules whose choices the cell picker learns to copy before PPO.

* `GreedyTeacher`: the paper's greedy max-AoI rule, read from the observation itself (the
  candidate of largest max-AoI; ties to the fewest moves, then the lowest cell index).
* `TourTeacher`: the next cell of a short closed tour over the occupied cells of the copy's
  layout (OR-Tools, light search settings), from wherever the UAV is: the successor of its cell
  on the tour, or, off the tour (the hangar), the tour cell nearest to it. Pre-training knows the
  train tasks' layouts; the student still sees observations only, and never a test layout's tour.

A teacher labels the decisions of the student's own rollouts (DAgger): `prepare` is called with
the layouts of a rollout's copies, `label(inputs)` gives the teacher's slot of every decision
(-1 when the teacher's cell is not among the student's candidates: ignored by the loss).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from ...core.layout import Layout
from ...core.params import SystemParams
from ...core.grid import manhattan

__all__ = ["Teacher", "GreedyTeacher", "TourTeacher", "TEACHERS", "make_teacher"]

TEACHERS: tuple[str, ...] = ("greedy", "tour")
_TIE = 1e-9


class Teacher:
    """Base: no preparation; subclasses implement `label`."""

    name = ""

    def prepare(self, controller, layouts: Sequence[Layout], params: SystemParams) -> None:
        return None

    def label(self, inputs: dict[str, NDArray]) -> NDArray[np.int64]:
        raise NotImplementedError


class GreedyTeacher(Teacher):
    """The candidate of largest max-AoI (ties within 1 ns of AoI: fewest moves, then lowest slot)."""

    name = "greedy"

    def label(self, inputs: dict[str, NDArray]) -> NDArray[np.int64]:
        features, valid = inputs["cells"], inputs["valid"]
        mx = np.where(valid, features[..., 0].astype(np.float64), -np.inf)
        top = mx >= mx.max(axis=1, keepdims=True) - _TIE
        dist = np.where(top, features[..., 5], np.inf)
        return dist.argmin(axis=1).astype(np.int64)


class TourTeacher(Teacher):
    """The next cell of a short tour of the copy's layout (see the module doc); tours cached per layout."""

    name = "tour"

    def __init__(self, *, time_limit_s: float = 0.2, solution_limit: int = 5, polish_kicks: int = 0) -> None:
        self.options = dict(time_limit_s=time_limit_s, solution_limit=solution_limit, polish_kicks=polish_kicks)
        self._cache: dict[bytes, NDArray[np.int64]] = {}

    def successor(self, layout: Layout, params: SystemParams) -> NDArray[np.int64]:
        """(J,) the teacher's next cell from every cell."""
        key = layout.positions.tobytes()
        table = self._cache.get(key)
        if table is None:
            from ..references.tour import plan_cycle

            cycle = plan_cycle(layout, params, **self.options)
            cells = np.arange(params.n_cells)
            nearest = cycle[np.argmin(manhattan(cells[:, None], cycle[None, :], params.cells_per_side), axis=1)]
            table = nearest.astype(np.int64)
            table[cycle] = np.roll(cycle, -1)
            self._cache[key] = table
        return table

    def prepare(self, controller, layouts: Sequence[Layout], params: SystemParams) -> None:
        controller.successor = np.stack([self.successor(lay, params) for lay in layouts])

    def label(self, inputs: dict[str, NDArray]) -> NDArray[np.int64]:
        return inputs["label"]


def make_teacher(name: str | None) -> Teacher | None:
    """The teacher called `name` ("greedy", "tour") or None."""
    if name is None:
        return None
    if name == "greedy":
        return GreedyTeacher()
    if name == "tour":
        return TourTeacher()
    raise ValueError(f"teacher must be one of {TEACHERS} or None, got {name!r}")
