"""`uavbench pretrain`: checkpoints that are exactly what a benchmark run's pre-training produces."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavbench import make_task
from uavbench.agents.sb3 import SB3Agent
from uavbench.bench.protocol.loading import load_agent
from uavbench.bench.execution.pretrained import checkpoint_dir, pretrain_and_save
from uavbench.bench.protocol.host import LocalHost
from uavbench.bench.protocol.job import Job
from uavbench.bench.protocol.planning import preload_modules
from uavbench.cli import main

TASK = "uavbench/density-n40-v0"
pytestmark = pytest.mark.xdist_group("sb3")


def _obs(n: int = 6) -> np.ndarray:
    from uavbench.envs.vector import AoIVectorEnv

    env = AoIVectorEnv(n, layouts=[make_task(TASK, "test", i).after for i in range(n)],
                       params=make_task(TASK, "test", 0).params)
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(np.arange(n) % 4)
    return obs


def test_checkpoint_is_the_runs_pretrained_agent(tmp_path):
    results = pretrain_and_save(["tlppo", "tour"], [TASK], "smoke", [0], tmp_path)
    by_agent = {r.agent: r for r in results}
    assert by_agent["tour"].status == "skipped" and by_agent["tour"].path is None
    saved = by_agent["tlppo"]
    assert saved.status == "saved" and saved.path == checkpoint_dir(tmp_path, TASK, "tlppo", 0)
    prov = json.loads((saved.path / "provenance.json").read_text())
    assert (prov["agent"], prov["task_id"], prov["tier"], prov["seed"]) == ("tlppo", TASK, "smoke", 0)
    assert 0 < prov["pretrain_steps_used"] <= prov["pretrain_steps_budget"] == 3000

    # the same phase as `uavbench run` runs it, in this process: the same weights
    factory = load_agent("tlppo")
    job = Job("tlppo", factory.load_ref, factory.name, False, TASK, 0, "smoke", (), {}, preload_modules(factory))
    host = LocalHost()
    host.build(job, threads=1)
    assert host.pretrain(TASK, 3000, None) is None and host.pretrain_used == prov["pretrain_steps_used"]
    host.fork(last=True)
    agent = host.agent
    loaded = SB3Agent.from_checkpoint(saved.path)
    obs = _obs()
    assert np.array_equal(loaded.act(obs), agent.act(obs))
    # a loaded checkpoint fine-tunes from its pre-trained weights like the original
    a = loaded.adapt(make_task(TASK, "test", 0), budget_steps=64, curve_points=1)
    b = agent.adapt(make_task(TASK, "test", 0), budget_steps=64, curve_points=1)
    assert a[0].eval_J == b[0].eval_J


def test_existing_checkpoints_are_kept_unless_overwritten(tmp_path, capsys):
    assert main(["pretrain", "--tier", "smoke", "--agents", "mldrl", "--tasks", TASK, "--seeds", "0",
                 "--out", str(tmp_path), "--no-progress"]) == 0
    assert "saved    mldrl" in capsys.readouterr().out
    path = checkpoint_dir(tmp_path, TASK, "mldrl", 0)
    stamp = (path / "provenance.json").read_text()
    again = pretrain_and_save(["mldrl"], [TASK], "smoke", [0], tmp_path)
    assert again[0].status == "skipped" and "exists" in again[0].detail
    assert (path / "provenance.json").read_text() == stamp
    over = pretrain_and_save(["mldrl"], [TASK], "smoke", [0], tmp_path, overwrite=True)
    assert over[0].status == "saved"


def test_an_unknown_agent_is_named(tmp_path):
    with pytest.raises(ValueError, match="tlpo"):
        pretrain_and_save(["tlpo"], [TASK], "smoke", [0], tmp_path)
