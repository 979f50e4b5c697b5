"""Planning a run: the test tasks of a variant, every cell's config hash, its baselines (J_random, J_bound).

The baselines normalise a cell's scores; they are cached in the results store (docs/protocol.md,
"Scores").
"""

from __future__ import annotations

import dataclasses
import importlib.util
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

from ...agents.evaluate import evaluate, task_bound
from ...agents.references.random_agent import RandomAgent
from ..results.provenance import manifest_hash, package_versions
from ..results.records import PROTOCOL, eval_seed
from ..results.store import Store
from .config import cell_config, config_hash, run_id_of
from .job import Cell, Job
from .loading import AgentFactory, DescribedAgent
from .tiers import Tier

__all__ = ["baseline_keys", "baselines", "test_indices", "plan_cells", "not_applicable", "preload_modules",
           "with_baselines"]

def baseline_keys(task_id: str, index: int, seed: int, episodes: int) -> tuple[str, str]:
    """The store keys of a cell's (J_random, J_bound)."""
    version = package_versions()["uavbench"]
    man = manifest_hash()[:16]
    return (f"random|{PROTOCOL}|{version}|{man}|{task_id}|test|{index}|{eval_seed(seed)}|{episodes}",
            f"bound|{PROTOCOL}|{version}|{man}|{task_id}|test|{index}")


def baselines(store: Store, task_id: str, index: int, seed: int, episodes: int) -> tuple[float, float]:
    """(J_random, J_bound) of a cell, from the store or computed (and stored) here."""
    from ...tasks import make_task

    key_random, key_bound = baseline_keys(task_id, index, seed, episodes)
    j_random = store.baseline(key_random)
    if j_random is None:
        res = evaluate(RandomAgent(), task_id, "test", index, episodes=episodes, seed=eval_seed(seed), bound=False)
        j_random = res.mean("J")
        store.put_baseline(key_random, task_id=task_id, index=index, eval_seed=eval_seed(seed), episodes=episodes,
                           value=j_random, detail={"J": res.J.tolist()})
    j_bound = store.baseline(key_bound)
    if j_bound is None:
        task = make_task(task_id, "test", index)
        bound = task_bound(task.after, task.params, task.n_uavs)
        j_bound = float(bound.objective)
        store.put_baseline(key_bound, task_id=task_id, index=index, eval_seed=-1, episodes=0, value=j_bound,
                           detail={k: float(v) for k, v in asdict(bound).items()})
    return j_random, j_bound


def test_indices(task_id: str, tier: Tier, indices: Sequence[int] | None) -> list[int]:
    """The test indices a run of `task_id` scores: `indices` (checked), or the tier's first ones."""
    from ...tasks import n_tasks

    available = n_tasks(task_id, "test")
    if indices is None:
        return list(range(min(tier.test_tasks, available)))
    out = [int(i) for i in indices]
    bad = [i for i in out if not 0 <= i < available]
    if bad:
        raise ValueError(f"test indices {bad} of {task_id} are out of range 0..{available - 1}")
    return out


def plan_cells(agent: AgentFactory | str, task_id: str, tier: Tier, seeds: Sequence[int],
               indices: Sequence[int]) -> list[tuple[int, int, str, str]]:
    """(seed, index, run_id, config_hash) of every cell of `agent` on `task_id`."""
    ref, source = (agent, "") if isinstance(agent, str) else (agent.ref, agent.source)
    out = []
    for seed in seeds:
        for index in indices:
            sha = config_hash(cell_config(agent_ref=ref, agent_source=source, task_id=task_id, index=index,
                                          seed=seed, tier=tier, manifest=manifest_hash()))
            out.append((int(seed), int(index), run_id_of(sha), sha))
    return out


def not_applicable(agent_name: str, max_uavs: int | None, task_id: str) -> str:
    """Why `agent_name` (flying at most `max_uavs` UAVs) cannot run `task_id`; "" when it can."""
    from ...tasks import task_spec

    k = task_spec(task_id).n_uavs
    if max_uavs is None or k <= max_uavs:
        return ""
    fleet = "a single-UAV agent" if max_uavs == 1 else f"it flies at most {max_uavs} UAVs"
    return f"{agent_name} is {fleet}; {task_id} has K = {k} UAVs"


def preload_modules(factory: AgentFactory | None) -> tuple[str, ...]:
    """The module of a registered third-party agent's class, so a fresh process can register it too (the
    built-in specs are registered by importing `uavbench.agents`)."""
    if factory is None or factory.kind != "registered" or isinstance(factory, DescribedAgent):
        return ()  # a described agent is loaded by its own process, which imports what it needs
    module = factory.spec.module
    if module.startswith("uavbench.") or module == "__main__":
        return ()
    return (module,) if importlib.util.find_spec(module) else ()


def with_baselines(db: Store, job: Job, tier: Tier, ui: Any) -> Job:
    """`job` with every cell's baselines filled in (from the store, or computed and stored)."""
    cells = []
    for cell in job.cells:
        ui.note(f"baselines {job.task_id.removeprefix('uavbench/')} #{cell.index} s{job.seed}")
        j_random, j_bound = baselines(db, job.task_id, cell.index, job.seed, tier.eval_episodes)
        cells.append(Cell(cell.index, cell.run_id, cell.config_hash, j_random, j_bound))
    return dataclasses.replace(job, cells=tuple(cells))

