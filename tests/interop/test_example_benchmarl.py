"""examples/benchmarl_fleet.py trains MAPPO and IPPO from one command and ranks them (tiny budget here)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from interop_helpers import INSTALL_HINT

pytest.importorskip("benchmarl", reason=INSTALL_HINT)

ROOT = Path(__file__).resolve().parents[2]


def test_example_trains_both_and_evaluates_them(tmp_path):
    cmd = [sys.executable, str(ROOT / "examples" / "benchmarl_fleet.py"), "--frames", "100", "--frames-per-batch",
           "100", "--horizon-s", "100", "--episodes", "1", "--out", str(tmp_path)]
    out = subprocess.run(cmd, cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"}, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    for algorithm in ("mappo", "ippo"):
        assert f"{algorithm} (100 frames)" in out.stdout
        meta = json.loads((tmp_path / algorithm / "benchmarl.json").read_text())
        assert meta["algorithm"] == algorithm and meta["env_kwargs"]["task"] == "uavbench/fleet-k2-v0"
    assert "random (reference)" in out.stdout


def test_example_agent_class_loads_a_saved_policy(tmp_path):
    """`BenchMARLPolicy`, what `uavbench submit` instantiates, with folder= is the saved policy."""
    import numpy as np

    from uavbench.agents import evaluate
    from uavbench.bench.protocol.loading import load_agent
    from uavbench.interop.benchmarl_task import UavbenchTask, make_experiment, save_policy, train

    experiment = make_experiment("mappo", UavbenchTask.FLEET_K2, task_config={"overrides": {"horizon_s": 100.0}},
                                 max_frames=100, frames_per_batch=100, minibatch_size=100, minibatch_iters=1, n_envs=1)
    train(experiment)
    save_policy(experiment, tmp_path / "mappo")
    factory = load_agent(f"{ROOT / 'examples' / 'benchmarl_fleet.py'}:BenchMARLPolicy")
    agent = factory.factory(folder=str(tmp_path / "mappo"))
    assert agent.pretrain([], None, 1_000) is None  # a loaded policy does not train again
    res = evaluate(agent, "uavbench/fleet-k2-v0", index=0, episodes=1, bound=False)
    assert np.isfinite(res.J).all()


def test_example_agent_class_trains_in_pretrain_within_the_budget():
    """Without a saved policy it runs MAPPO in `pretrain` on the first train task: budget // K frames at most."""
    import uavbench
    from uavbench.bench.protocol.loading import load_agent

    task = uavbench.make_task("uavbench/fleet-k2-v0", split="train", index=0)
    agent = load_agent(f"{ROOT / 'examples' / 'benchmarl_fleet.py'}:BenchMARLPolicy").factory()
    with pytest.raises(RuntimeError, match="no policy"):
        agent.act(None, None)
    history = agent.pretrain([task], None, 400)
    assert 0 < history["frames"] <= 400 // 2
