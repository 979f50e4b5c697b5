"""What the operator knows of the sensor map: the deployment prior, corrected where a UAV has sensed.

The information model of the `-v1` tasks (docs/model.md, "Information model"): an agent is given
the pre-disaster layout (the deployment map an operator has) and learns the post-disaster layout
only through what its UAVs sense. A UAV senses the cell it hovers over when its move into that
cell ends (the same hover that collects the cell's packets): from then on, for that copy's
episode, the belief knows which sensors are in the cell (they are *found* there) and that the
prior's other sensors of that cell are not (they become *lost*: location unknown). A fleet
shares one belief. Every episode starts again from the prior: carrying knowledge across
episodes is the agent's own job.

`SensorBelief` holds the arrays of B copies; `BatchedSim` owns one and updates it after every
step. Under full information (the `-v0` tasks) the prior *is* the truth and every cell counts
as sensed, so the belief equals the map and one code path serves both models.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .grid import cell_of
from .params import SystemParams

__all__ = ["SensorBelief", "KnowledgeView", "INFORMATION_MODELS", "check_information", "sense_kernel"]

#: "full": the agent's map is the true map (v0). "discover": the deployment prior, corrected by sensing (v1).
INFORMATION_MODELS: tuple[str, ...] = ("full", "discover")


def check_information(information: str) -> str:
    """Return `information` if it names an information model, else a ValueError listing them."""
    if information not in INFORMATION_MODELS:
        raise ValueError(f"information must be one of {INFORMATION_MODELS}, got {information!r}")
    return information


@njit(cache=True, nogil=True)
def sense_kernel(uav_cell, ready, oob, true_cell, belief_cell, sensed, n_cells):
    """Mark the cells the ready (just arrived, in-area) UAVs hover over as sensed; correct the belief there."""
    n_envs, n_uavs = uav_cell.shape
    n_sensors = true_cell.shape[1]
    changed = False
    for b in range(n_envs):
        fresh = False
        for k in range(n_uavs):
            if ready[b, k] and not oob[b, k]:
                cell = uav_cell[b, k]
                if not sensed[b, cell]:
                    sensed[b, cell] = True
                    fresh = True
        if not fresh:
            continue
        changed = True
        for i in range(n_sensors):
            believed = belief_cell[b, i]
            if believed < n_cells and sensed[b, believed] and true_cell[b, i] != believed:
                belief_cell[b, i] = n_cells          # the prior said here; it is not: lost
            if sensed[b, true_cell[b, i]]:
                belief_cell[b, i] = true_cell[b, i]  # found where it truly is
    return changed


class SensorBelief:
    """The belief of B copies: each sensor's believed cell (J = lost, location unknown) and the sensed cells.

    `prior` holds each copy's deployment layout ((N, 2) metres); `truth_cell` the true cell of
    every sensor (owned by the simulator, never handed out). With `information="full"` the
    belief is the truth from the start and `sense` changes nothing.
    """

    def __init__(self, priors: Sequence[NDArray[np.float64]], truth_cell: NDArray[np.int64], params: SystemParams,
                 information: str) -> None:
        self.information = check_information(information)
        n_envs, n_sensors = truth_cell.shape
        if len(priors) != n_envs:
            raise ValueError(f"expected {n_envs} prior layouts (one per copy), got {len(priors)}")
        prior = np.stack([np.asarray(p, dtype=np.float64) for p in priors])
        if prior.shape != (n_envs, n_sensors, 2):
            raise ValueError(f"prior layouts must have shape (N, 2) = ({n_sensors}, 2) each, got {prior.shape[1:]}")
        self.n_cells = params.n_cells
        self.prior = prior
        self.prior.setflags(write=False)
        self.prior_cell = np.stack([cell_of(p, params) for p in prior]).astype(np.int64)
        self.prior_cell.setflags(write=False)
        self._truth_cell = truth_cell
        self.cell = np.zeros((n_envs, n_sensors), dtype=np.int64)
        self.sensed = np.zeros((n_envs, self.n_cells + 1), dtype=bool)
        self.reset()

    @property
    def full(self) -> bool:
        """Whether the belief is the truth by construction (full information)."""
        return self.information == "full"

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Back to the prior for the copies in `mask` (all by default): nothing sensed yet."""
        m = slice(None) if mask is None else np.array(mask, dtype=bool)
        if self.full:
            self.cell[m] = self._truth_cell[m]
            self.sensed[m, : self.n_cells] = True
        else:
            self.cell[m] = self.prior_cell[m]
            self.sensed[m] = False

    def sense(self, uav_cell: NDArray[np.int64], ready: NDArray[np.bool_], oob: NDArray[np.bool_]) -> bool:
        """Apply what the UAVs that just arrived sensed; True when a cell was sensed for the first time."""
        if self.full:
            return False
        return bool(sense_kernel(uav_cell, ready, oob, self._truth_cell, self.cell, self.sensed, self.n_cells))

    def kernel_arrays(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """(truth cell, belief cell, sensed): the arrays `sense_kernel` updates, for compiled callers in the core."""
        return self._truth_cell, self.cell, self.sensed



def _frozen(arr: NDArray) -> NDArray:
    view = arr.view()
    view.flags.writeable = False
    return view


class KnowledgeView:
    """What every agent may know of B copies besides its observations: read-only views, no simulator.

    The operator's knowledge: the clock, where the UAVs are and which are ready, when each
    sensor's freshest packet was generated (the network receives it), the deployment map and the
    belief built from it by sensing. Under full information (v0) the belief is the true map. It
    holds arrays only (never the simulator or its true layouts), so nothing reachable from it
    reveals what the UAVs have not sensed. Read it again after every step; do not keep arrays.
    """

    def __init__(self, params: SystemParams, *, t: NDArray, uav_cell: NDArray, ready: NDArray, gen_time: NDArray,
                 prior: NDArray, prior_cell: NDArray, sensor_cell: NDArray, sensed: NDArray, information: str) -> None:
        self.params = params
        self.information = check_information(information)
        self._t, self._uav_cell, self._ready, self._gen_time = t, uav_cell, ready, gen_time
        self._prior, self._prior_cell, self._cell, self._sensed = prior, prior_cell, sensor_cell, sensed

    @property
    def n_envs(self) -> int:
        return int(self._cell.shape[0])

    @property
    def n_uavs(self) -> int:
        return int(self._uav_cell.shape[1])

    @property
    def n_sensors(self) -> int:
        return int(self._cell.shape[1])

    @property
    def cells_per_side(self) -> int:
        return self.params.cells_per_side

    @property
    def t(self) -> NDArray[np.float64]:
        """(B,) clock at the current decision epoch, s."""
        return _frozen(self._t)

    @property
    def uav_cell(self) -> NDArray[np.int64]:
        """(B, K) flat cell of each UAV (for a busy UAV: the cell it is flying to)."""
        return _frozen(self._uav_cell)

    @property
    def ready(self) -> NDArray[np.bool_]:
        """(B, K) the UAVs that decide at this epoch."""
        return _frozen(self._ready)

    @property
    def gen_time(self) -> NDArray[np.float64]:
        """(B, N) generation time of the freshest packet received from each sensor, s."""
        return _frozen(self._gen_time[:, : self.n_sensors])

    def aoi(self) -> NDArray[np.float64]:
        """(B, N) AoI of every sensor now, s (a new array)."""
        return self._t[:, None] - self._gen_time[:, : self.n_sensors]

    @property
    def prior(self) -> NDArray[np.float64]:
        """(B, N, 2) the deployment map each copy's agent was given, metres (the true map under "full")."""
        return _frozen(self._prior)

    @property
    def prior_cell(self) -> NDArray[np.int64]:
        """(B, N) the cell the deployment map puts each sensor in."""
        return _frozen(self._prior_cell)

    @property
    def sensor_cell(self) -> NDArray[np.int64]:
        """(B, N) the cell the belief puts each sensor in: J (= C * C) for a lost sensor (location unknown)."""
        return _frozen(self._cell)

    @property
    def sensed(self) -> NDArray[np.bool_]:
        """(B, J) the cells whose contents are known this episode (all of them under full information)."""
        return _frozen(self._sensed[:, : self.params.n_cells])

    def counts(self) -> NDArray[np.int64]:
        """(B, J) believed number of sensors in each cell."""
        j = self.params.n_cells
        out = np.zeros((self.n_envs, j + 1), dtype=np.int64)
        np.add.at(out, (np.arange(self.n_envs)[:, None], self._cell), 1)
        return out[:, :j]

    def lost(self) -> NDArray[np.bool_]:
        """(B, N) the sensors the prior put in a sensed cell where they were not found."""
        return self._cell == self.params.n_cells
