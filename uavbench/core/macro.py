"""Cell actions ("fly to cell"): a ready UAV names a target cell and flies there move by move.

`MacroFlight` drives a `BatchedSim` (the one implementation of the dynamics) with the moves of the
x-then-y shortest path to each UAV's target: every move and hover is exactly a per-step move, so
the UAV collects (and, under "discover", senses) every cell it enters. A UAV decides again when it
arrives (its macro decision epoch); a copy's macro step ends at the first epoch at which one of its
UAVs arrives, or when its episode terminates. The simulator, its budget hook and `J` see ordinary
moves: a macro step of m moves costs m simulator moves.

Reward of a macro action (docs/model.md): the sum of the eq. (14) rewards of its moves, paid to the
UAV at its arrival epoch (0 while it flies); at the terminating epoch every UAV is paid what its
unfinished flight earned so far, so an episode's rewards sum to those of the same moves per step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import BatchedSim, current_step_hook
from .grid import ACTION_DOWN, ACTION_LEFT, ACTION_RIGHT, ACTION_UP
from .macro_kernel import fly_kernel

__all__ = ["ACTION_MODES", "CELL_MASKS", "MacroFlight", "MacroResult", "check_action_mode", "check_cell_mask",
           "path_move", "cell_masks", "allowed_cells", "PLACEHOLDER_CELL"]

#: "step": the paper's per-move actions (Discrete(4), the default); "cell": a target cell, Discrete(C*C).
ACTION_MODES: tuple[str, ...] = ("step", "cell")
#: "any": every cell but the UAV's own; "occupied": the cells the agent believes hold a sensor, but its own.
CELL_MASKS: tuple[str, ...] = ("any", "occupied")
#: The one action a flying (not deciding) UAV's mask allows; the env ignores it (as in step mode).
PLACEHOLDER_CELL = 0

def check_action_mode(action_mode: object) -> str:
    """`action_mode` if it is one of `ACTION_MODES`, else a ValueError naming the choices."""
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
    return str(action_mode)


def check_cell_mask(cell_mask: object) -> str:
    """`cell_mask` if it is one of `CELL_MASKS`, else a ValueError naming the choices."""
    if cell_mask not in CELL_MASKS:
        raise ValueError(f"cell_mask must be one of {CELL_MASKS}, got {cell_mask!r}")
    return str(cell_mask)


def path_move(cell: NDArray[np.int64], target: NDArray[np.int64], cells_per_side: int) -> NDArray[np.int64]:
    """The move of the x-then-y shortest path from `cell` to `target` (broadcast): right/left while the
    column differs, then up/down; `up` where the two are equal (never flown: that UAV is not moving)."""
    c = cells_per_side
    dcol = target % c - cell % c
    drow = target // c - cell // c
    return np.where(dcol > 0, ACTION_RIGHT, np.where(dcol < 0, ACTION_LEFT,
                                                 np.where(drow < 0, ACTION_DOWN, ACTION_UP))).astype(np.int64)


def allowed_cells(cell_mask: str, believed_cell: NDArray[np.int64], n_cells: int) -> NDArray[np.bool_]:
    """(B, J) the cells `cell_mask` allows: all ("any") or those holding a sensor by the (B, N) believed
    cells ("occupied"; J = a sensor whose cell is unknown)."""
    b = believed_cell.shape[0]
    if check_cell_mask(cell_mask) == "any":
        return np.ones((b, n_cells), dtype=bool)
    flat = (believed_cell + (n_cells + 1) * np.arange(b)[:, None]).ravel()
    counts = np.bincount(flat, minlength=b * (n_cells + 1)).reshape(b, n_cells + 1)
    return counts[:, :n_cells] > 0


def cell_masks(allowed: NDArray[np.bool_], uav_cell: NDArray[np.int64], deciding: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(B, K, J) action masks from the (B, J) allowed cells, the UAVs' cells and who decides (B, K):
    a deciding UAV may pick an allowed cell but its own (every cell but its own if none is left);
    a flying UAV only `PLACEHOLDER_CELL`. The one rule of every face and of `TorchRLPolicyAgent`."""
    b, k = uav_cell.shape
    masks = np.repeat(np.asarray(allowed, dtype=bool)[:, None, :], k, axis=1)
    rows = np.repeat(np.arange(b), k)
    uavs = np.tile(np.arange(k), b)
    own = uav_cell.reshape(-1)
    masks[rows, uavs, own] = False
    empty = ~masks.any(axis=2)
    if empty.any():
        masks[empty] = True
        eb, ek = np.nonzero(empty)
        masks[eb, ek, uav_cell[eb, ek]] = False
    flying = ~np.asarray(deciding, dtype=bool)
    masks[flying] = False
    masks[flying, PLACEHOLDER_CELL] = True
    return masks


@dataclass
class MacroResult:
    """What one macro step returns; arrays are views of buffers the next step reuses."""

    reward: NDArray[np.float64]       # (B, K) paid at this step (sum of the finished flight's move rewards)
    terminated: NDArray[np.bool_]     # (B,) the episode ended in this step
    dt: NDArray[np.float64]           # (B,) duration of the macro step, s
    moves: NDArray[np.int64]          # (B,) simulator moves the step took (all UAVs)


class MacroFlight:
    """Cell actions over the B copies x K UAVs of `sim` (see the module doc).

    `deciding` (B, K) marks the UAVs whose flight has ended (all of them after a reset); only
    their targets are read. `action_masks()` gives every UAV's allowed cells: a deciding UAV's
    per `cell_mask`, a flying UAV's only `PLACEHOLDER_CELL` (ignored; a mask with one allowed entry
    keeps masked policies defined). Under the "discover" model "occupied" reads the belief
    (`sim.belief`, what the UAVs have sensed over the deployment map), never the true map.
    """

    def __init__(self, sim: BatchedSim, cell_mask: str = "any") -> None:
        self.sim = sim
        self.cell_mask = check_cell_mask(cell_mask)
        b, k, j = sim.n_envs, sim.n_uavs, sim.n_cells
        self.n_actions = j
        self.target = np.zeros((b, k), dtype=np.int64)
        self.deciding = np.ones((b, k), dtype=bool)
        self._pending = np.zeros((b, k))
        self._reward = np.zeros((b, k))
        self._dt = np.zeros(b)
        self._moves = np.zeros(b, dtype=np.int64)
        self._terminated = np.zeros(b, dtype=bool)
        self._result = MacroResult(self._reward, self._terminated, self._dt, self._moves)
        self._rows = np.arange(b)[:, None]

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Forget the flights of the copies selected by `mask` (all by default); call after `sim.reset`."""
        m = slice(None) if mask is None else np.array(mask, dtype=bool)
        self.deciding[m] = True
        self.target[m] = 0
        for arr in (self._pending, self._reward, self._dt, self._moves, self._terminated):
            arr[m] = 0

    # ------------------------------------------------------------------ masks
    def allowed_cells(self) -> NDArray[np.bool_]:
        """(B, J) the cells `cell_mask` allows before the own-cell rule (all, or believed occupied)."""
        return allowed_cells(self.cell_mask, self.sim.belief.cell, self.n_actions)

    def action_masks(self) -> NDArray[np.bool_]:
        """(B, K, J) bool: a deciding UAV's allowed targets (never its own cell; "occupied" falls back
        to "any" when no other cell is believed occupied), a flying UAV's placeholder only."""
        return cell_masks(self.allowed_cells(), self.sim.uav_cell, self.deciding)

    def check(self, targets: ArrayLike, names: Sequence[str] | None = None,
              active: NDArray[np.bool_] | None = None, masks: NDArray[np.bool_] | None = None) -> NDArray[np.int64]:
        """`targets` (B, K) as int64, or a ValueError/TypeError naming the UAV, the cell and the rule
        it breaks (out of range, its own cell, not believed occupied). Flying UAVs' entries only need
        to lie in range. `masks`: `action_masks()` of the current state, when the caller has them."""
        sim = self.sim
        a = np.asarray(targets)
        if a.shape != (sim.n_envs, sim.n_uavs):
            raise ValueError(f"cell actions must have shape (B, K) = {(sim.n_envs, sim.n_uavs)}, got {a.shape}")
        if a.dtype.kind not in "iu":
            raise TypeError(f"cell actions must be integers in 0..{self.n_actions - 1}, got dtype {a.dtype}")
        a = a.astype(np.int64, copy=False)
        selected = np.ones(sim.n_envs, dtype=bool) if active is None else np.asarray(active, dtype=bool)

        def who(b: int, k: int) -> str:
            return names[k] if names is not None and sim.n_envs == 1 else f"UAV {k} of copy {b}"

        bad = ((a < 0) | (a >= self.n_actions)) & selected[:, None]
        if bad.any():
            b, k = np.argwhere(bad)[0]
            raise ValueError(f"cell action of {who(b, k)} must be a cell in 0..{self.n_actions - 1} "
                             f"(row * C + col), got {a[b, k]}")
        masks = self.action_masks() if masks is None else masks
        idx = np.clip(a, 0, self.n_actions - 1)
        forbidden = ~np.take_along_axis(masks, idx[:, :, None], axis=2)[:, :, 0] & self.deciding & selected[:, None]
        if forbidden.any():
            b, k = (int(v) for v in np.argwhere(forbidden)[0])
            cell, c = int(a[b, k]), sim.cells_per_side
            why = ("it is the UAV's own cell" if cell == sim.uav_cell[b, k]
                   else "no sensor is believed to be there (cell_mask='occupied')")
            raise ValueError(f"cell action of {who(b, k)} is cell {cell} (col {cell % c}, row {cell // c}), which its "
                             f"action_mask forbids: {why}")
        return a

    # ------------------------------------------------------------------ step
    def step(self, targets: ArrayLike, *, active: NDArray[np.bool_] | None = None, validate: bool = True,
             names: Sequence[str] | None = None, after_move: Callable[[], None] | None = None,
             masks: NDArray[np.bool_] | None = None) -> MacroResult:
        """Deciding UAVs of the active copies (all by default) take their `targets` (B, K); every active
        copy then flies until one of its UAVs arrives or its episode ends. `after_move` is called after
        every simulator step (e.g. to record trails); `masks` as for `check`."""
        sim = self.sim
        act = np.ones(sim.n_envs, dtype=bool) if active is None else np.array(active, dtype=bool)
        if validate:
            if (act & sim.needs_reset).any():
                raise RuntimeError(f"step() called on copies {np.flatnonzero(act & sim.needs_reset).tolist()[:8]} "
                                   "whose episode has ended: reset them first")
            a = self.check(targets, names, act, masks)
        else:
            a = np.asarray(targets, dtype=np.int64)
        new = self.deciding & act[:, None]
        self.target[new] = a[new]
        self.deciding[new] = False
        self._reward[act] = 0.0
        self._moves[act] = 0
        self._terminated[act] = False
        t0 = sim.t.copy()
        running = act & ~sim.needs_reset
        hook = current_step_hook()
        truth, cell, sensed = sim.belief.kernel_arrays()
        args = (self.target, self.deciding, self._pending, self._reward, self._terminated, self._moves)
        tail = (not sim.belief.full, truth, cell, sensed, sim.cells_per_side, *sim.kernel_args())
        if hook is None and after_move is None:
            fly_kernel(running, *args, False, *tail)          # whole flights, one compiled call
        else:
            while running.any():                              # one metered simulator step at a time
                if hook is not None:
                    hook(int(np.count_nonzero(sim.ready & running[:, None])))
                fly_kernel(running, *args, True, *tail)
                if after_move is not None:
                    after_move()
        self._dt[act] = sim.t[act] - t0[act]
        return self._result
