"""The compiled step of the dynamics: one loop over the B copies, exact event by event.

This is the only implementation of MODEL.md's dynamics; `BatchedSim.step` calls it for every
face of the simulator. It is compiled by Numba (cached on disk after the first call), so the
same code is fast for one copy and for thousands.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["step_kernel"]


@njit(cache=True, nogil=True)
def step_kernel(
    actions,            # (B, K) int64, read for ready UAVs only
    neighbour,          # (J+1, 4) int64 cell reached by each action, J = off the grid
    cell_sensors,       # (B, J+1, cmax) int64 sensors of each cell in upload order, N = padding
    cell_done,          # (B, J+1, cmax) float64 offset of each slot's reception after arrival
    cell_start,         # (B, J+1, cmax) float64 offset of each slot's sampling after arrival
    cell_hover,         # (B, J+1) float64 hover time of each cell
    gen_time,           # (B, N+1) float64 g_i (in/out)
    t,                  # (B,) clock (in/out)
    sum_gen, min_gen,   # (B,) sum and min of g over the N sensors (in/out)
    uav_cell, move_collect, move_oob, move_arrive, move_end, ready,   # (B, K) (in/out)
    moves, oob_moves,   # (B, K) int64 counters (in/out)
    objective_sum, objective_epochs, avg_integral, max_integral, steps,  # (B,) (in/out)
    reward, dt, oob_out, terminated, needs_reset,                        # outputs
    n_sensors, n_cells, move_time, horizon, w_avg, w_max, penalty,
):
    n_envs, n_uavs = actions.shape
    cmax = cell_sensors.shape[2]
    ev_tau = np.empty(n_uavs * cmax)
    ev_gen = np.empty(n_uavs * cmax)
    ev_sensor = np.empty(n_uavs * cmax, dtype=np.int64)
    for b in range(n_envs):
        t0 = t[b]
        # 1. The ready UAVs start their moves.
        for k in range(n_uavs):
            if ready[b, k]:
                target = neighbour[uav_cell[b, k], actions[b, k]]
                off_grid = target == n_cells
                if not off_grid:
                    uav_cell[b, k] = target
                move_collect[b, k] = target
                move_oob[b, k] = off_grid
                move_arrive[b, k] = t0 + move_time
                move_end[b, k] = t0 + move_time + cell_hover[b, target]
                moves[b, k] += 1
                if off_grid:
                    oob_moves[b, k] += 1
        # 2. The next epoch: the earliest end of a move in progress.
        t1 = move_end[b, 0]
        for k in range(1, n_uavs):
            t1 = min(t1, move_end[b, k])
        # 3. The receptions in (t0, t1], in time order (insertion sort: few, nearly sorted).
        n_ev = 0
        for k in range(n_uavs):
            cell = move_collect[b, k]
            arrive = move_arrive[b, k]
            for s in range(cmax):
                sensor = cell_sensors[b, cell, s]
                if sensor == n_sensors:
                    break
                tau = arrive + cell_done[b, cell, s]
                if tau > t0 and tau <= t1:
                    i = n_ev
                    while i > 0 and ev_tau[i - 1] > tau:
                        ev_tau[i] = ev_tau[i - 1]
                        ev_gen[i] = ev_gen[i - 1]
                        ev_sensor[i] = ev_sensor[i - 1]
                        i -= 1
                    ev_tau[i] = tau
                    ev_gen[i] = arrive + cell_start[b, cell, s]
                    ev_sensor[i] = sensor
                    n_ev += 1
        # 4. Apply them one by one, integrating the average and maximum AoI exactly on
        #    [min(t0, T), min(t1, T)]: between receptions every AoI grows with slope 1.
        lo = min(t0, horizon)
        hi = min(t1, horizon)
        avg_int = (hi - lo) * (0.5 * (hi + lo) - sum_gen[b] / n_sensors)
        max_int = 0.0
        current_min = min_gen[b]
        prev = lo
        for e in range(n_ev):
            tau = ev_tau[e]
            seg_end = min(tau, hi)
            if seg_end > prev:
                max_int += (seg_end - prev) * (0.5 * (seg_end + prev) - current_min)
                prev = seg_end
            sensor = ev_sensor[e]
            before = gen_time[b, sensor]
            after = ev_gen[e]
            if after > before:
                gen_time[b, sensor] = after
                sum_gen[b] += after - before
                if tau < hi:
                    avg_int -= (after - before) * (hi - tau) / n_sensors
                if before <= current_min:
                    current_min = gen_time[b, 0]
                    for i in range(1, n_sensors):
                        if gen_time[b, i] < current_min:
                            current_min = gen_time[b, i]
        if hi > prev:
            max_int += (hi - prev) * (0.5 * (hi + prev) - current_min)
        min_gen[b] = current_min
        avg_integral[b] += avg_int
        max_integral[b] += max_int
        # 5. The new epoch: rewards of the UAVs whose move ends now, objective, termination.
        avg_aoi = t1 - sum_gen[b] / n_sensors
        max_aoi = t1 - current_min
        state_reward = w_avg / (1.0 + avg_aoi) + w_max / (1.0 + max_aoi)
        for k in range(n_uavs):
            done = move_end[b, k] <= t1
            ready[b, k] = done
            oob_out[b, k] = done and move_oob[b, k]
            if not done:
                reward[b, k] = 0.0
            elif move_oob[b, k]:
                reward[b, k] = -penalty
            else:
                reward[b, k] = state_reward
        if t1 <= horizon:
            objective_sum[b] += w_avg * avg_aoi + w_max * max_aoi
            objective_epochs[b] += 1
        steps[b] += 1
        terminated[b] = t1 >= horizon
        if t1 >= horizon:
            needs_reset[b] = True
        dt[b] = t1 - t0
        t[b] = t1
