"""The "discover" information model (v1 tasks): what a non-privileged agent can know, and that nothing leaks.

The leak test: two tasks that share the pre-disaster layout but differ after it must look the same
to a non-privileged agent (observations, knowledge view, the env's public scenario) until a UAV has
sensed a cell whose true contents differ; under v0 (full information) the same pair differs at the
first observation. Hand cases pin what sensing means.
"""

from __future__ import annotations

import dataclasses
import gc
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import uavbench
from uavbench.agents import AgentContext, evaluate, make_agent
from uavbench.core import BatchedSim, SystemParams
from uavbench.core.belief import SensorBelief
from uavbench.core.grid import cell_of
from uavbench.core.layout import Layout
from uavbench.envs.session import HiddenMapError
from uavbench.tasks import make_task

SMALL = SystemParams(area_side_m=300.0, cell_side_m=50.0, horizon_s=120.0)  # 6 x 6 cells, about 45 moves


def _pair(seed: int, n: int, moved: int, information: str):
    """Two tasks with one pre-disaster layout and two different post-disaster ones."""
    rng = np.random.default_rng(seed)
    base = make_task(f"uavbench/paper-v{1 if information == 'discover' else 0}", "test", 0)
    before = rng.uniform(0, SMALL.area_side_m, size=(n, 2))
    after_a, after_b = before.copy(), before.copy()
    idx = rng.choice(n, size=moved, replace=False)
    after_a[idx] = rng.uniform(0, SMALL.area_side_m, size=(moved, 2))
    after_b[idx] = rng.uniform(0, SMALL.area_side_m, size=(moved, 2))
    after_b[idx[0]] = (after_a[idx[0]] + 150.0) % SMALL.area_side_m  # sensor idx[0] lands in another cell
    make = lambda after: dataclasses.replace(base, params=SMALL, before=before, after=after,  # noqa: E731
                                             moved=np.sort(idx), information=information)
    return make(after_a), make(after_b)


def _cell_contents(task) -> list[tuple]:
    """For every cell, the (index, x, y) of the sensors truly in it after the disaster."""
    cells = cell_of(task.after, task.params)
    return [tuple((int(i), *task.after[i].round(9)) for i in np.flatnonzero(cells == j))
            for j in range(task.params.n_cells)]


def _view(env, obs) -> list[np.ndarray]:
    """Everything a non-privileged agent is handed: observations, the knowledge view, the public scenario."""
    know = env.knowledge
    return [np.asarray(obs["uav_0"]), know.t, know.uav_cell, know.gen_time, know.prior, know.sensor_cell,
            know.sensed, np.asarray(env.scenario.positions)]


def _same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(a, b))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 25), moved=st.integers(1, 3), obs_mode=st.sampled_from(["paper", "grid", "cells"]))
def test_v1_views_agree_until_a_uav_senses_a_difference(seed: int, n: int, moved: int, obs_mode: str) -> None:
    task_a, task_b = _pair(seed, n, min(moved, n), "discover")
    differs = [x != y for x, y in zip(_cell_contents(task_a), _cell_contents(task_b))]
    env_a = uavbench.parallel_env(task=task_a, obs_mode=obs_mode)
    env_b = uavbench.parallel_env(task=task_b, obs_mode=obs_mode)
    obs_a, _ = env_a.reset()
    obs_b, _ = env_b.reset()
    assert _same(_view(env_a, obs_a), _view(env_b, obs_b)), "the first observation already tells the pair apart"
    rng = np.random.default_rng(seed)
    sensed_difference = False
    while env_a.agents and env_b.agents and not sensed_difference:
        action = {"uav_0": int(rng.integers(4))}
        obs_a, *_ = env_a.step(action)
        obs_b, *_ = env_b.step(action)
        cell = int(env_a.knowledge.uav_cell[0, 0])
        # a difference sensed now may show from this observation on; until then the views must be equal
        sensed_difference = bool(env_a.knowledge.sensed[0, cell] and differs[cell])
        if not sensed_difference:
            assert _same(_view(env_a, obs_a), _view(env_b, obs_b)), f"a difference leaked before it was sensed ({cell})"


def _fly_pair(task_a, task_b, obs_mode: str, steps: int, seed: int = 0) -> tuple[bool, int]:
    """Fly one random action sequence on both; (views equal at the first observation, steps checked equal)."""
    differs = [x != y for x, y in zip(_cell_contents(task_a), _cell_contents(task_b))]
    env_a = uavbench.parallel_env(task=task_a, obs_mode=obs_mode)
    env_b = uavbench.parallel_env(task=task_b, obs_mode=obs_mode)
    obs_a, _ = env_a.reset()
    obs_b, _ = env_b.reset()
    first = _same(_view(env_a, obs_a), _view(env_b, obs_b))
    rng = np.random.default_rng(seed)
    k = env_a.unwrapped.scenario.n_uavs
    checked = 0
    for _ in range(steps):
        if not env_a.agents:
            break
        actions = {f"uav_{i}": int(rng.integers(4)) for i in range(k)}
        obs_a, *_ = env_a.step(actions)
        obs_b, *_ = env_b.step(actions)
        know = env_a.knowledge
        if any(know.sensed[0, c] and differs[c] for c in know.uav_cell[0]):
            break
        assert _same(_view(env_a, obs_a), _view(env_b, obs_b)), f"{task_a.task_id}: a difference leaked unsensed"
        checked += 1
    return first, checked


@pytest.mark.parametrize("task_id", [i for i in uavbench.tasks.list_tasks() if i.endswith("-v1")])
@pytest.mark.parametrize("obs_mode", ["paper", "grid", "cells"])
def test_every_v1_variant_hides_what_was_not_sensed(task_id: str, obs_mode: str) -> None:
    """Task 0's deployment map with two post-disaster maps (its own, and one where every moved sensor moved the
    other way): alike until a UAV senses a cell where they differ; the same pair under v0 differs at once."""
    a = make_task(task_id, "test", 0)
    mirrored = np.clip(2 * a.before - a.after, 0.0, a.params.area_side_m)
    b = dataclasses.replace(a, after=mirrored)
    runs = [_fly_pair(a, b, obs_mode, steps=60, seed=seed) for seed in range(4)]
    assert all(first for first, _ in runs) and max(checked for _, checked in runs) >= 1
    first_v0, _ = _fly_pair(dataclasses.replace(a, information="full"), dataclasses.replace(b, information="full"),
                            obs_mode, steps=0)
    assert not first_v0


@pytest.mark.parametrize("obs_mode", ["paper", "grid", "cells"])
def test_v0_views_differ_at_the_first_observation(obs_mode: str) -> None:
    task_a, task_b = _pair(3, 12, 2, "full")
    env_a = uavbench.parallel_env(task=task_a, obs_mode=obs_mode)
    env_b = uavbench.parallel_env(task=task_b, obs_mode=obs_mode)
    obs_a, _ = env_a.reset()
    obs_b, _ = env_b.reset()
    assert not _same(_view(env_a, obs_a), _view(env_b, obs_b))
    if obs_mode in ("grid", "cells"):  # these observations themselves show the new map under v0
        assert not np.array_equal(obs_a["uav_0"], obs_b["uav_0"])


def test_every_v1_variant_hides_the_post_disaster_map() -> None:
    for task_id in (i for i in uavbench.tasks.list_tasks() if i.endswith("-v1")):
        task = make_task(task_id, "test", 0)
        env = uavbench.parallel_env(task=task_id, obs_mode="grid")
        env.reset()
        assert np.array_equal(env.scenario.positions, task.before), task_id
        assert np.array_equal(env.knowledge.sensor_cell[0], cell_of(task.before, task.params)), task_id
        with pytest.raises(HiddenMapError):
            env.sim  # noqa: B018


def _reachable(root: object, limit: int = 20_000) -> list[object]:
    """Every object reachable from `root` through attributes, containers, closures and array bases."""
    seen: dict[int, object] = {}
    stack = [root]
    while stack and len(seen) < limit:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, (type, types.ModuleType, str, bytes, int, float, bool)):
            continue
        seen[id(obj)] = obj
        if isinstance(obj, np.ndarray):
            if obj.base is not None:
                stack.append(obj.base)
            continue
        if isinstance(obj, dict):
            stack.extend(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        stack.extend(gc.get_referents(obj))
    return list(seen.values())


def test_nothing_reachable_from_a_non_privileged_context_reveals_the_truth() -> None:
    task = make_task("uavbench/disaster-severe-v1", "test", 0)
    sim = BatchedSim([task.after] * 2, task.params, priors=[task.before] * 2)
    truth = cell_of(task.after, task.params)
    for privileged, should_leak in ((False, False), (True, True)):  # the privileged case shows the walk finds it
        context = AgentContext.from_sim(sim, privileged=privileged, task_id=task.task_id)
        found = _reachable(context)
        leaks = [o for o in found if isinstance(o, (BatchedSim, Layout, SensorBelief))
                 or (isinstance(o, np.ndarray) and o.shape == task.after.shape and np.array_equal(o, task.after))
                 or (isinstance(o, np.ndarray) and o.ndim >= 1 and o.shape[-1:] == truth.shape
                     and o.dtype.kind == "i" and np.array_equal(o.reshape(-1, truth.size)[0], truth))]
        assert bool(leaks) == should_leak, (privileged, leaks[:3])


def test_sensing_by_hand() -> None:
    """Sensor 1 is believed in cell 2 but lies in cell 210: hovering over cell 2 loses it, over 210 finds it."""
    truth = np.array([[75.0, 25.0], [525.0, 525.0], [25.0, 75.0]])   # cells 1, 210, 20
    prior = np.array([[75.0, 25.0], [125.0, 25.0], [25.0, 75.0]])    # cells 1, 2, 20
    sim = BatchedSim([truth], SystemParams(), priors=[prior])
    sim.reset()
    know = sim.knowledge()
    assert know.sensor_cell.tolist() == [[1, 2, 20]] and not know.sensed.any()
    sim.step(np.array([[1]]))   # down from the hangar: out of the area, senses nothing
    assert not know.sensed.any()
    sim.step(np.array([[3]]))   # right, into cell 1: sensor 0 confirmed there
    assert np.flatnonzero(know.sensed[0]).tolist() == [1] and know.sensor_cell.tolist() == [[1, 2, 20]]
    sim.step(np.array([[3]]))   # into cell 2: sensor 1 is not there, now lost (J = 400)
    assert know.sensor_cell.tolist() == [[1, 400, 20]] and know.lost().tolist() == [[False, True, False]]
    assert know.counts()[0, [1, 2, 20]].tolist() == [1, 0, 1]
    sim.reset()                 # every episode starts from the deployment map again
    assert know.sensor_cell.tolist() == [[1, 2, 20]] and not know.sensed.any()
    full = BatchedSim([truth], SystemParams())   # full information: the belief is the map
    assert full.knowledge().sensor_cell.tolist() == [[1, 210, 20]] and full.knowledge().sensed.all()


def test_the_grid_observation_shows_the_belief() -> None:
    task = make_task("uavbench/disaster-severe-v1", "test", 0)
    v1 = uavbench.parallel_env(task=task, obs_mode="grid")
    v0 = uavbench.parallel_env(task=dataclasses.replace(task, information="full"), obs_mode="grid")
    o1, _ = v1.reset()
    o0, _ = v0.reset()
    prior_counts = np.bincount(cell_of(task.before, task.params), minlength=task.params.n_cells)
    true_counts = np.bincount(cell_of(task.after, task.params), minlength=task.params.n_cells)
    assert o1["uav_0"][2].reshape(-1).tolist() == prior_counts.tolist()
    assert o0["uav_0"][2].reshape(-1).tolist() == true_counts.tolist()


def test_v1_episodes_give_the_same_scores_as_v0_for_the_same_flight() -> None:
    """The information model changes what agents see, never the dynamics: a privileged agent scores alike."""
    a = evaluate(make_agent("tour"), "uavbench/disaster-mild-v0", index=1, episodes=1, bound=False)
    b = evaluate(make_agent("tour"), "uavbench/disaster-mild-v1", index=1, episodes=1, bound=False)
    assert a.mean("J") == b.mean("J")
    stale = evaluate(make_agent("tour-stale"), "uavbench/disaster-mild-v1", index=1, episodes=1, bound=False)
    assert stale.mean("J") > a.mean("J")  # the stale plan is dearer under discovery
    same = evaluate(make_agent("tour-stale"), "uavbench/disaster-mild-v0", index=1, episodes=1, bound=False)
    assert same.mean("J") == a.mean("J")  # under v0 the deployment map is the true map


def test_bad_information_input_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="information must be one of"):
        uavbench.parallel_env(task="uavbench/paper-v0", information="partial")
    with pytest.raises(TypeError, match="needs prior_positions"):
        uavbench.parallel_env(sensor_positions=[[10.0, 10.0]], information="discover")
    with pytest.raises(ValueError, match="prior_positions has shape"):
        uavbench.parallel_env(sensor_positions=[[10.0, 10.0]], prior_positions=[[1.0, 1.0], [2.0, 2.0]])
    with pytest.raises(ValueError, match="priors holds"):
        BatchedSim([[[10.0, 10.0]]], SystemParams(), priors=[])
