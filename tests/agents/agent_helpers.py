"""Helpers of the agent tests: tiny grids, sensors placed in given cells, exhaustive policies."""

from __future__ import annotations

import itertools

import numpy as np

from uavbench.core.dynamics import BatchedSim
from uavbench.core.layout import compile_layout
from uavbench.core.params import SystemParams


def tiny_params(cells_per_side: int, moves: float | None = None, **overrides) -> SystemParams:
    """A C x C grid of 50 m cells; with `moves`, T = moves * (phi + l/v)."""
    p = SystemParams(area_side_m=50.0 * cells_per_side, **overrides)
    if moves is not None:
        p = p.replace(horizon_s=moves * p.move_time_s)
    return p


def sensors_at(cells: list[int], params: SystemParams, jitter: float = 0.0, seed: int = 0) -> np.ndarray:
    """One sensor per entry of `cells` (repeat a cell for several), near the cell centre."""
    c = params.cells_per_side
    l = params.cell_side_m
    rng = np.random.default_rng(seed)
    cells = np.asarray(cells)
    pos = np.stack([(cells % c + 0.5) * l, (cells // c + 0.5) * l], axis=1)
    return pos + rng.uniform(-jitter, jitter, size=pos.shape)


def exhaustive(positions: np.ndarray, params: SystemParams, n_uavs: int, depth: int) -> dict[str, np.ndarray]:
    """Run every per-UAV sequence of `depth` actions (4 ** (depth * K) copies) to the end.

    UAV k's j-th decision uses the j-th action of its sequence. Returns the per-copy metrics
    and, per step, the epoch time, average and maximum AoI of the copies still running.
    """
    k = n_uavs
    seqs = np.array(list(itertools.product(range(4), repeat=depth * k)), dtype=np.int64).reshape(-1, k, depth)
    b = seqs.shape[0]
    sim = BatchedSim([compile_layout(positions, params)] * b, params, n_uavs=k)
    sim.reset()
    decision = np.zeros((b, k), dtype=np.int64)
    done = np.zeros(b, dtype=bool)
    out = {name: np.zeros(b) for name in ("J", "time_avg_aoi", "time_max_aoi")}
    epochs = []
    rows = np.arange(b)[:, None]
    cols = np.arange(k)[None, :]
    while not done.all():
        ready = sim.ready.copy()
        if (ready & (decision >= depth) & ~done[:, None]).any():
            raise AssertionError("the horizon is too long for the enumerated depth")
        actions = seqs[rows, cols, np.minimum(decision, depth - 1)]
        res = sim.step(actions)
        decision += ready
        live = ~done
        epochs.append((sim.t.copy(), sim.avg_aoi.copy(), sim.max_aoi.copy(), live.copy()))
        new = res.terminated & ~done
        out["J"][new] = sim.objective[new]
        out["time_avg_aoi"][new] = sim.time_avg_aoi[new]
        out["time_max_aoi"][new] = sim.time_max_aoi[new]
        done |= new
        if res.terminated.any() and not done.all():
            sim.reset(mask=res.terminated.copy())
            decision[res.terminated] = depth  # finished copies: any action
    out["epochs"] = epochs
    return out


def drive(agent, positions: np.ndarray, params: SystemParams, n_uavs: int = 1, steps: int = 20, seed: int = 0):
    """Step one copy with `agent` for `steps` epochs.

    Returns (actions (S, K) with -1 for busy UAVs, cells (S, K) after each step, the sim,
    generation times (S, N) after each step).
    """
    from uavbench.agents import AgentContext
    from uavbench.core.observe import make_observer

    sim = BatchedSim([compile_layout(positions, params)], params, n_uavs=n_uavs)
    observer = make_observer(sim, agent.obs_mode)
    sim.reset()
    ctx = AgentContext.from_sim(sim, privileged=agent.privileged, obs_mode=agent.obs_mode, seed=seed)
    agent.reset(ctx)
    actions, cells, gens = [], [], []
    for _ in range(steps):
        ready = sim.ready[0].copy()
        a = np.asarray(agent.act(observer(), ctx))
        actions.append(np.where(ready, a[0], -1))
        res = sim.step(a)
        cells.append(sim.uav_cell[0].copy())
        gens.append(sim.gen_time[0, : sim.n_sensors].copy())
        if res.terminated[0]:
            break
    return np.array(actions), np.array(cells), sim, np.array(gens)
