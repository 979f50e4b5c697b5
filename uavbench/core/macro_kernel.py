"""The compiled flight of cell actions: each copy's UAVs fly their x-then-y paths through `step_kernel`.

`fly_kernel` calls the one step of the dynamics (`kernel.step_kernel`) on one copy at a time, with
the moves of the shortest paths to the UAVs' targets, senses what they reach (`belief.sense_kernel`,
under "discover"), and stops a copy at the first epoch at which one of its UAVs arrives or its
episode ends. `one_move=True` takes at most one simulator step per copy, so that a caller can meter
every step (the harness's budget) or record the trails; the rule is the same either way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import kernel as K
from .belief import sense_kernel

__all__ = ["fly_kernel"]


@njit(cache=True, nogil=True)
def _path_move(cell, target, c):
    """x-then-y: right/left while the column differs, then up (0) / down (1)."""
    dcol = target % c - cell % c
    if dcol > 0:
        return 3
    if dcol < 0:
        return 2
    if target // c < cell // c:
        return 1
    return 0


@njit(cache=True, nogil=True)
def fly_kernel(
    running,        # (B,) bool in/out: the copies still flying this macro step
    target,         # (B, K) int64 each UAV's target cell
    deciding,       # (B, K) bool in/out: set where a UAV arrives
    pending,        # (B, K) float64 in/out: rewards of the flights in progress
    reward,         # (B, K) float64 out: paid at arrival (and to every UAV at termination)
    terminated,     # (B,) bool out: set where the episode ends
    moves,          # (B,) int64 in/out: simulator moves taken
    one_move,       # bool: at most one simulator step per copy
    sense,          # bool: apply sensing ("discover" model)
    truth_cell, belief_cell, sensed,  # belief arrays (sense_kernel's)
    cells_per_side,
    neighbour, cell_sensors, cell_sched, cell_hover, gen_time, env_f, env_i, env_b, uav_f, uav_i, uav_b, consts,
):
    """Fly every running copy until one of its UAVs arrives or its episode ends (see the module doc)."""
    n_envs, n_uavs = target.shape
    n_cells = int(consts[K.N_CELLS])
    act = np.ones(1, dtype=np.bool_)
    a = np.zeros((1, n_uavs), dtype=np.int64)
    for b in range(n_envs):
        while running[b]:
            for k in range(n_uavs):
                if uav_b[b, k, K.UAV_READY]:
                    a[0, k] = _path_move(uav_i[b, k, K.UAV_CELL], target[b, k], cells_per_side)
                    moves[b] += 1
            s = slice(b, b + 1)
            K.step_kernel(a, act, neighbour, cell_sensors[s], cell_sched[s], cell_hover[s], gen_time[s],
                          env_f[s], env_i[s], env_b[s], uav_f[s], uav_i[s], uav_b[s], consts)
            if sense:
                sense_kernel(uav_i[s, :, K.UAV_CELL], uav_b[s, :, K.UAV_READY], uav_b[s, :, K.UAV_OOB_OUT],
                             truth_cell[s], belief_cell[s], sensed[s], n_cells)
            ended = env_b[b, K.ENV_TERMINATED]
            stop = ended
            for k in range(n_uavs):
                pending[b, k] += uav_f[b, k, K.UAV_REWARD]
                arrived = uav_b[b, k, K.UAV_READY] and uav_i[b, k, K.UAV_CELL] == target[b, k]
                if arrived:
                    deciding[b, k] = True
                    stop = True
                if arrived or ended:
                    reward[b, k] = pending[b, k]
                    pending[b, k] = 0.0
            if ended:
                terminated[b] = True
            if stop:
                running[b] = False
            if one_move:
                break
