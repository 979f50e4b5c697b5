"""The state of B environments x K UAVs, and the step of docs/model.md's dynamics over all of them.

Every face of the simulator (PettingZoo, Gymnasium, the vector env) steps this class. The
state is a set of NumPy arrays; `step` advances every environment to its next decision epoch,
the end of the earliest move in progress, applying every packet received on the way and
integrating the average and maximum AoI exactly over the elapsed time (`kernel.step_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .belief import KnowledgeView, SensorBelief
from .grid import HANGAR_CELL, neighbour_table, validate_positions
from . import kernel as K
from .layout import Layout, compile_layout
from .params import SystemParams

__all__ = ["BatchedSim", "StepResult", "StepHook", "set_step_hook", "current_step_hook"]

#: Called before every `BatchedSim.step` of the process with the decisions it takes (the ready UAVs over
#: all copies); may raise to refuse the step. The harness's step meter is one (bench/protocol/budget.py).
StepHook = Callable[[int], None]
_step_hook: StepHook | None = None


def current_step_hook() -> StepHook | None:
    """The step hook installed now (None: none); callers that step the kernel themselves call it first."""
    return _step_hook


def set_step_hook(hook: StepHook | None) -> StepHook | None:
    """Install `hook` (None: none) for every simulator of this process; returns the one it replaces."""
    global _step_hook
    previous, _step_hook = _step_hook, hook
    return previous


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

    `priors` (one (N, 2) deployment layout per copy) switches on the "discover" information model:
    `belief` (core/belief.py) then starts from the priors and learns the true layouts only where
    the UAVs sense. Without priors the belief is the true map (full information).
    """

    def __init__(self, layouts: Sequence[ArrayLike | Layout], params: SystemParams, n_uavs: int = 1, *,
                 priors: Sequence[ArrayLike] | None = None) -> None:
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
        self._compile(layouts, priors)
        self._allocate()

    # ------------------------------------------------------------------ layouts
    def _compile(self, layouts: Sequence[ArrayLike | Layout], priors: Sequence[ArrayLike] | None) -> None:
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
        self._cell_sched = np.stack(                                                     # (B, J+1, c, 2)
            [np.stack([lay.cell_start_offset, lay.cell_done_offset], axis=-1) for lay in compiled]
        )
        self._cell_hover = np.stack([lay.cell_hover for lay in compiled])              # (B, J+1)
        self.cell_count = np.stack([lay.cell_count for lay in compiled])               # (B, J+1)
        truth_cell = np.stack([lay.sensor_cell for lay in compiled])                    # (B, N)
        if priors is None:
            self.belief = SensorBelief([lay.positions for lay in compiled], truth_cell, self.params, "full")
        else:
            if len(priors) != self.n_envs:
                raise ValueError(f"priors holds {len(priors)} layouts, expected one per copy ({self.n_envs})")
            checked = [validate_positions(p, self.params, name=f"priors[{i}]") for i, p in enumerate(priors)]
            self.belief = SensorBelief(checked, truth_cell, self.params, "discover")

    @property
    def cell_sensors(self) -> NDArray[np.int64]:
        """(B, J+1, cmax) the true sensors of each cell in upload order (N = padding); read-only use."""
        return self._cell_sensors

    def set_layouts(self, layouts: Sequence[ArrayLike | Layout], *, priors: Sequence[ArrayLike] | None = None) -> None:
        """Replace the layouts (same B and N) and their priors (None: full information); call `reset` afterwards."""
        if len(layouts) != self.n_envs:
            raise ValueError(f"expected {self.n_envs} layouts, got {len(layouts)}")
        n_before = self.n_sensors
        self._compile(layouts, priors)
        if self.n_sensors != n_before:
            raise ValueError(f"layouts must keep N = {n_before} sensors, got {self.n_sensors}")
        self._allocate()

    def _allocate(self) -> None:
        b, k, n = self.n_envs, self.n_uavs, self.n_sensors
        # Packed state (few arrays make a cheap kernel call); the named attributes are views.
        self._env_f = np.zeros((b, 7))
        self._env_i = np.zeros((b, 2), dtype=np.int64)
        self._env_b = np.zeros((b, 2), dtype=bool)
        self._uav_f = np.zeros((b, k, 3))
        self._uav_i = np.zeros((b, k, 4), dtype=np.int64)
        self._uav_b = np.zeros((b, k, 3), dtype=bool)
        self.gen_time = np.zeros((b, n + 1))              # g_i; column N is the padding sensor
        self.gen_time[:, n] = np.inf
        self._all_active = np.ones(b, dtype=bool)
        self._bind_views()
        p = self.params
        self._consts = np.array(
            [n, self.n_cells, p.move_time_s, p.horizon_s, p.weight_avg_aoi, p.weight_max_aoi, p.out_of_area_penalty]
        )
        self.reset()
        self.needs_reset[:] = True

    def _bind_views(self) -> None:
        """Name the columns of the packed state arrays (views: writing one writes the state)."""
        self.t = self._env_f[:, K.ENV_T]                  # clock at the current epoch, s
        self.sum_gen_time = self._env_f[:, K.ENV_SUM_GEN]  # sum of g_i over the N sensors
        self.min_gen_time = self._env_f[:, K.ENV_MIN_GEN]  # min of g_i over the N sensors
        self.objective_sum = self._env_f[:, K.ENV_OBJECTIVE]
        self.avg_aoi_integral = self._env_f[:, K.ENV_AVG_INT]
        self.max_aoi_integral = self._env_f[:, K.ENV_MAX_INT]
        self.dt = self._env_f[:, K.ENV_DT]                 # duration of the last step, s
        self.objective_epochs = self._env_i[:, K.ENV_EPOCHS]
        self.steps = self._env_i[:, K.ENV_STEPS]
        self.terminated = self._env_b[:, K.ENV_TERMINATED]
        self.needs_reset = self._env_b[:, K.ENV_NEEDS_RESET]
        self.move_arrive = self._uav_f[:, :, K.UAV_ARRIVE]
        self.move_end = self._uav_f[:, :, K.UAV_END]
        self._reward = self._uav_f[:, :, K.UAV_REWARD]
        self.uav_cell = self._uav_i[:, :, K.UAV_CELL]      # cell at the end of the move in progress
        self.move_collect = self._uav_i[:, :, K.UAV_COLLECT]  # cell it collects, J = nothing
        self.moves = self._uav_i[:, :, K.UAV_MOVES]
        self.oob_moves = self._uav_i[:, :, K.UAV_OOB_MOVES]
        self.move_oob = self._uav_b[:, :, K.UAV_OOB]
        self.ready = self._uav_b[:, :, K.UAV_READY]
        self._oob_out = self._uav_b[:, :, K.UAV_OOB_OUT]
        self._result = StepResult(self._reward, self.terminated, self.dt, self._oob_out)

    _VIEWS = (
        "t", "sum_gen_time", "min_gen_time", "objective_sum", "avg_aoi_integral", "max_aoi_integral", "dt",
        "objective_epochs", "steps", "terminated", "needs_reset", "move_arrive", "move_end", "_reward",
        "uav_cell", "move_collect", "moves", "oob_moves", "move_oob", "ready", "_oob_out", "_result",
    )

    def __getstate__(self) -> dict:
        """Pickle the packed arrays only; the named views are rebuilt on unpickling (and deepcopy)."""
        return {key: value for key, value in self.__dict__.items() if key not in self._VIEWS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    # ------------------------------------------------------------------ reset
    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Put the copies selected by `mask` (all by default) back at t = 0, UAVs at the hangar."""
        m = slice(None) if mask is None else np.array(mask, dtype=bool)  # a copy: mask may be a view of our state
        for packed in (self._env_f, self._env_i, self._env_b, self._uav_f, self._uav_i, self._uav_b):
            packed[m] = 0
        self.gen_time[m, : self.n_sensors] = 0.0
        self.uav_cell[m] = HANGAR_CELL
        self.move_collect[m] = self.n_cells
        self.ready[m] = True
        self.belief.reset(None if mask is None else m)

    def knowledge(self) -> KnowledgeView:
        """What an agent may know of the copies (live read-only views; no simulator, no true layouts)."""
        bel = self.belief
        return KnowledgeView(self.params, t=self.t, uav_cell=self.uav_cell, ready=self.ready, gen_time=self.gen_time,
                             prior=bel.prior, prior_cell=bel.prior_cell, sensor_cell=bel.cell, sensed=bel.sensed,
                             information=bel.information)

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
        """(B,) paper objective J (eq. 9) over the epochs so far with t_z <= T (NaN before the first)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.objective_epochs > 0, self.objective_sum / np.maximum(self.objective_epochs, 1), np.nan)

    @property
    def time_avg_aoi(self) -> NDArray[np.float64]:
        """(B,) (1/T) * integral of the average AoI over [0, min(t, T)]."""
        return self.avg_aoi_integral / self.params.horizon_s

    @property
    def time_max_aoi(self) -> NDArray[np.float64]:
        """(B,) (1/T) * integral of the maximum AoI over [0, min(t, T)]."""
        return self.max_aoi_integral / self.params.horizon_s

    # ------------------------------------------------------------------ step
    def kernel_args(self) -> tuple:
        """The arrays `kernel.step_kernel` takes after `actions, active` (the state, updated in place), for
        compiled drivers in the core (`macro_kernel.fly_kernel`); nothing else should write them."""
        return (self._neighbour, self._cell_sensors, self._cell_sched, self._cell_hover, self.gen_time, self._env_f,
                self._env_i, self._env_b, self._uav_f, self._uav_i, self._uav_b, self._consts)

    def validate_actions(self, actions: ArrayLike) -> NDArray[np.int64]:
        """Check an action array of shape (B, K) for the ready UAVs; entries of busy UAVs are ignored."""
        a = np.asarray(actions)
        if a.shape != (self.n_envs, self.n_uavs):
            raise ValueError(f"actions must have shape (B, K) = {(self.n_envs, self.n_uavs)}, got {a.shape}")
        if a.dtype.kind not in "iu":
            if a.dtype.kind == "f" and np.isnan(a).any():
                b, k = np.argwhere(np.isnan(a))[0]
                raise ValueError(f"action of UAV {k} in env {b} is NaN; actions must be integers in 0..3")
            raise TypeError(f"actions must be integers in 0..3 (an integer array), got dtype {a.dtype}")
        a = a.astype(np.int64, copy=False)
        bad = self.ready & ((a < 0) | (a > 3))
        if bad.any():
            b, k = np.argwhere(bad)[0]
            raise ValueError(f"action of UAV {k} in env {b} must be in 0..3, got {a[b, k]}")
        return a

    def _refuse(self) -> None:
        raise RuntimeError(
            f"step() called on env(s) {np.flatnonzero(self.needs_reset).tolist()[:8]} that need reset(): "
            "call reset() first, and again after an episode has terminated"
        )

    def step(self, actions: ArrayLike, *, validate: bool = True, active: NDArray[np.bool_] | None = None) -> StepResult:
        """Apply the actions (B, K) of ready UAVs and advance every copy to its next epoch.

        `active` (B,) bool: step only these copies and leave the others exactly as they are (their
        state and last results; a copy that needs a reset may be inactive). None: every copy.
        """
        act = self._all_active if active is None else np.asarray(active, dtype=bool)
        if _step_hook is not None:
            _step_hook(int(np.count_nonzero(self.ready if active is None else self.ready & act[:, None])))
        if validate:
            if (self.needs_reset & act).any():
                self._refuse()
            a = self.validate_actions(actions)
        else:
            a = np.asarray(actions, dtype=np.int64)
        stepped = K.step_kernel(
            a, act, self._neighbour, self._cell_sensors, self._cell_sched, self._cell_hover, self.gen_time,
            self._env_f, self._env_i, self._env_b, self._uav_f, self._uav_i, self._uav_b, self._consts,
        )
        if not stepped:
            self._refuse()
        self.belief.sense(self.uav_cell, self.ready if active is None else self.ready & act[:, None], self._oob_out)
        return self._result
