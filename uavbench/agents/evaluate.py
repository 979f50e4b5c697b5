"""`evaluate`: run an agent on one task for E episodes as one batch; the Python face of the harness.

    >>> from uavbench.agents import evaluate, make_agent
    >>> result = evaluate(make_agent("tour"), "uavbench/paper-v0", split="test", index=0, episodes=1)
    >>> result.mean("J"), result.bound.objective, result.gap

The E episodes are E copies of one `BatchedSim` stepped together (they differ only through
the agent's randomness, which comes from `seed`). A copy that terminates (t >= T) is
recorded, then reset and stepped on unused until the last copy is done.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.dynamics import BatchedSim
from ..core.grid import validate_positions
from ..core.layout import compile_layout
from ..core.observe import make_observer
from ..core.params import SystemParams
from .base import Agent, AgentContext
from ..tasks.bounds import BoundResult, objective_lower_bound
from .registry import make_agent

__all__ = ["EvalResult", "evaluate", "METRICS", "task_bound"]

#: The per-episode metrics of an evaluation, in report order.
METRICS: tuple[str, ...] = ("J", "time_avg_aoi", "time_max_aoi", "moves", "oob_moves")


@dataclass(frozen=True)
class EvalResult:
    """The episodes of one agent on one task: per-episode arrays (E,) and their means."""

    agent: str
    task_id: str | None
    split: str | None
    index: int | None
    phase: str | None
    seed: int
    n_uavs: int
    J: NDArray[np.float64]
    """Paper objective (eq. 9) of each episode, lower is better."""
    time_avg_aoi: NDArray[np.float64]
    """(1/T) * integral of the average AoI over [0, T] of each episode, s."""
    time_max_aoi: NDArray[np.float64]
    """(1/T) * integral of the maximum AoI over [0, T] of each episode, s."""
    moves: NDArray[np.int64]
    """Moves of each episode, summed over the UAVs."""
    oob_moves: NDArray[np.int64]
    """Moves that would have left the area (the UAV stayed), summed over the UAVs."""
    epochs: NDArray[np.int64]
    """Decision epochs of each episode (steps of the simulator)."""
    bound: BoundResult | None
    """Lower bounds of the task (None when evaluate(..., bound=False))."""

    @property
    def episodes(self) -> int:
        return int(self.J.size)

    def mean(self, metric: str) -> float:
        """Mean over the episodes of one of METRICS."""
        if metric not in METRICS and metric != "epochs":
            raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
        return float(np.mean(getattr(self, metric)))

    @property
    def gap(self) -> float | None:
        """Optimality gap (J_agent - J_bound) / J_bound of the mean J (None without a bound)."""
        if self.bound is None or self.bound.objective <= 0:
            return None
        return (self.mean("J") - self.bound.objective) / self.bound.objective

    def summary(self) -> dict[str, Any]:
        """Means of the metrics, the bound and the gap, as plain numbers."""
        out: dict[str, Any] = {"agent": self.agent, "task_id": self.task_id, "index": self.index,
                               "episodes": self.episodes}
        out.update({m: self.mean(m) for m in METRICS})
        if self.bound is not None:
            out.update(J_bound=self.bound.objective, gap=self.gap)
        return out


@functools.lru_cache(maxsize=256)
def _bound_cached(key: bytes, shape: tuple[int, int], params: SystemParams, n_uavs: int) -> BoundResult:
    positions = np.frombuffer(key, dtype=np.float64).reshape(shape)
    return objective_lower_bound(positions, params, n_uavs)


def task_bound(positions: ArrayLike, params: SystemParams, n_uavs: int) -> BoundResult:
    """`objective_lower_bound`, cached per (layout, params, K) in the process."""
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    return _bound_cached(pos.tobytes(), pos.shape, params, int(n_uavs))


def _resolve(task: Any, split: str, index: int, phase: str, params: SystemParams | None,
             n_uavs: int | None) -> tuple[NDArray[np.float64], SystemParams, int, str | None, NDArray[np.float64] | None]:
    """(true layout, params, K, task id, prior: the deployment map under the "discover" model, else None)."""
    from ..tasks import Task, make_task

    if isinstance(task, (str, Task)):
        spec = make_task(task, split=split, index=index) if isinstance(task, str) else task
        positions = spec.layout(phase)
        prior = np.asarray(spec.before, dtype=np.float64) if spec.information == "discover" else None
        return (np.asarray(positions, dtype=np.float64), spec.params if params is None else params,
                spec.n_uavs if n_uavs is None else int(n_uavs), spec.task_id, prior)
    params = SystemParams() if params is None else params
    return validate_positions(task, params), params, 1 if n_uavs is None else int(n_uavs), None, None


def evaluate(
    agent: Agent | str,
    task: str | ArrayLike,
    split: str = "test",
    index: int = 0,
    *,
    episodes: int = 10,
    seed: int = 0,
    phase: str = "after",
    params: SystemParams | None = None,
    n_uavs: int | None = None,
    bound: bool = True,
    observe: Callable[[BatchedSim], None] | None = None,
) -> EvalResult:
    """Run `agent` for `episodes` episodes on one task and return the episode metrics.

    `task` is a registered task id (with `split`, `index` and `phase` "before"/"after" the
    disaster), a `uavbench.tasks.Task` (its own split and index), or a raw (N, 2) array of sensor positions in metres (with `params`, default
    Table I, and `n_uavs`, default 1). `agent` is an `Agent` or a registered name.
    The agent's randomness is `np.random.default_rng(seed)`, handed to it in the context.
    `observe(sim)`, when given, is called with the simulator after the reset and after every step
    (e.g. to draw frames, `uavbench.bench.report.replay`); it must not change the simulator.
    """
    if isinstance(agent, str):
        agent = make_agent(agent)
    if not isinstance(agent, Agent):
        raise TypeError(f"agent must be a uavbench Agent or a registered name, got {type(agent).__name__}")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    positions, params, k, task_id, prior = _resolve(task, split, index, phase, params, n_uavs)
    if task_id is not None and not isinstance(task, str):
        split, index = task.split, task.index
    priors = None if prior is None else [prior] * int(episodes)  # every episode starts from the deployment map
    sim = BatchedSim([compile_layout(positions, params)] * int(episodes), params, n_uavs=k, priors=priors)
    observer = make_observer(sim, agent.obs_mode)
    context = AgentContext.from_sim(sim, privileged=agent.privileged, obs_mode=agent.obs_mode, seed=seed,
                                    task_id=task_id)
    sim.reset()
    if observe is not None:
        observe(sim)
    agent.reset(context)

    e = sim.n_envs
    stats = {name: np.zeros(e) for name in ("J", "time_avg_aoi", "time_max_aoi")}
    moves = np.zeros(e, dtype=np.int64)
    oob = np.zeros(e, dtype=np.int64)
    epochs = np.zeros(e, dtype=np.int64)
    done = np.zeros(e, dtype=bool)
    max_steps = k * params.max_decisions + 10
    for _ in range(max_steps):
        actions = agent.act(observer(), context)
        result = sim.step(actions)
        if observe is not None:
            observe(sim)
        new = result.terminated & ~done
        if new.any():
            stats["J"][new] = sim.objective[new]
            stats["time_avg_aoi"][new] = sim.time_avg_aoi[new]
            stats["time_max_aoi"][new] = sim.time_max_aoi[new]
            moves[new] = sim.moves[new].sum(axis=1)
            oob[new] = sim.oob_moves[new].sum(axis=1)
            epochs[new] = sim.steps[new]
            done |= new
        if done.all():
            break
        if result.terminated.any():
            sim.reset(mask=result.terminated.copy())
    else:
        raise RuntimeError(f"episodes did not end within {max_steps} steps: please report this bug")
    return EvalResult(
        agent=getattr(agent, "name", "") or type(agent).__name__,
        task_id=task_id,
        split=split if task_id else None,
        index=int(index) if task_id else None,
        phase=phase if task_id else None,
        seed=int(seed),
        n_uavs=k,
        J=stats["J"], time_avg_aoi=stats["time_avg_aoi"], time_max_aoi=stats["time_max_aoi"],
        moves=moves, oob_moves=oob, epochs=epochs,
        bound=task_bound(positions, params, k) if bound else None,
    )
