"""The compiled step of the dynamics: one loop over the B copies, exact event by event.

This is the only implementation of docs/model.md's dynamics; `BatchedSim.step` calls it for every
face of the simulator. It is compiled by Numba (cached on disk after the first call), so the
same code is fast for one copy and for thousands.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["step_kernel"]


# Column layout of the packed state arrays (named views of them live on `BatchedSim`).
ENV_T, ENV_SUM_GEN, ENV_MIN_GEN, ENV_OBJECTIVE, ENV_AVG_INT, ENV_MAX_INT, ENV_DT = range(7)
ENV_EPOCHS, ENV_STEPS = range(2)
ENV_TERMINATED, ENV_NEEDS_RESET = range(2)
UAV_ARRIVE, UAV_END, UAV_REWARD = range(3)
UAV_CELL, UAV_COLLECT, UAV_MOVES, UAV_OOB_MOVES = range(4)
UAV_OOB, UAV_READY, UAV_OOB_OUT = range(3)
SCHED_START, SCHED_DONE = range(2)
#: Move ends closer than this (s) are one decision epoch.
SAME_EPOCH_S = 1e-9
N_SENSORS, N_CELLS, MOVE_TIME, HORIZON, W_AVG, W_MAX, PENALTY = range(7)


@njit(cache=True, nogil=True)
def step_kernel(
    actions,        # (B, K) int64, read for ready UAVs only
    active,         # (B,) bool: the copies to step; the others are left exactly as they are
    neighbour,      # (J+1, 4) int64 cell reached by each action, J = off the grid
    cell_sensors,   # (B, J+1, cmax) int64 sensors of each cell in upload order, N = padding
    cell_sched,     # (B, J+1, cmax, 2) float64 sampling and reception offsets of each slot after arrival
    cell_hover,     # (B, J+1) float64 hover time of each cell
    gen_time,       # (B, N+1) float64 g_i (in/out)
    env_f,          # (B, 7) float64 per-copy state, columns ENV_*
    env_i,          # (B, 2) int64 per-copy counters
    env_b,          # (B, 2) bool per-copy flags
    uav_f,          # (B, K, 3) float64 per-UAV times and reward
    uav_i,          # (B, K, 4) int64 per-UAV cells and counters
    uav_b,          # (B, K, 3) bool per-UAV flags
    consts,         # (7,) float64 N, J, phi + l/v, T, eps1, eps2, e
):
    """Advance every active copy to its next decision epoch; False (and nothing done) if one needs a reset."""
    n_envs, n_uavs = actions.shape
    for b in range(n_envs):  # refuse to step at all while an active copy needs a reset
        if active[b] and env_b[b, ENV_NEEDS_RESET]:
            return False
    cmax = cell_sensors.shape[2]
    n_sensors = int(consts[N_SENSORS])
    n_cells = int(consts[N_CELLS])
    move_time = consts[MOVE_TIME]
    horizon = consts[HORIZON]
    w_avg = consts[W_AVG]
    w_max = consts[W_MAX]
    penalty = consts[PENALTY]
    ev_tau = np.empty(n_uavs * cmax)
    ev_gen = np.empty(n_uavs * cmax)
    ev_sensor = np.empty(n_uavs * cmax, dtype=np.int64)
    for b in range(n_envs):
        if not active[b]:
            continue
        t0 = env_f[b, ENV_T]
        # 1. The ready UAVs start their moves.
        for k in range(n_uavs):
            if uav_b[b, k, UAV_READY]:
                target = neighbour[uav_i[b, k, UAV_CELL], actions[b, k]]
                off_grid = target == n_cells
                if not off_grid:
                    uav_i[b, k, UAV_CELL] = target
                uav_i[b, k, UAV_COLLECT] = target
                uav_b[b, k, UAV_OOB] = off_grid
                uav_f[b, k, UAV_ARRIVE] = t0 + move_time
                uav_f[b, k, UAV_END] = t0 + move_time + cell_hover[b, target]
                uav_i[b, k, UAV_MOVES] += 1
                if off_grid:
                    uav_i[b, k, UAV_OOB_MOVES] += 1
        # 2. The next epoch: the earliest end of a move in progress. Ends within SAME_EPOCH_S
        #    of it are one epoch (sums of the same durations in another order differ by ulps).
        first = uav_f[b, 0, UAV_END]
        for k in range(1, n_uavs):
            first = min(first, uav_f[b, k, UAV_END])
        t1 = first
        for k in range(n_uavs):
            end = uav_f[b, k, UAV_END]
            if end <= first + SAME_EPOCH_S and end > t1:
                t1 = end
        # 3. The receptions in (t0, t1], in time order (insertion sort: few, nearly sorted).
        n_ev = 0
        for k in range(n_uavs):
            cell = uav_i[b, k, UAV_COLLECT]
            arrive = uav_f[b, k, UAV_ARRIVE]
            for s in range(cmax):
                sensor = cell_sensors[b, cell, s]
                if sensor == n_sensors:
                    break
                tau = arrive + cell_sched[b, cell, s, SCHED_DONE]
                if tau > t0 and tau <= t1:
                    i = n_ev
                    while i > 0 and ev_tau[i - 1] > tau:
                        ev_tau[i] = ev_tau[i - 1]
                        ev_gen[i] = ev_gen[i - 1]
                        ev_sensor[i] = ev_sensor[i - 1]
                        i -= 1
                    ev_tau[i] = tau
                    ev_gen[i] = arrive + cell_sched[b, cell, s, SCHED_START]
                    ev_sensor[i] = sensor
                    n_ev += 1
        # 4. Apply them one by one, integrating the average and maximum AoI exactly on
        #    [min(t0, T), min(t1, T)]: between receptions every AoI grows with slope 1.
        lo = min(t0, horizon)
        hi = min(t1, horizon)
        sum_gen = env_f[b, ENV_SUM_GEN]
        avg_int = (hi - lo) * (0.5 * (hi + lo) - sum_gen / n_sensors)
        max_int = 0.0
        current_min = env_f[b, ENV_MIN_GEN]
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
                sum_gen += after - before
                if tau < hi:
                    avg_int -= (after - before) * (hi - tau) / n_sensors
                if before <= current_min:
                    current_min = gen_time[b, 0]
                    for i in range(1, n_sensors):
                        if gen_time[b, i] < current_min:
                            current_min = gen_time[b, i]
        if hi > prev:
            max_int += (hi - prev) * (0.5 * (hi + prev) - current_min)
        env_f[b, ENV_SUM_GEN] = sum_gen
        env_f[b, ENV_MIN_GEN] = current_min
        env_f[b, ENV_AVG_INT] += avg_int
        env_f[b, ENV_MAX_INT] += max_int
        # 5. The new epoch: rewards of the UAVs whose move ends now, objective, termination.
        avg_aoi = t1 - sum_gen / n_sensors
        max_aoi = t1 - current_min
        state_reward = w_avg / (1.0 + avg_aoi) + w_max / (1.0 + max_aoi)
        for k in range(n_uavs):
            done = uav_f[b, k, UAV_END] <= t1
            uav_b[b, k, UAV_READY] = done
            uav_b[b, k, UAV_OOB_OUT] = done and uav_b[b, k, UAV_OOB]
            if not done:
                uav_f[b, k, UAV_REWARD] = 0.0
            elif uav_b[b, k, UAV_OOB]:
                uav_f[b, k, UAV_REWARD] = -penalty
            else:
                uav_f[b, k, UAV_REWARD] = state_reward
        if t1 <= horizon:
            env_f[b, ENV_OBJECTIVE] += w_avg * avg_aoi + w_max * max_aoi
            env_i[b, ENV_EPOCHS] += 1
        env_i[b, ENV_STEPS] += 1
        env_b[b, ENV_TERMINATED] = t1 >= horizon
        if t1 >= horizon:
            env_b[b, ENV_NEEDS_RESET] = True
        env_f[b, ENV_DT] = t1 - t0
        env_f[b, ENV_T] = t1
    return True
