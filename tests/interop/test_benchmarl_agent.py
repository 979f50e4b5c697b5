"""benchmarl-mappo / benchmarl-ippo: the batched env's layouts and move budget, the per-cell model, the agent."""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path

import numpy as np
import pytest

from uavbench import make_task
from uavbench.core.dynamics import set_step_hook
from uavbench.core.observe import CELL_FEATURES

pytest.importorskip("benchmarl", reason="needs the interop extra: pip install 'uavbench[interop]'")

import torch  # noqa: E402

from uavbench.agents import agent_spec, evaluate, make_agent  # noqa: E402
from uavbench.agents.saved import load_saved_agent  # noqa: E402
from uavbench.interop.benchmarl_models import candidates_of  # noqa: E402
from uavbench.interop.torchrl_batched import BatchedAoIEnv, MoveBudget  # noqa: E402

TINY = {"n_envs": 2, "frames_per_batch": 32, "minibatch_size": 32, "minibatch_iters": 1, "hidden": 8,
        "adapt_min_moves": 1000}


class _Count:
    """A step hook that counts the simulator's decisions (the harness's budget currency)."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self, k: int) -> None:
        self.n += k

    def __enter__(self) -> "_Count":
        self.previous = set_step_hook(self)
        return self

    def __exit__(self, *exc) -> None:
        set_step_hook(self.previous)


def test_copies_cycle_over_the_listed_layouts() -> None:
    env = BatchedAoIEnv("uavbench/grid-10x10-v0", num_envs=5, split="train", index=[0, 1, 2], phase="before",
                        action_mode="cell", obs_mode="cells")
    layouts = [np.asarray(layout.positions) for layout in env._sim.layouts]
    for b, i in enumerate([0, 1, 2, 0, 1]):
        np.testing.assert_allclose(layouts[b], make_task("uavbench/grid-10x10-v0", "train", i).before)
    with pytest.raises(ValueError, match="non-empty"):
        BatchedAoIEnv("uavbench/grid-10x10-v0", num_envs=2, index=[])


def test_moves_taken_are_the_metered_moves_and_a_budget_is_never_passed() -> None:
    budget = MoveBudget(700)
    env = BatchedAoIEnv("uavbench/fleet-k2-v0", num_envs=4, action_mode="cell", obs_mode="cells",
                        cell_mask="occupied", move_budget=budget)
    with _Count() as count:
        td = env.rollout(400, break_when_any_done=False)
    assert env.moves_taken == count.n == budget.used
    assert 0 < budget.used <= 700 and budget.exhausted
    done = td.get(("next", "done")).squeeze(-1)
    assert bool(done[:, -1].all())                       # refused steps report every copy done
    assert float(td.get(("next", "uav", "reward"))[:, -1].abs().sum()) == 0.0
    with pytest.raises(ValueError, match="move budget"):
        MoveBudget(-1)


def test_candidates_are_the_k_oldest_occupied_cells_but_the_own() -> None:
    f = len(CELL_FEATURES)
    x = torch.zeros(6, f)
    count, max_aoi, own = (CELL_FEATURES.index(n) for n in ("count", "max_aoi", "own"))
    x[:, max_aoi] = torch.tensor([0.9, 0.8, 0.7, 0.6, 0.5, 0.4])
    x[[0, 1, 3, 4], count] = 1.0              # cells 2 and 5 are empty
    x[0, own] = 1.0                           # the UAV is at cell 0 (the oldest)
    idx, ok = candidates_of(x, 2)
    assert idx.tolist() == [1, 3] and ok.tolist() == [True, True]
    idx, ok = candidates_of(x, 5)             # only three occupied cells but the own
    assert sorted(idx[ok].tolist()) == [1, 3, 4] and int(ok.sum()) == 3


def test_the_specs_are_registered_for_any_fleet() -> None:
    for name in ("benchmarl-mappo", "benchmarl-ippo"):
        spec = agent_spec(name)
        assert spec.max_uavs is None and spec.obs_mode == "cells" and not spec.privileged
    with pytest.raises(ValueError, match="algo"):
        make_agent("benchmarl-mappo", overrides={}).__class__(algo="qmix")
    with pytest.raises(ValueError, match="unknown benchmarl override"):
        make_agent("benchmarl-ippo", overrides={"n_env": 3})


def test_agent_trains_within_its_budgets_acts_copies_saves_and_loads(tmp_path) -> None:
    agent = make_agent("benchmarl-mappo", overrides=TINY)
    train = [make_task("uavbench/fleet-k2-v0", "train", i) for i in range(2)]
    scratch = set(Path(tempfile.gettempdir()).glob("uavbench-benchmarl-*"))
    with _Count() as count:
        summary = agent.pretrain(train, budget_steps=2500)
    assert set(Path(tempfile.gettempdir()).glob("uavbench-benchmarl-*")) <= scratch   # its scratch folder is removed
    assert 0 < summary["moves"] == count.n <= 2500
    assert summary["frames"] < 2500                     # it stopped at the budget, not at its frame bound
    test = make_task("uavbench/fleet-k2-v0", "test", 0)
    clone = copy.deepcopy(agent)
    assert clone.adapt(test, budget_steps=900)["moves"] == 0      # under adapt_min_moves: kept for the next call
    with _Count() as count:
        out = clone.adapt(test, budget_steps=1200)
    assert 0 < out["moves"] == count.n <= 1200
    assert not all(torch.equal(a, b) for a, b in zip(agent._weights["policy"].values(),
                                                    clone._weights["policy"].values()))  # it trained on
    j = evaluate(clone, test, episodes=1).mean("J")
    assert np.isfinite(j)
    clone.save(tmp_path / "ck")
    loaded = load_saved_agent(tmp_path / "ck")
    assert type(loaded).__name__ == "BenchMARLAgent" and loaded.algo == "mappo"
    assert evaluate(loaded, test, episodes=1).mean("J") == j
    # the critic's weights travel too: an experiment built from them holds them
    experiment = loaded._experiment(loaded._task_config(task="uavbench/fleet-k2-v0", index=0), 1)
    state = experiment.losses["uav"].state_dict()
    experiment.collector.shutdown()
    for key, value in loaded._weights["critic"].items():
        assert torch.equal(state[key], value)
