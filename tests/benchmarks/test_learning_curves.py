"""benchmarks/experiments/learning_curves.py: the trend that says whether a learning curve has flattened."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest



@pytest.fixture()
def curves(benchmarks_importable):
    module = importlib.import_module("benchmarks.experiments.learning_curves")
    yield module
    sys.modules.pop("benchmarks.experiments.learning_curves", None)


def test_a_curve_falling_by_100_per_doubling_is_still_falling(curves):
    rng = np.random.default_rng(0)
    steps = np.linspace(1e6, 8e6, 30).astype(int)
    points = [(int(s), 10_000.0 - 100.0 * np.log2(s) + rng.normal(0, 10)) for s in steps]
    trend = curves.last_doubling_trend(points)
    assert trend["from"] >= 4e6 and trend["to"] == steps[-1]
    assert trend["low"] < -100 < trend["high"] < 0
    assert curves.trend_verdict(trend) == "still falling"


def test_a_flat_noisy_curve_shows_no_trend_and_a_rising_one_rising(curves):
    rng = np.random.default_rng(1)
    steps = np.linspace(1e6, 8e6, 40).astype(int)
    flat = [(int(s), 7_500.0 + rng.normal(0, 50)) for s in steps]
    assert curves.trend_verdict(curves.last_doubling_trend(flat)) == "no trend (the CI holds 0)"
    rising = [(int(s), 7_500.0 + 300.0 * np.log2(s)) for s in steps]
    assert curves.trend_verdict(curves.last_doubling_trend(rising)) == "rising"


def test_too_few_points_in_the_last_doubling(curves):
    points = [(1_000_000, 9_000.0), (2_000_000, 8_000.0), (3_000_000, 7_900.0), (4_000_000, 7_800.0)]
    assert curves.last_doubling_trend(points) is None  # only 2, 3 and 4 M are in the last doubling
    assert curves.trend_verdict(None) == "too few points"
    table = curves.trend_table({"x": points})
    assert "| x | 9,000 at 1.00 M | 7,800 at 4.00 M |" in table and "too few points" in table


def test_a_state_is_a_pickle_free_checkpoint_that_resumes(curves, tmp_path: Path):
    pytest.importorskip("torch")
    from uavbench.agents import make_agent
    from uavbench.tasks import make_task

    agent = make_agent("ppo-mlp", tier="smoke", seed=0)
    agent.pretrain([make_task("uavbench/paper-v0", "train", 0)], None, 700)
    state = tmp_path / "state" / "ppo-mlp"
    info = {"agent_name": "ppo-mlp", "task": "uavbench/paper-v0", "seed": 0, "tier": "smoke", "wall_s": 1.5}
    curves._save_state(state, agent, info)
    curves._save_state(state, agent, info)  # a second point replaces the first, atomically
    assert not list(state.parent.glob("*.tmp")) and not list(state.parent.glob("*.old"))
    assert not [p for p in state.rglob("*") if p.suffix in (".pkl", ".pickle")]
    again, read = curves._load_state(state)
    assert read == info and curves.agent_steps(again) == curves.agent_steps(agent) > 0
    for (name, a), (_, b) in zip(agent.net.state_dict().items(), again.net.state_dict().items()):
        assert (a == b).all(), name
    (tmp_path / "old.pkl").write_bytes(b"\x80\x04N.")
    with pytest.raises(SystemExit, match="not a learning-curve state"):
        curves._load_state(tmp_path / "old.pkl")
